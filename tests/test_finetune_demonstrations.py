"""The demonstration cells: every protocol (the extended one in every weight mode), object count
and sound mode, each cell on seeds of its own, none of them an evaluation seed."""

from __future__ import annotations

from dataclasses import replace
from itertools import product

import pytest

from finetune.demonstrations import demonstration_cells, demonstration_plans, demonstration_seeds
from pipeline.params import FieldError, FinetuneParams, load_params
from pipeline.types import Protocol, SoundMode, WeightMode


def test_every_protocol_weight_mode_object_count_and_sound_mode_is_a_cell(repo_root) -> None:
    params = load_params(repo_root / "params.yaml")
    cells = {(c.protocol, c.weight_mode, c.objects, c.sound_mode) for c in demonstration_cells(params)}
    expected = {
        (protocol, weight, objects, mode)
        for (protocol, weight), objects, mode in product(
            [(Protocol.PAPER, None), *((Protocol.EXTENDED, w) for w in WeightMode)],
            params.finetune.demo_objects,
            SoundMode,
        )
    }
    assert cells == expected and len(cells) == len(demonstration_cells(params))


def test_each_cell_runs_its_own_conditions_on_seeds_of_its_own(repo_root) -> None:
    params = load_params(repo_root / "params.yaml")
    params = replace(params, finetune=replace(params.finetune, demo_episodes=3))
    seen: set[int] = set()
    folders = set()
    for (folder, setting, scoped, plan), cell in zip(
        demonstration_plans(params), demonstration_cells(params), strict=True
    ):
        seeds = {spec.seed for spec in plan.specs}
        assert len(seeds) == 3 and not seeds & seen
        seen |= seeds
        assert {spec.protocol for spec in plan.specs} == {cell.protocol}
        assert {spec.sound_mode for spec in plan.specs} == {cell.sound_mode}
        assert scoped.world.objects == cell.objects
        assert scoped.agent.bayes.knows_sound_mode is params.finetune.demo_knows_sound_mode
        assert setting == f"{cell.protocol}-bayes-{cell.sound_mode}" and folder.startswith(setting)
        if cell.protocol is Protocol.EXTENDED:  # its strict rules reject a slip: the demonstrator may slip
            assert scoped.protocols.extended.weight_mode is cell.weight_mode
            assert folder == f"{setting}-{cell.weight_mode}-{cell.objects}obj"
            assert scoped.agent.bayes.slip_rate == params.finetune.demo_slip_rate > 0
        else:
            assert folder == f"{setting}-{cell.objects}obj"
            assert scoped.agent.bayes.slip_rate == 0
        folders.add(folder)
    assert len(folders) == len(demonstration_cells(params))
    assert seen == set(demonstration_seeds(params))
    evaluation = range(params.generate.first_seed, params.generate.first_seed + params.generate.episodes)
    assert not seen & set(evaluation)


def test_demonstrations_under_the_held_out_wording_are_refused() -> None:
    with pytest.raises(FieldError, match=r"demo_protocols.*held out"):
        FinetuneParams(demo_protocols=(Protocol.EXTENDED, Protocol.PARAPHRASED))


def test_the_highest_seeds_the_export_holds_out_for_validation_come_from_every_cell(repo_root) -> None:
    params = load_params(repo_root / "params.yaml")
    params = replace(params, finetune=replace(params.finetune, demo_episodes=10))
    cell_of = {spec.seed: folder for folder, _, _, plan in demonstration_plans(params) for spec in plan.specs}
    highest = sorted(cell_of)[-len(cell_of) // 10 :]  # what --val-fraction 0.1 holds out
    assert sorted(cell_of[seed] for seed in highest) == sorted(set(cell_of.values()))  # one seed each

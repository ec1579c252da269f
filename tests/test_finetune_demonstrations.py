"""The demonstration cells: every protocol (the extended one in every weight mode), object count
and sound mode, each cell on seeds of its own, none of them an evaluation seed."""

from __future__ import annotations

from dataclasses import replace
from itertools import pairwise, product

import pytest

from finetune.demonstrations import (
    cell_seeds,
    crowded_rounds,
    demonstration_cells,
    demonstration_plans,
    demonstration_seeds,
    is_crowded,
)
from pipeline.params import FieldError, FinetuneParams, load_params
from pipeline.types import Protocol, SoundMode, WeightMode
from pipeline.world.scenario import sample_scenario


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


def _with(params, **changes):
    return replace(params, finetune=replace(params.finetune, **changes))


def test_without_crowded_scenes_episode_i_of_cell_c_has_seed_first_plus_i_cells_plus_c(repo_root) -> None:
    params = _with(load_params(repo_root / "params.yaml"), demo_episodes=4, demo_crowded_share=0.0)
    cells = len(demonstration_cells(params))
    first = params.finetune.demo_first_seed
    assert cell_seeds(params) == [[first + i * cells + c for i in range(4)] for c in range(cells)]


def test_crowded_rounds_are_the_share_asked_for_spread_evenly() -> None:
    assert list(crowded_rounds(8, 0.25)) == [False, False, False, True] * 2
    assert sum(crowded_rounds(50, 0.25)) == 12 and not any(crowded_rounds(50, 0.0))
    assert all(crowded_rounds(5, 1.0))


def test_a_crowded_scene_has_three_look_alikes_or_every_object_of_a_smaller_scene() -> None:
    def look_alikes(seed: int, objects: int) -> list[int]:
        scenario = sample_scenario(seed, 0.0, objects)
        looks = [(spec.colour, spec.shape) for spec in scenario.objects]
        return sorted(looks.count(look) for look in looks)

    for objects in (2, 3, 4):
        for seed in range(300):
            most = look_alikes(seed, objects)[-1]
            assert is_crowded(sample_scenario(seed, 0.0, objects)) is (most >= min(3, objects))
    assert any(is_crowded(sample_scenario(seed, 0.0, 3)) for seed in range(300))


def test_crowded_rounds_give_every_cell_crowded_scenes_on_rising_disjoint_seeds(repo_root) -> None:
    params = _with(load_params(repo_root / "params.yaml"), demo_episodes=8, demo_crowded_share=0.5)
    cells = demonstration_cells(params)
    seeds = cell_seeds(params)
    rounds = list(zip(*seeds, strict=True))
    assert all(max(earlier) < min(later) for earlier, later in pairwise(rounds))
    assert len(demonstration_seeds(params)) == 8 * len(cells)
    for cell, chosen in zip(cells, seeds, strict=True):
        scenes = [sample_scenario(seed, params.world.cylinder_fraction, cell.objects) for seed in chosen]
        crowded = [is_crowded(scene) for scene in scenes]
        asked = list(crowded_rounds(8, 0.5))
        assert all(c for c, a in zip(crowded, asked, strict=True) if a)
        assert sum(crowded) >= sum(asked) == 4

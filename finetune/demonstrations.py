"""The fine-tune's demonstrations: `finetune.demo_agent` episodes on seeds of their own.

One folder per cell, each recorded as `matcha generate` records a setting (resumable,
fingerprinted): every protocol of `finetune.demo_protocols` (the extended one in each weight mode of
`finetune.demo_weight_modes`), every object count of `finetune.demo_objects` and every sound mode.
Every cell has seeds of its own, so no two demonstrations share a scene. The seeds are handed out
in rounds from one stream counting up from `demo_first_seed`: round i gives every cell its i-th
episode, so the highest seeds, which the export holds out for validation, come from every cell
alike. A `finetune.demo_crowded_share` of each cell's rounds (spread evenly) skip ahead in the
stream to a crowded scene, where as many objects as the scene allows, up to three, look alike (same
colour and shape, told apart only by their place phrases); with share 0 the i-th episode of cell c
has seed `demo_first_seed + i * cells + c`. The knocks play the
held-out clips (every split but test) through the out-of-fold sound models: the fine-tuned agent
never hears an evaluation clip, and sees the classifier as it behaves on clips it did not train on.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, replace
from itertools import count
from pathlib import Path

from pipeline.episodes.generate import GeneratePlan, generate_setting, plan_executor
from pipeline.episodes.spec import EpisodeSpec, setting_name
from pipeline.params import Params
from pipeline.types import ClipPool, Protocol, SoundMode, WeightMode
from pipeline.world.scenario import Scenario, sample_scenario

CROWD = 3  # a crowded scene has this many look-alikes (or every object, in a smaller scene)


@dataclass(frozen=True)
class DemonstrationCell:
    """One demonstration folder: a protocol (with its weight mode), an object count, a sound mode."""

    protocol: Protocol
    weight_mode: WeightMode | None  # the extended protocol's; None under the paper protocol
    objects: int
    sound_mode: SoundMode

    def folder(self, agent: str) -> str:
        """`<protocol>-<agent>-<sound mode>[-<weight mode>]-<n>obj`."""
        weight = f"-{self.weight_mode}" if self.weight_mode else ""
        return f"{setting_name(self.protocol, agent, self.sound_mode)}{weight}-{self.objects}obj"


def demonstration_cells(params: Params) -> list[DemonstrationCell]:
    """Every demonstration cell, in the order their seeds are handed out."""
    demo = params.finetune
    cells = []
    for protocol in demo.demo_protocols:
        weight_modes = demo.demo_weight_modes if protocol is Protocol.EXTENDED else (None,)
        for weight_mode in weight_modes:
            for objects in demo.demo_objects:
                for mode in params.generate.sound_modes:
                    cells.append(DemonstrationCell(protocol, weight_mode, objects, mode))
    return cells


def cell_params(params: Params, cell: DemonstrationCell) -> Params:
    """The parameters of one cell: its object count, its weight mode, the demonstrator's belief and
    slips (under the extended protocol only: its strict rules reject a slip and list the valid names,
    where the paper's rules would act on a random object instead)."""
    demo = params.finetune
    slip_rate = demo.demo_slip_rate if cell.protocol is Protocol.EXTENDED else 0.0
    bayes = replace(params.agent.bayes, knows_sound_mode=demo.demo_knows_sound_mode, slip_rate=slip_rate)
    protocols = params.protocols
    if cell.weight_mode is not None:
        protocols = replace(protocols, extended=replace(protocols.extended, weight_mode=cell.weight_mode))
    return replace(
        params,
        world=replace(params.world, objects=cell.objects),
        agent=replace(params.agent, bayes=bayes),
        protocols=protocols,
    )


def is_crowded(scenario: Scenario) -> bool:
    """Whether `CROWD` of the scene's objects (all of them, in a smaller scene) look alike."""
    look_alikes = Counter((spec.colour, spec.shape) for spec in scenario.objects)
    return max(look_alikes.values()) >= min(CROWD, len(scenario.objects))


def crowded_rounds(episodes: int, share: float) -> Iterator[bool]:
    """Whether each of `episodes` rounds asks for a crowded scene: `share` of them, evenly spread."""
    return (int((i + 1) * share) > int(i * share) for i in range(episodes))


def cell_seeds(params: Params) -> list[list[int]]:
    """The seeds of every cell (in `demonstration_cells` order), handed out in rounds from one
    stream; a crowded round skips, for each cell, the seeds whose scene is not crowded."""
    demo = params.finetune
    cells = demonstration_cells(params)
    stream = count(demo.demo_first_seed)
    seeds: list[list[int]] = [[] for _ in cells]
    for crowded in crowded_rounds(demo.demo_episodes, demo.demo_crowded_share):
        for cell, chosen in zip(cells, seeds, strict=True):
            seed = next(stream)
            while crowded and not is_crowded(
                sample_scenario(seed, params.world.cylinder_fraction, cell.objects)
            ):
                seed = next(stream)
            chosen.append(seed)
    return seeds


def demonstration_plans(params: Params) -> list[tuple[str, str, Params, GeneratePlan]]:
    """(folder name, setting, cell parameters, plan) of every demonstration cell."""
    demo = params.finetune
    plans = []
    for cell, seeds in zip(demonstration_cells(params), cell_seeds(params), strict=True):
        specs = [EpisodeSpec(demo.demo_agent, cell.sound_mode, seed, cell.protocol) for seed in seeds]
        plan = GeneratePlan(specs, params.generate.workers, params.generate.executor, pool=ClipPool.HELD_OUT)
        setting = setting_name(cell.protocol, demo.demo_agent, cell.sound_mode)
        plans.append((cell.folder(demo.demo_agent), setting, cell_params(params, cell), plan))
    return plans


def demonstration_seeds(params: Params) -> frozenset[int]:
    """Every seed the demonstrations use (evaluation must use none of them)."""
    return frozenset(seed for seeds in cell_seeds(params) for seed in seeds)


def record_demonstrations(params: Params, out_root: Path) -> int:
    """Record every demonstration cell into `out_root/<folder>/`, all on one executor (its worker
    processes start once); 1 when some episode is incomplete."""
    plans = demonstration_plans(params)
    status = 0
    with plan_executor(plans[0][3], params) as executor:
        for folder, setting, scoped, plan in plans:
            status = max(status, generate_setting(plan, scoped, out_root / folder, setting, executor))
    return status

"""The fine-tune's demonstrations: `finetune.demo_agent` episodes on seeds of their own.

One folder per cell, each recorded as `matcha generate` records a setting (resumable,
fingerprinted): every protocol of `finetune.demo_protocols` (the extended one in each weight mode of
`finetune.demo_weight_modes`), every object count of `finetune.demo_objects` and every sound mode.
Every cell has seeds of its own, so no two demonstrations share a scene; the cells' seeds
interleave (the i-th episode of cell c has seed `demo_first_seed + i * cells + c`), so the highest
seeds, which the export holds out for validation, come from every cell alike. The knocks play the
held-out clips (every split but test) through the out-of-fold sound models: the fine-tuned agent
never hears an evaluation clip, and sees the classifier as it behaves on clips it did not train on.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from pipeline.episodes.generate import GeneratePlan, generate_setting, plan_executor
from pipeline.episodes.spec import EpisodeSpec, setting_name
from pipeline.params import Params
from pipeline.types import ClipPool, Protocol, SoundMode, WeightMode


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


def demonstration_plans(params: Params) -> list[tuple[str, str, Params, GeneratePlan]]:
    """(folder name, setting, cell parameters, plan) of every demonstration cell."""
    demo = params.finetune
    cells = demonstration_cells(params)
    plans = []
    for index, cell in enumerate(cells):
        specs = [
            EpisodeSpec(
                demo.demo_agent, cell.sound_mode, demo.demo_first_seed + i * len(cells) + index, cell.protocol
            )
            for i in range(demo.demo_episodes)
        ]
        plan = GeneratePlan(specs, params.generate.workers, params.generate.executor, pool=ClipPool.HELD_OUT)
        setting = setting_name(cell.protocol, demo.demo_agent, cell.sound_mode)
        plans.append((cell.folder(demo.demo_agent), setting, cell_params(params, cell), plan))
    return plans


def demonstration_seeds(params: Params) -> range:
    """Every seed the demonstrations use (evaluation must use none of them)."""
    demo = params.finetune
    count = len(demonstration_cells(params)) * demo.demo_episodes
    return range(demo.demo_first_seed, demo.demo_first_seed + count)


def record_demonstrations(params: Params, out_root: Path) -> int:
    """Record every demonstration cell into `out_root/<folder>/`, all on one executor (its worker
    processes start once); 1 when some episode is incomplete."""
    plans = demonstration_plans(params)
    status = 0
    with plan_executor(plans[0][3], params) as executor:
        for folder, setting, scoped, plan in plans:
            status = max(status, generate_setting(plan, scoped, out_root / folder, setting, executor))
    return status

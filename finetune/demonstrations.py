"""The fine-tune's demonstrations: `finetune.demo_agent` episodes on seeds of their own.

One folder per object count and sound mode (`<setting>-<n>obj`), each recorded as `matcha generate`
records a setting (resumable, fingerprinted), under `finetune.demo_protocol`. The knocks play the
held-out clips (every split but test) through the out-of-fold sound models: the fine-tuned agent
never hears an evaluation clip, and sees the classifier as it behaves on clips it did not train on.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from pipeline.episodes.generate import GeneratePlan, generate_setting
from pipeline.episodes.spec import EpisodeSpec, setting_name
from pipeline.params import Params
from pipeline.types import ClipPool


def demonstration_plans(params: Params) -> list[tuple[str, str, Params, GeneratePlan]]:
    """(folder name, setting, parameters with the object count, plan) of every demonstration setting."""
    demo = params.finetune
    plans = []
    for objects in demo.demo_objects:
        bayes = replace(params.agent.bayes, knows_sound_mode=demo.demo_knows_sound_mode)
        scoped = replace(
            params, world=replace(params.world, objects=objects), agent=replace(params.agent, bayes=bayes)
        )
        for mode in params.generate.sound_modes:
            specs = [
                EpisodeSpec(demo.demo_agent, mode, demo.demo_first_seed + i, demo.demo_protocol)
                for i in range(demo.demo_episodes)
            ]
            setting = setting_name(demo.demo_protocol, demo.demo_agent, mode)
            plan = GeneratePlan(
                specs, params.generate.workers, params.generate.executor, pool=ClipPool.HELD_OUT
            )
            plans.append((f"{setting}-{objects}obj", setting, scoped, plan))
    return plans


def record_demonstrations(params: Params, out_root: Path) -> int:
    """Record every demonstration setting into `out_root/<name>/`; 1 when some episode is incomplete."""
    status = 0
    for folder, setting, scoped, plan in demonstration_plans(params):
        status = max(status, generate_setting(plan, scoped, out_root / folder, setting))
    return status

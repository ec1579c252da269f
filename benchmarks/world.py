"""World benchmark: episode cost against bare physics, and physics ordering on sampled scenes.

Prints (1) the wall time of a knock+touch+weigh+pick episode without frames, the wall time of bare
`mj_step` replaying the same commands for the same number of steps, their ratio, the median
reset (scene built, settled and bound to the renderer) and the episode with five 320x240 frames;
(2) on N sampled scenes: weighing error, soft/hard stiffness ordering and pick_up success when the
arm is told the right object.

    .venv/bin/python -m benchmarks.world [--scenes 100] [--timing-seeds 5]

"""

from __future__ import annotations

import argparse
import statistics
import time

import pipeline.world.gl  # noqa: F401  # isort: skip  (headless GL setup before mujoco)
import mujoco
import numpy as np
from tqdm import tqdm

from pipeline.params import WorldParams, load_params
from pipeline.world.robot import HOME
from pipeline.world.world import SETTLE_S, World


def episode(world: World, seed: int, frames: int) -> tuple[float, int]:
    """Wall time of knock, touch, weigh on three objects' worth of skills and pick of the target,
    and the number of physics steps it simulated."""
    scene = world.reset(seed)
    ids = [o.object_id for o in scene.objects]
    start = time.perf_counter()
    for skill, object_id in zip(("knock_on", "touch", "weigh"), ids, strict=True):
        world.execute(skill, object_id)
    world.execute("pick_up", scene.target_id)
    for _ in range(frames - 4 if world.render_frames else 0):
        world.render()
    return time.perf_counter() - start, round(world.sim_time / world.model.opt.timestep)


def bare_physics(world: World, steps: int) -> float:
    """Wall time of `steps` bare mj_steps of the last episode's scene from the same start state,
    the arm holding its home pose (no control, sensing or recording)."""
    model = world.model
    data = mujoco.MjData(model)
    arm_qadr = [model.joint(f"joint{i}").qposadr[0] for i in range(1, 7)]
    data.qpos[arm_qadr] = HOME
    mujoco.mj_forward(model, data)
    mujoco.mj_step(model, data, nstep=round(SETTLE_S / model.opt.timestep))
    data.ctrl[:6] = HOME
    start = time.perf_counter()
    mujoco.mj_step(model, data, nstep=steps)
    return time.perf_counter() - start


def timing(world_params: WorldParams, seeds: list[int]) -> None:
    plain, bare, framed, steps = [], [], [], 0
    world = World(world_params, render=False)
    for seed in seeds:
        wall, steps = episode(world, seed, frames=0)
        plain.append(wall)
        bare.append(bare_physics(world, steps))
    world.close()
    rendering = World(world_params, render=True)
    resets = []  # one GL context for every scene: only the first reset makes it
    for seed in seeds:
        start = time.perf_counter()
        rendering.reset(seed)
        resets.append(time.perf_counter() - start)
    for seed in seeds:
        framed.append(episode(rendering, seed, frames=5)[0])
    rendering.close()
    ratio = [p / b for p, b in zip(plain, bare, strict=True)]
    print(
        f"episode: {steps} physics steps ({steps * world_params.timestep:.1f} s simulated), median of "
        f"{len(seeds)} scenes"
    )
    print(f"  bare mj_step replay      {statistics.median(bare):.3f} s")
    print(
        f"  reset (build, settle, render context) {statistics.median(resets):.3f} s "
        f"(first, with the GL context: {resets[0]:.3f} s)"
    )
    print(
        f"  episode, no frames       {statistics.median(plain):.3f} s"
        f"  = {statistics.median(ratio):.2f}x bare "
        f"(target <= 2.0x; range {min(ratio):.2f}-{max(ratio):.2f})"
    )
    print(
        f"  episode, five {world_params.camera_width}x{world_params.camera_height} frames "
        f"{statistics.median(framed):.3f} s (target <= 0.7 s; range {min(framed):.3f}-{max(framed):.3f})"
    )


def ordering(world_params: WorldParams, scenes: int, first_seed: int) -> None:
    world = World(world_params, render=False)
    errors, soft_k, hard_k, picks, failures = [], [], [], [], []
    for seed in tqdm(range(first_seed, first_seed + scenes), desc="scenes", unit="scene"):
        scene = world.reset(seed)
        for obj in scene.objects:
            touch = world.execute("touch", obj.object_id)
            weigh = world.execute("weigh", obj.object_id)
            for result in (touch, weigh):
                if not result.motion_ok:
                    failures.append(f"seed {seed} {result.skill} {obj.truth.material}: {result.failure}")
            if touch.motion_ok:
                (soft_k if obj.truth.soft else hard_k).append(touch.readings.stiffness)
            if weigh.motion_ok:
                errors.append(weigh.readings.mass_g / (obj.truth.mass_kg * 1000.0) - 1.0)
        pick = world.execute("pick_up", scene.target_id)
        picks.append(bool(pick.in_container))
        if not pick.in_container:
            failures.append(
                f"seed {seed} pick_up {scene.target_material}: {pick.failure or 'not in container'}"
            )
    world.close()
    errors_abs = np.abs(errors)
    print(
        f"physics on {scenes} scenes ({len(errors)} weighings, "
        f"{len(soft_k)} soft and {len(hard_k)} hard touches)"
    )
    print(
        f"  weigh: {np.mean(errors_abs <= 0.05):.1%} within 5% of the true mass (target 100%); "
        f"median |error| {np.median(errors_abs):.2%}, max {errors_abs.max():.2%}"
    )
    print(
        f"  touch: softest hard object {min(hard_k):.0f} N/m, stiffest soft object {max(soft_k):.0f} N/m; "
        f"every soft reads softer than every hard: {max(soft_k) < min(hard_k)}"
    )
    print(f"  pick_up of the target: {np.mean(picks):.1%} in the container (target >= 99%)")
    for line in failures[:10]:
        print(f"  failure: {line}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--scenes", type=int, default=100)
    parser.add_argument("--timing-seeds", type=int, default=5)
    parser.add_argument("--first-seed", type=int, default=5000)
    args = parser.parse_args()
    world_params = load_params(args.params).world
    timing(world_params, list(range(args.first_seed, args.first_seed + args.timing_seeds)))
    ordering(world_params, args.scenes, args.first_seed)


if __name__ == "__main__":
    main()

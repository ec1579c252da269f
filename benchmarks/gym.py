"""Benchmarks of the Gymnasium environment and of the Hugging Face export.

Prints (1) steps per second of `matcha/ChatTabletop-v0` beside `run_episode` (what `matcha episode`
runs, here with the `replay:` agent) on the same seeds and the same lines, both rendering the
camera after every skill as `generate` does, per wall second and per CPU second of this process
(on a shared machine the CPU figure is the steadier; one torch thread, as in `generate`'s
workers; target: the environment at >= 95% of `run_episode`'s speed; `run_episode` without
rendering, as `matcha episode` without `--out` runs, is printed beside); and (2) the time and
size of `matcha export` (chat and `--format hf`) for N recorded `bayes` episodes made as the
demonstrations are (2, 3 and 4 objects, both sound modes, held-out clips), extrapolated to the
900 demonstration episodes of the default `dvc repro` (linear in the episodes: each is read and
written once), and the hf export's peak memory.

    .venv/bin/python -m benchmarks.gym [--root .] [--seeds 20] [--repeats 5] [--export-episodes 30]

`--root` is a checkout where `dvc repro` (or `dvc repro calibrate`) made the models.
"""

from __future__ import annotations

import argparse
import dataclasses
import resource
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import gymnasium
from tqdm import tqdm

import pipeline.gym
from benchmarks.common import measure
from pipeline.cli import main as matcha
from pipeline.episodes.episode import run_episode
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec
from pipeline.params import load_params
from pipeline.record.writer import McapRecorder
from pipeline.types import ClipPool, SoundMode

DEMONSTRATION_EPISODES = 900  # finetune.demo_episodes (50) × 18 cells (finetune/demonstrations.py)


def lines_for(names: list[str]) -> list[str]:
    """Every skill once (knocks on all objects), a line without a command, a pick, an explanation."""
    return [
        *(f"> robot.knock_on({name})" for name in names),
        "Let me think.",
        f"> robot.touch({names[0]})",
        f"> robot.weigh({names[-1]})",
        f"> robot.pick_up({names[-1]})",
        "It sounded like the material I was asked for.",
    ]


def env_episode(env: gymnasium.Env, seed: int, lines: list[str]) -> tuple[int, tuple[float, float]]:
    """Steps and (wall, CPU) seconds of one episode driven through the environment."""

    def drive() -> int:
        env.reset(seed=seed)
        steps = 0
        for line in lines[:-1]:
            steps += 1
            _, _, terminated, truncated, _ = env.step(line)
            if terminated or truncated:
                break
        env.unwrapped.explain(lines[-1])
        return steps

    run = measure(drive)
    return run.value, (run.wall_s, run.cpu_s)


def runner_episode(runtime: EpisodeRuntime, seed: int, script: Path) -> tuple[int, tuple[float, float]]:
    """Steps and (wall, CPU) seconds of the same episode run by `run_episode` with the replay agent."""
    run = measure(lambda: run_episode(EpisodeSpec(f"replay:{script}", SoundMode.DISTINCT, seed), runtime))
    if not run.value.complete:
        raise RuntimeError(f"replayed episode {seed} failed: {run.value.error}")
    return run.value.rounds, (run.wall_s, run.cpu_s)


def bench_steps(root: Path, seeds: list[int], repeats: int, scratch: Path) -> None:
    import torch

    torch.set_num_threads(1)  # as in generate's workers: CPU time is then the episode's own
    params = load_params(root / "params.yaml")
    env = gymnasium.make(pipeline.gym.ENV_ID, root=root)
    rendering = EpisodeRuntime(params, root=root)
    plain = EpisodeRuntime(params, render=False, root=root)
    scripts = {}
    for seed in seeds:
        _, info = env.reset(seed=seed)
        scripts[seed] = lines_for(info["objects"])
        (scratch / f"{seed}.txt").write_text("\n".join(scripts[seed]) + "\n", encoding="utf-8")
    runs = {
        "environment": lambda seed: env_episode(env, seed, scripts[seed]),
        "run_episode": lambda seed: runner_episode(rendering, seed, scratch / f"{seed}.txt"),
        "run_episode, no rendering": lambda seed: runner_episode(plain, seed, scratch / f"{seed}.txt"),
    }
    for run in runs.values():  # warm up: models loaded, worlds built
        run(seeds[0])
    rates: dict[str, dict[str, list[float]]] = {name: {"wall": [], "cpu": []} for name in runs}
    with tqdm(total=repeats * len(seeds) * len(runs), desc="steps", unit="episode") as bar:
        for repeat in range(repeats):
            order = list(runs) if repeat % 2 == 0 else list(reversed(runs))  # alternate against drift
            spent = {name: [0, 0.0, 0.0] for name in runs}
            for seed in seeds:
                for name in order:
                    steps, (wall, cpu) = runs[name](seed)
                    spent[name][0] += steps
                    spent[name][1] += wall
                    spent[name][2] += cpu
                    bar.update()
            for name, (steps, wall, cpu) in spent.items():
                rates[name]["wall"].append(steps / wall)
                rates[name]["cpu"].append(steps / cpu)
    env.close()
    steps = sum(len(scripts[seed]) - 1 for seed in seeds)
    print(f"steps per second over {len(seeds)} seeds ({steps} steps a pass), median of {repeats} passes:")
    print(f"  {'':28s} {'per wall second':>16s} {'per CPU second':>16s}")
    for name, rate in rates.items():
        print(f"  {name:28s} {statistics.median(rate['wall']):16.2f} {statistics.median(rate['cpu']):16.2f}")
    for clock in ("wall", "cpu"):
        ratio = statistics.median(rates["environment"][clock]) / statistics.median(
            rates["run_episode"][clock]
        )
        print(f"  environment / run_episode per {clock} second: {ratio:.1%}   target >= 95%")


def bench_export(root: Path, episodes: int, scratch: Path) -> None:
    params = load_params(root / "params.yaml")
    folder = scratch / "episodes"
    runtimes = {}
    specs = [
        EpisodeSpec("bayes", mode, 100000 + i, "paper")
        for i in range(episodes // 2 + episodes % 2)
        for mode in SoundMode
    ][:episodes]
    for index, spec in enumerate(tqdm(specs, desc="record", unit="episode")):
        objects = (2, 3, 4)[index % 3]  # the demonstrations' object counts
        if objects not in runtimes:
            world = dataclasses.replace(params.world, objects=objects)
            scoped = dataclasses.replace(params, world=world)
            runtimes[objects] = EpisodeRuntime(scoped, root=root, pool=ClipPool.HELD_OUT)  # as demonstrations
        out = folder / f"{spec.setting}-{objects}obj"
        out.mkdir(parents=True, exist_ok=True)
        with McapRecorder(out / f"{spec.episode_id}.mcap") as recorder:
            run_episode(spec, runtimes[objects], recorder)
    recordings = sum(path.stat().st_size for path in folder.rglob("*.mcap"))
    export = ["--params", str(root / "params.yaml"), "export", str(folder)]
    timings = {}
    for name, options in (("chat", []), ("hf", ["--format", "hf"])):
        out = scratch / f"export-{name}"
        run = measure(lambda out=out, options=options: matcha([*export, "--out", str(out), *options]))
        if run.value != 0:
            raise RuntimeError(f"matcha export --format {name} failed")
        seconds = run.wall_s
        size = sum(path.stat().st_size for path in out.rglob("*") if path.is_file())
        timings[name] = (seconds, size)
    # peak memory: the same hf export in a process of its own (shards bound it, not the episode count)
    command = [
        sys.executable,
        "-m",
        "pipeline.cli",
        *export,
        "--out",
        str(scratch / "export-rss"),
        "--format",
        "hf",
    ]
    subprocess.run(command, check=True, capture_output=True)
    peak_mb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
    scale = DEMONSTRATION_EPISODES / episodes
    print(
        f"export of {episodes} episodes ({recordings / 1e6:.1f} MB of recordings), extrapolated ×{scale:.0f}:"
    )
    for name, (seconds, size) in timings.items():
        whole = f"~{seconds * scale / 60:.1f} min, ~{size * scale / 1e6:.0f} MB"
        print(
            f"  --format {name:4s} {seconds:6.1f} s, {size / 1e6:7.2f} MB → {DEMONSTRATION_EPISODES}: {whole}"
        )
    print(f"  --format hf peak memory (its own process): {peak_mb:.0f} MB")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=Path("."))
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--export-episodes", type=int, default=30)
    parser.add_argument("--skip-steps", action="store_true")
    parser.add_argument("--skip-export", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="matcha-bench-gym-") as scratch:
        if not args.skip_steps:
            bench_steps(args.root, list(range(1000, 1000 + args.seeds)), args.repeats, Path(scratch))
        if not args.skip_export:
            bench_export(args.root, args.export_episodes, Path(scratch))


if __name__ == "__main__":
    main()

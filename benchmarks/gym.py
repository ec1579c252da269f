"""Benchmarks of the Gymnasium environment and of the Hugging Face export.

Prints (1) steps per second of `matcha/ChatTabletop-v0` beside `run_episode` (what `matcha episode`
runs, here with the `replay:` agent) on the same seeds and the same lines, both rendering the
camera after every skill as `generate` does (target: the environment at >= 95% of `run_episode`'s
speed; `run_episode` without rendering, as `matcha episode` without `--out` runs, is printed
beside), and (2) the time and size of `matcha export --format hf` for N recorded episodes, and
both extrapolated to the 900 demonstration episodes of the default `dvc repro` (linear in the
episodes: every episode is read and written once).

    .venv/bin/python -m benchmarks.gym [--root .] [--seeds 20] [--repeats 3] [--export-episodes 30]

`--root` is a checkout where `dvc repro` (or `dvc repro calibrate`) made the models.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import tempfile
import time
from pathlib import Path

import gymnasium
from tqdm import tqdm

import pipeline.gym
from pipeline.cli import main as matcha
from pipeline.episodes.episode import run_episode
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec
from pipeline.params import load_params
from pipeline.record.writer import McapRecorder
from pipeline.types import SoundMode

DEMONSTRATION_EPISODES = 900  # finetune.demo_episodes (150) × demo_objects (3) × sound modes (2)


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


def env_episode(env: gymnasium.Env, seed: int, lines: list[str]) -> tuple[int, float]:
    """(steps, seconds) of one episode driven through the environment."""
    started = time.perf_counter()
    env.reset(seed=seed)
    steps = 0
    for line in lines[:-1]:
        steps += 1
        _, _, terminated, truncated, _ = env.step(line)
        if terminated or truncated:
            break
    env.unwrapped.explain(lines[-1])
    return steps, time.perf_counter() - started


def runner_episode(runtime: EpisodeRuntime, seed: int, script: Path) -> tuple[int, float]:
    """(steps, seconds) of the same episode run by `run_episode` with the replay agent."""
    started = time.perf_counter()
    outcome = run_episode(EpisodeSpec(f"replay:{script}", SoundMode.DISTINCT, seed), runtime)
    if not outcome.complete:
        raise RuntimeError(f"replayed episode {seed} failed: {outcome.error}")
    return outcome.rounds, time.perf_counter() - started


def bench_steps(root: Path, seeds: list[int], repeats: int, scratch: Path) -> None:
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
    totals = {name: [] for name in runs}
    with tqdm(total=repeats * len(seeds) * len(runs), desc="steps", unit="episode") as bar:
        for repeat in range(repeats):
            order = list(runs) if repeat % 2 == 0 else list(reversed(runs))  # alternate against drift
            per_repeat = {name: [0, 0.0] for name in runs}
            for seed in seeds:
                for name in order:
                    steps, seconds = runs[name](seed)
                    per_repeat[name][0] += steps
                    per_repeat[name][1] += seconds
                    bar.update()
            for name, (steps, seconds) in per_repeat.items():
                totals[name].append(steps / seconds)
    env.close()
    steps = sum(len(scripts[seed]) - 1 for seed in seeds)
    print(
        f"steps per second over {len(seeds)} seeds ({steps} steps each pass), best and median of {repeats}:"
    )
    for name, rates in totals.items():
        print(f"  {name:28s} best {max(rates):7.2f}   median {statistics.median(rates):7.2f}")
    ratio = max(totals["environment"]) / max(totals["run_episode"])
    median_ratio = statistics.median(totals["environment"]) / statistics.median(totals["run_episode"])
    print(f"  environment / run_episode: {ratio:.1%} (best), {median_ratio:.1%} (median)   target >= 95%")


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
            runtimes[objects] = EpisodeRuntime(dataclasses.replace(params, world=world), root=root)
        out = folder / f"{spec.setting}-{objects}obj"
        out.mkdir(parents=True, exist_ok=True)
        with McapRecorder(out / f"{spec.episode_id}.mcap") as recorder:
            run_episode(spec, runtimes[objects], recorder)
    recordings = sum(path.stat().st_size for path in folder.rglob("*.mcap"))
    timings = {}
    for name, options in (("chat", []), ("hf", ["--format", "hf"])):
        out = scratch / f"export-{name}"
        started = time.perf_counter()
        assert (
            matcha(
                ["--params", str(root / "params.yaml"), "export", str(folder), "--out", str(out), *options]
            )
            == 0
        )
        seconds = time.perf_counter() - started
        size = sum(path.stat().st_size for path in out.rglob("*") if path.is_file())
        timings[name] = (seconds, size)
    scale = DEMONSTRATION_EPISODES / episodes
    print(
        f"export of {episodes} episodes ({recordings / 1e6:.1f} MB of recordings), extrapolated ×{scale:.0f}:"
    )
    for name, (seconds, size) in timings.items():
        whole = f"~{seconds * scale / 60:.1f} min, ~{size * scale / 1e6:.0f} MB"
        print(
            f"  --format {name:4s} {seconds:6.1f} s, {size / 1e6:7.2f} MB → {DEMONSTRATION_EPISODES}: {whole}"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--root", type=Path, default=Path("."))
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--repeats", type=int, default=3)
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

"""Agent benchmarks: SmolLM2 turn latency through llama.cpp on 2 cores, and planner success rates.

Prints its figures (targets: first LLM turn of an episode <= 5 s, later turns <= 0.5 s; on 200 seeds
`bayes` >= 97 % success with distinct and >= 90 % with indistinct sound descriptions, with fewer
actions per episode than `sound_rule`).

    .venv/bin/python -m benchmarks.agent [--seeds 200] [--gguf-episodes 3] [--skip-gguf] [--skip-planners]
"""

from __future__ import annotations

import argparse
import os
import statistics
from dataclasses import replace

from tqdm import tqdm

from benchmarks.common import CallTimes, measure
from eval.scores import score_outcomes
from pipeline.episodes.episode import run_episode
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec
from pipeline.params import Params, load_params
from pipeline.types import Protocol, SoundMode


def pin_to_two_cores() -> str:
    """Run on two CPU cores, like the target machine."""
    cores = sorted(os.sched_getaffinity(0))[:2]
    os.sched_setaffinity(0, cores)
    return ",".join(map(str, cores))


def bench_gguf(params: Params, episodes: int, first_seed: int, threads: int, root: str) -> None:
    """Latency of SmolLM2 turns: the first turn of the first episode evaluates the few-shot prefix."""
    from pipeline.agent.backends.gguf import GGUFBackend

    agent = params.agent
    uncached = replace(  # measure the model, not the response cache
        params, agent=replace(agent, cache=False, gguf=replace(agent.gguf, n_threads=threads))
    )
    load_s = measure(  # the model the agent reuses
        lambda: GGUFBackend(agent.gguf.model, n_ctx=agent.gguf.n_ctx, n_threads=threads)
    ).wall_s
    runtime = EpisodeRuntime(uncached, render=False, root=root)
    firsts, laters = [], []
    for i in range(episodes):
        times = CallTimes()
        outcome = run_episode(EpisodeSpec("gguf", SoundMode.DISTINCT, first_seed + i), runtime, times)
        if not outcome.complete:
            raise RuntimeError(f"gguf episode failed: {outcome.error}")
        firsts.append(times.latencies[0])
        laters.extend(times.latencies[1:])
        print(
            f"  episode {i}: {len(times.latencies)} LLM calls, first {times.latencies[0]:.2f} s, "
            f"rounds {outcome.rounds}, invalid {outcome.invalid_commands}, end {outcome.end_reason}"
        )
    print(f"gguf SmolLM2 ({threads} thread(s)): model load {load_s:.2f} s")
    print(f"  first turn, first episode (prefix evaluated): {firsts[0]:.2f} s   target <= 5 s")
    if len(firsts) > 1:
        print(f"  first turn, later episodes (prefix reused):   median {statistics.median(firsts[1:]):.3f} s")
    if laters:
        laters.sort()
        p95 = laters[min(len(laters) - 1, int(0.95 * len(laters)))]
        print(
            f"  later turns: median {statistics.median(laters):.3f} s, p95 {p95:.3f} s, "
            f"n={len(laters)}   target <= 0.5 s"
        )


def bench_planners(
    params: Params,
    seeds: int,
    first_seed: int,
    agents: list[str],
    protocols: list[Protocol],
    sound_modes: list[SoundMode],
    root: str,
) -> None:
    """Success rate and actions per episode of the planners on `seeds` seeds per protocol and sound mode."""
    runtime = EpisodeRuntime(params, render=False, root=root)
    print(
        f"planners on {seeds} seeds (from {first_seed}), scored as the report scores them (complete "
        "episodes); actions include the final pick_up"
    )
    print(
        f"  {'protocol':<9} {'agent':<11} {'sound mode':<11} {'success':>8} {'actions/episode':>16} "
        f"{'errors':>7}",
        flush=True,
    )
    for protocol in protocols:
        for sound_mode in sound_modes:
            for agent in agents:
                label = f"{protocol}-{agent}-{sound_mode}"
                outcomes = [
                    run_episode(EpisodeSpec(agent, sound_mode, seed, protocol), runtime)
                    for seed in tqdm(range(first_seed, first_seed + seeds), desc=label, leave=False)
                ]
                errors = [outcome.error for outcome in outcomes if not outcome.complete]
                if errors:
                    print(f"  {label}: {errors[0]}")
                score = score_outcomes(label, str(protocol), agent, str(sound_mode), outcomes)
                rate = "—" if score.success_rate is None else f"{100 * score.success_rate:.2f}%"
                per_episode = sum(score.mean_actions.values())
                print(
                    f"  {protocol:<9} {agent:<11} {sound_mode:<11} {rate:>8} {per_episode:16.2f} "
                    f"{score.incomplete:7d}",
                    flush=True,
                )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--root", default=".", help="folder holding models/ and datasets/ (default: here)")
    parser.add_argument("--seeds", type=int, default=200)
    parser.add_argument("--first-seed", type=int, default=1000)
    parser.add_argument("--gguf-episodes", type=int, default=3)
    parser.add_argument("--gguf-threads", type=int, default=2, help="llama.cpp threads (the target: 2 cores)")
    parser.add_argument("--agents", nargs="+", default=["bayes", "sound_rule", "random"])
    parser.add_argument("--sound-modes", nargs="+", type=SoundMode, default=list(SoundMode))
    parser.add_argument(  # planners do not run under paraphrased (pipeline/protocols/paraphrased.py)
        "--protocols", nargs="+", type=Protocol, default=[Protocol.PAPER, Protocol.EXTENDED]
    )
    parser.add_argument("--skip-gguf", action="store_true")
    parser.add_argument("--skip-planners", action="store_true")
    args = parser.parse_args()
    params = load_params(args.params)
    print(f"pinned to CPU cores {pin_to_two_cores()}")
    if not args.skip_gguf:
        bench_gguf(params, args.gguf_episodes, args.first_seed, args.gguf_threads, args.root)
    if not args.skip_planners:
        bench_planners(
            params, args.seeds, args.first_seed, args.agents, args.protocols, args.sound_modes, args.root
        )


if __name__ == "__main__":
    main()

"""Fine-tuned agent benchmark: success, invalid commands, epistemic actions and turn latency.

Runs the `finetuned` agent (models/agent) and the `bayes` planner on the same evaluation seeds in
both sound modes, then the fine-tuned agent on a held-out seed range it was not trained on.
Targets: success >= 95 % distinct and >= 90 % indistinct, invalid-command rate < 1 %,
epistemic actions per episode <= bayes + 0.5, median agent turn <= 1 s (2 cores, response cache off).

    .venv/bin/python -m benchmarks.finetune [--episodes 50] [--heldout-episodes 25] [--threads 1]
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import dataclass, field, replace

from tqdm import tqdm

from pipeline.agent.observers import NullObserver
from pipeline.episodes.episode import run_episode
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec
from pipeline.params import Params, load_params
from pipeline.types import EXPLORING_SKILLS, LLMCall, Protocol

FINETUNED = "finetuned"


class CallTimes(NullObserver):
    """The latency of every LLM call of one episode (the last one answers the explanation question)."""

    def __init__(self) -> None:
        self.latencies: list[float] = []

    def on_llm_call(self, call: LLMCall) -> None:
        self.latencies.append(call.latency_s)


@dataclass
class Tally:
    """Outcomes of one agent on one seed range and sound mode."""

    episodes: int = 0
    successes: int = 0
    incomplete: int = 0
    rounds: int = 0
    invalid: int = 0
    epistemic: int = 0
    command_latencies: list[float] = field(default_factory=list)
    all_latencies: list[float] = field(default_factory=list)

    def line(self, label: str) -> str:
        n = max(self.episodes, 1)
        text = (
            f"  {label:<34} success {100 * self.successes / n:6.2f}% ({self.successes}/{self.episodes}), "
            f"invalid {100 * self.invalid / max(self.rounds, 1):5.2f}% of turns, "
            f"epistemic {self.epistemic / n:4.2f}/episode, incomplete {self.incomplete}"
        )
        if self.command_latencies:
            text += (
                f", median turn {statistics.median(self.all_latencies):.2f} s "
                f"(commands {statistics.median(self.command_latencies):.2f} s)"
            )
        return text


def run_range(runtime: EpisodeRuntime, agent: str, mode: str, seeds: range, protocol: Protocol) -> Tally:
    """Run `agent` on `seeds` in sound mode `mode` under `protocol`."""
    tally = Tally()
    for seed in tqdm(seeds, desc=f"{agent}-{mode}", unit="episode", leave=False):
        times = CallTimes()
        outcome = run_episode(EpisodeSpec(agent, mode, seed, protocol), runtime, times)
        tally.episodes += 1
        tally.successes += outcome.success
        tally.incomplete += not outcome.complete
        tally.rounds += outcome.rounds
        tally.invalid += outcome.invalid_commands
        tally.epistemic += sum(outcome.actions.get(skill, 0) for skill in EXPLORING_SKILLS)
        if times.latencies:
            tally.command_latencies += times.latencies[:-1]  # the last call is the explanation
            tally.all_latencies += times.latencies
        if not outcome.complete and tally.incomplete == 1:
            print(f"  {agent}-{mode} seed {seed}: {outcome.error}")
    return tally


def benchmark_params(params: Params, threads: int, runtime: str, objects: int) -> Params:
    """The parameters with the response cache off (measure the model), the agent's threads and
    runtime, and `objects` objects per scene."""
    hf = replace(params.agent.hf, n_threads=threads, runtime=runtime)
    return replace(
        params, agent=replace(params.agent, cache=False, hf=hf), world=replace(params.world, objects=objects)
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--episodes", type=int, default=50, help="evaluation episodes per sound mode")
    parser.add_argument("--first-seed", type=int, help="first evaluation seed (default: generate.first_seed)")
    parser.add_argument("--heldout-episodes", type=int, default=25, help="held-out episodes per sound mode")
    parser.add_argument("--heldout-first-seed", type=int, default=200000)
    parser.add_argument("--threads", type=int, default=1, help="threads of the agent (default 1)")
    parser.add_argument("--runtime", choices=["llama_cpp", "transformers"], default="llama_cpp")
    parser.add_argument("--protocol", choices=[str(p) for p in Protocol], default="paper")
    parser.add_argument("--objects", type=int, default=3, help="objects per evaluation scene (default 3)")
    parser.add_argument(
        "--heldout-objects", type=int, nargs="+", default=[2, 3, 4], help="object counts of held-out scenes"
    )
    parser.add_argument("--sound-modes", nargs="+", default=["distinct", "indistinct"])
    args = parser.parse_args()
    loaded = load_params(args.params)
    protocol = Protocol(args.protocol)
    params = benchmark_params(loaded, args.threads, args.runtime, args.objects)
    first = params.generate.first_seed if args.first_seed is None else args.first_seed
    runtime = EpisodeRuntime(params, render=False)
    started = time.perf_counter()
    runtime.agent(FINETUNED, protocol)
    print(
        f"fine-tuned agent loaded in {time.perf_counter() - started:.1f} s ({args.runtime}, "
        f"{args.threads} thread(s)); protocol {protocol}, {args.objects} objects"
    )
    evaluation = range(first, first + args.episodes)
    heldout = range(args.heldout_first_seed, args.heldout_first_seed + args.heldout_episodes)
    shown = {
        name: f"{seeds.start}-{seeds.stop - 1}" for name, seeds in [("eval", evaluation), ("held", heldout)]
    }
    print(f"evaluation seeds {shown['eval']}; held-out seeds {shown['held']}")
    for mode in args.sound_modes:
        tuned = run_range(runtime, FINETUNED, mode, evaluation, protocol)
        bayes = run_range(runtime, "bayes", mode, evaluation, protocol)
        print(f"{mode}:", flush=True)
        print(tuned.line("finetuned, evaluation seeds"), flush=True)
        print(bayes.line("bayes, evaluation seeds"), flush=True)
        margin = tuned.epistemic / max(tuned.episodes, 1) - bayes.epistemic / max(bayes.episodes, 1)
        print(f"  epistemic actions vs bayes: {margin:+.2f}/episode (target <= +0.50)", flush=True)
        for objects in args.heldout_objects if args.heldout_episodes else []:
            scoped = EpisodeRuntime(
                benchmark_params(loaded, args.threads, args.runtime, objects), render=False
            )
            tally = run_range(scoped, FINETUNED, mode, heldout, protocol)
            print(tally.line(f"finetuned, held-out seeds, {objects} objects"), flush=True)


if __name__ == "__main__":
    main()

"""Fine-tuned agent benchmark: success, invalid commands, epistemic actions and turn latency.

Runs the `finetuned` agent (models/agent) in every cell {protocol} x {sound mode} x {2, 3, 4
objects} on seeds no demonstration and no default evaluation uses (refused otherwise), and the
`bayes` planner on the same seeds for comparison. The `paraphrased` cells (held-out wording) have
no target and no bayes row. Targets, under `paper` and `extended`: success >= 95 % and invalid
commands < 1 % in every cell, epistemic actions per episode <= bayes + 0.5, median agent turn
<= 1 s (2 cores, response cache off). Each cell's line ends with the seeds it failed (replay one with
`matcha episode --agent finetuned --protocol ... --seed ...`).

    .venv/bin/python -m benchmarks.finetune [--episodes 25] [--protocols paper extended ...] [--threads 1]
        [--table benchmarks/data/paraphrases_b.tsv]   # the paraphrased cells in another's wording (or _c)
"""

from __future__ import annotations

import argparse
import statistics
from dataclasses import dataclass, field, replace
from itertools import product
from pathlib import Path

from tqdm import tqdm

from benchmarks.common import CallTimes, measure
from eval.scores import SettingScore, score_outcomes
from finetune.demonstrations import demonstration_seeds
from pipeline.agent.spec import parse_agent_spec
from pipeline.digests import file_sha256
from pipeline.episodes.episode import run_episode
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec
from pipeline.params import Params, ParamsError, load_params
from pipeline.protocols import check_protocols
from pipeline.types import EXPLORING_SKILLS, Protocol

FINETUNED = "finetuned"
TARGET_PROTOCOLS = (Protocol.PAPER, Protocol.EXTENDED)  # the cells with a target (and a bayes row)


@dataclass
class Tally:
    """Outcomes of one agent on one seed range and sound mode, scored as the report scores them
    (`eval.scores`: rates over complete episodes)."""

    score: SettingScore
    command_latencies: list[float] = field(default_factory=list)
    all_latencies: list[float] = field(default_factory=list)
    failed_seeds: list[int] = field(default_factory=list)  # complete episodes that picked the wrong object

    @property
    def epistemic(self) -> float:
        """Epistemic actions per complete episode."""
        return sum(self.score.mean_actions.get(skill, 0.0) for skill in EXPLORING_SKILLS)

    def line(self, label: str) -> str:
        score = self.score
        rate = 100 * (score.success_rate or 0.0)
        text = (
            f"  {label:<34} success {rate:6.2f}% ({score.successes}/{score.complete}), "
            f"invalid {100 * (score.invalid_command_rate or 0.0):5.2f}% of command lines, "
            f"epistemic {self.epistemic:4.2f}/episode, incomplete {score.incomplete}"
        )
        if self.command_latencies:
            text += (
                f", median turn {statistics.median(self.all_latencies):.2f} s "
                f"(commands {statistics.median(self.command_latencies):.2f} s)"
            )
        if self.failed_seeds:
            text += f"; failed: seed {', '.join(map(str, self.failed_seeds))}"
        return text


def run_range(runtime: EpisodeRuntime, agent: str, mode: str, seeds: range, protocol: Protocol) -> Tally:
    """Run `agent` on `seeds` in sound mode `mode` under `protocol`."""
    outcomes, command_latencies, all_latencies = [], [], []
    for seed in tqdm(seeds, desc=f"{agent}-{mode}", unit="episode", leave=False):
        times = CallTimes()
        outcome = run_episode(EpisodeSpec(agent, mode, seed, protocol), runtime, times)
        outcomes.append(outcome)
        if times.latencies:
            command_latencies += times.latencies[:-1]  # the last call is the explanation
            all_latencies += times.latencies
        if not outcome.complete and all(o.complete for o in outcomes[:-1]):
            print(f"  {agent}-{mode} seed {seed}: {outcome.error}")
    score = score_outcomes(f"{protocol}-{agent}-{mode}", str(protocol), agent, mode, outcomes)
    failed = [
        seed
        for seed, outcome in zip(seeds, outcomes, strict=True)
        if outcome.complete and not outcome.success
    ]
    return Tally(score, command_latencies, all_latencies, failed)


def benchmark_params(params: Params, threads: int, runtime: str, objects: int) -> Params:
    """The parameters with the response cache off (measure the model), the agent's threads and
    runtime, and `objects` objects per scene."""
    hf = replace(params.agent.hf, n_threads=threads, runtime=runtime)
    return replace(
        params, agent=replace(params.agent, cache=False, hf=hf), world=replace(params.world, objects=objects)
    )


def with_table(params: Params, table: Path | None, source: str) -> Params:
    """The parameters with `table` as the paraphrase table of the `paraphrased` cells (None: theirs),
    checked as `matcha` checks it (a table that cannot reword every sentence: ParamsError)."""
    if table is not None:
        protocols = params.protocols
        params = replace(
            params, protocols=replace(protocols, paraphrased=replace(protocols.paraphrased, table=table))
        )
    check_protocols(params.protocols, source)
    return params


def unused_seeds(params: Params, seeds: range) -> None:
    """Refuse seeds a demonstration or the default evaluation uses: the cells measure unseen scenes."""
    generate = params.generate
    taken = {
        "demonstration": set(demonstration_seeds(params)),
        "evaluation (generate)": set(range(generate.first_seed, generate.first_seed + generate.episodes)),
    }
    for name, used in taken.items():
        if used & set(seeds):
            raise SystemExit(f"--first-seed: seeds {seeds.start}-{seeds.stop - 1} overlap the {name} seeds")


def load_time(runtime: EpisodeRuntime, protocol: Protocol) -> float:
    """Seconds to load the fine-tuned agent into `runtime`."""
    agent = parse_agent_spec(FINETUNED)
    return measure(lambda: runtime.agent(agent, runtime.protocol(protocol))).wall_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--episodes", type=int, default=25, help="episodes per cell")
    parser.add_argument("--first-seed", type=int, default=200000, help="first seed of every cell")
    parser.add_argument("--threads", type=int, default=1, help="threads of the agent (default 1)")
    parser.add_argument("--runtime", choices=["llama_cpp", "transformers"], default="llama_cpp")
    parser.add_argument(
        "--protocols", nargs="+", choices=[str(p) for p in Protocol], default=[str(p) for p in Protocol]
    )
    parser.add_argument("--objects", type=int, nargs="+", default=[2, 3, 4], help="object counts")
    parser.add_argument("--sound-modes", nargs="+", default=["distinct", "indistinct"])
    parser.add_argument("--no-bayes", action="store_true", help="skip the bayes comparison")
    parser.add_argument(
        "--table",
        type=Path,
        help="paraphrase table of the paraphrased cells (default: protocols.paraphrased.table), e.g. "
        "benchmarks/data/paraphrases_b.tsv or _c.tsv, written apart from the shipped one and the forms",
    )
    args = parser.parse_args()
    try:
        loaded = with_table(load_params(args.params), args.table, args.params)
    except ParamsError as error:
        raise SystemExit(f"benchmarks.finetune: {error}") from None
    seeds = range(args.first_seed, args.first_seed + args.episodes)
    unused_seeds(loaded, seeds)
    print(f"seeds {seeds.start}-{seeds.stop - 1} in every cell ({args.runtime}, {args.threads} thread(s))")
    if Protocol.PARAPHRASED in map(Protocol, args.protocols):
        table = loaded.protocols.paraphrased.table
        print(f"paraphrased cells in the wording of {table} (sha256 {file_sha256(table)[:12]}…)")
    runtimes = {  # one a scene size: it loads the models and agents once for every cell of that size
        objects: EpisodeRuntime(benchmark_params(loaded, args.threads, args.runtime, objects), render=False)
        for objects in args.objects
    }
    latencies: list[float] = []
    for protocol, mode, objects in product(map(Protocol, args.protocols), args.sound_modes, args.objects):
        runtime = runtimes[objects]
        if not latencies:
            print(f"fine-tuned agent loaded in {load_time(runtime, protocol):.1f} s")
        tuned = run_range(runtime, FINETUNED, mode, seeds, protocol)
        latencies += tuned.all_latencies
        print(tuned.line(f"{protocol} {mode} {objects} obj, finetuned"), flush=True)
        if args.no_bayes or protocol not in TARGET_PROTOCOLS:
            continue
        bayes = run_range(runtime, "bayes", mode, seeds, protocol)
        margin = tuned.epistemic - bayes.epistemic
        print(f"{bayes.line(f'{protocol} {mode} {objects} obj, bayes')}; finetuned {margin:+.2f}", flush=True)
    if latencies:
        print(f"median turn of the fine-tuned agent over every cell: {statistics.median(latencies):.2f} s")


if __name__ == "__main__":
    main()

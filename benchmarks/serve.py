"""Served, is it the same agent? The fine-tuned agent folder served by a real `llama_cpp.server`
(as the README serves it) against the in-process `finetuned` agent, episode for episode.

Runs, on seeds no demonstration and no default evaluation uses (refused otherwise), the in-process
`finetuned` agent, then `openai:<folder>/agent.gguf` in the mode and with the prompt template the
folder's manifest says it is served with (`serving`), then the same in completion mode with the
protocol's own prompt (which warns: an AgentPairingWarning, printed once). For each served pairing:
in how many episodes its agent lines are the in-process agent's, and, for all three, successes and
the median LLM call (for the served ones, the request) latency. Response cache off.

    .venv/bin/python -m benchmarks.serve [--episodes 10] [--agent-folder models/agent] [--threads 1]
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import warnings
from dataclasses import dataclass, replace
from pathlib import Path

from tqdm import tqdm

from benchmarks.finetune import FINETUNED, benchmark_params, unused_seeds
from benchmarks.llama_server import served
from pipeline.agent.agent_folder import AGENT_GGUF, read_manifest, serving
from pipeline.agent.observers import EpisodeEvents
from pipeline.agent.rules import ASSISTANT_SPEAKERS
from pipeline.episodes.episode import run_episode
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec
from pipeline.params import Params, load_params
from pipeline.types import EpisodeOutcome, Protocol

PROMPTED_PROTOCOLS = (Protocol.PAPER, Protocol.EXTENDED)  # the protocols with a prompt setting of their own


@dataclass(frozen=True)
class Episodes:
    """One agent's episodes: the agent lines of each, their outcomes, the latency of every LLM call,
    and the warnings the agent gave (once, when it was built)."""

    lines: list[list[str]]
    outcomes: list[EpisodeOutcome]
    latencies: list[float]
    warnings: list[str]

    def figures(self, call: str) -> str:
        """Successes, incomplete episodes and the median latency of a `call`."""
        successes = sum(outcome.success for outcome in self.outcomes)
        incomplete = sum(not outcome.complete for outcome in self.outcomes)
        median = statistics.median(self.latencies) if self.latencies else float("nan")
        return (
            f"success {successes}/{len(self.outcomes)}, incomplete {incomplete}, median {call} {median:.2f} s"
        )

    def same_lines(self, other: Episodes) -> int:
        """In how many episodes these agent lines are `other`'s."""
        return sum(ours == theirs for ours, theirs in zip(self.lines, other.lines, strict=True))


def run_agent(
    runtime: EpisodeRuntime, agent: str, sound_mode: str, seeds: range, protocol: Protocol
) -> Episodes:
    """Run `agent` on `seeds` in `sound_mode` under `protocol`, catching the warnings it gives."""
    lines, outcomes, latencies = [], [], []
    with warnings.catch_warnings(record=True) as caught:
        for seed in tqdm(seeds, desc=agent, unit="episode", leave=False):
            events = EpisodeEvents()
            outcomes.append(run_episode(EpisodeSpec(agent, sound_mode, seed, protocol), runtime, events))
            lines.append([turn.text for turn in events.turns if turn.speaker in ASSISTANT_SPEAKERS])
            latencies += [call.latency_s for call in events.llm_calls]
    said = dict.fromkeys(f"{warning.category.__name__}: {warning.message}" for warning in caught)
    return Episodes(lines, outcomes, latencies, list(said))


def served_params(params: Params, protocol: Protocol, base_url: str, mode: str, prompt: str) -> Params:
    """`params` asking the server at `base_url` in `mode`, with prompt template `prompt` under
    `protocol`."""
    openai = replace(params.agent.openai, base_url=base_url, mode=mode)
    section = str(protocol)
    prompted = replace(getattr(params.protocols, section), prompt=prompt)
    return replace(
        params,
        agent=replace(params.agent, openai=openai),
        protocols=replace(params.protocols, **{section: prompted}),
    )


def report(label: str, episodes: Episodes, in_process: Episodes | None = None) -> None:
    """Print the warnings `episodes` gave and its figures (beside `in_process`, its lines' match)."""
    for warning in episodes.warnings:
        print(f"  {warning}")
    if in_process is None:
        print(f"  {label:<44} {episodes.figures('call')}", flush=True)
        return
    same = f"same lines as in-process in {episodes.same_lines(in_process)}/{len(episodes.lines)} episodes"
    print(f"  {label:<44} {same}, {episodes.figures('request')}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--agent-folder", type=Path, default=Path("models/agent"))
    parser.add_argument("--episodes", type=int, default=10)
    parser.add_argument("--first-seed", type=int, default=300000)
    parser.add_argument("--protocol", choices=[str(p) for p in PROMPTED_PROTOCOLS], default="paper")
    parser.add_argument("--sound-mode", default="distinct")
    parser.add_argument("--objects", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1, help="threads of the agent and the server")
    args = parser.parse_args()
    protocol = Protocol(args.protocol)
    loaded = load_params(args.params)
    seeds = range(args.first_seed, args.first_seed + args.episodes)
    unused_seeds(loaded, seeds)
    folder: Path = args.agent_folder
    model = folder / AGENT_GGUF
    needs = serving(read_manifest(folder))
    own_prompt = getattr(loaded.protocols, str(protocol)).prompt
    params = benchmark_params(loaded, args.threads, "llama_cpp", args.objects)
    params = replace(params, agent=replace(params.agent, hf=replace(params.agent.hf, model_dir=folder)))
    os.environ.pop("OPENAI_BASE_URL", None)  # it would override the base URL of the server started here
    n_ctx = params.agent.gguf.n_ctx
    print(
        f"seeds {seeds.start}-{seeds.stop - 1}, {protocol}, {args.sound_mode}, {args.objects} objects; "
        f"{model} served by llama_cpp.server (n_ctx {n_ctx}, {args.threads} thread(s))"
    )
    with (
        tempfile.TemporaryDirectory() as logs,
        served(model, Path(logs) / "server.log", n_ctx, args.threads) as url,
    ):
        chat = EpisodeRuntime(served_params(params, protocol, url, needs.mode, needs.prompt), render=False)
        completion = EpisodeRuntime(
            served_params(params, protocol, url, "completion", own_prompt), render=False
        )
        in_process = run_agent(chat, FINETUNED, args.sound_mode, seeds, protocol)
        report(f"in-process {FINETUNED}", in_process)
        served_agent = f"openai:{model}"
        for runtime, mode, prompt in (
            (chat, needs.mode, needs.prompt),
            (completion, "completion", own_prompt),
        ):
            episodes = run_agent(runtime, served_agent, args.sound_mode, seeds, protocol)
            report(f"served, {mode} mode, prompt {prompt!r}", episodes, in_process)


if __name__ == "__main__":
    main()

"""Subcommands of the agent part: `matcha episode` runs one episode and prints its transcript."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(sub: argparse._SubParsersAction) -> None:
    """Add `episode` to the `matcha` parser."""
    episode = sub.add_parser(
        "episode",
        help="run one episode (world x perception x agent) and print its transcript",
        description="Run one episode, print the chat as it unfolds, end with one JSON line of results.",
    )
    episode.add_argument(
        "--agent",
        required=True,
        help="bayes | sound_rule | random | gguf[:PATH] | openai:MODEL | replay:FILE (LLMs may add +grammar)",
    )
    episode.add_argument("--sound-mode", required=True, choices=["distinct", "indistinct"])
    episode.add_argument("--seed", type=int, required=True)
    episode.add_argument("--out", type=Path, help="record the episode to this .mcap file")
    episode.set_defaults(handler=run_episode_command)


def outcome_summary(outcome: object) -> dict[str, object]:
    """The JSON line `matcha episode` ends with."""
    fields = ("success", "rounds", "invalid_commands", "actions", "target", "picked", "end_reason", "error")
    return {name: getattr(outcome, name) for name in fields}


def run_episode_command(args: argparse.Namespace) -> int:
    """Handler of `matcha episode`: 0 when the episode completed (successfully or not), 1 on error."""
    from pipeline.agent.observers import FanOut, TranscriptPrinter
    from pipeline.agent.spec import parse_agent_spec
    from pipeline.episodes import EpisodeRuntime, EpisodeSpec, run_episode
    from pipeline.params import section

    parse_agent_spec(args.agent)  # a bad spec is a usage error, before anything is built
    spec = EpisodeSpec(agent=args.agent, sound_mode=args.sound_mode, seed=args.seed, params_path=args.params)
    runtime = EpisodeRuntime(render=args.out is not None)
    printer = TranscriptPrinter()
    if args.out is None:
        outcome = run_episode(spec, printer, runtime)
    else:
        from pipeline.record.writer import McapRecorder

        args.out.parent.mkdir(parents=True, exist_ok=True)
        world = runtime.world(section(runtime.params(args.params), "world"))
        with McapRecorder(args.out, world) as recorder:
            outcome = run_episode(spec, FanOut(printer, recorder), runtime)
    print(json.dumps(outcome_summary(outcome)), flush=True)
    return 0 if outcome.complete else 1

"""Subcommands `matcha episode` (one episode, transcript as it unfolds) and `matcha generate`."""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.params import MAX_EPISODES, MAX_LOCAL_WORKERS, FieldError, GenerateParams, Params
from pipeline.paths import EPISODES_DIR
from pipeline.types import EpisodeObserver, EpisodeOutcome, Protocol, SoundMode

if TYPE_CHECKING:
    from pipeline.agent.spec import AgentSpec
    from pipeline.episodes.runtime import EpisodeRuntime
    from pipeline.episodes.spec import EpisodeSpec


def non_negative(text: str) -> int:
    """argparse type: an integer >= 0 (the message names the option)."""
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"must not be negative, got {value}")
    return value


def positive(text: str) -> int:
    """argparse type: an integer >= 1."""
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


def register(sub: argparse._SubParsersAction) -> None:
    """Add `episode` and `generate` to the `matcha` parser."""
    from pipeline.agent.spec import GRAMMAR_SUFFIX, valid_agents

    agent_help = f"agent spec: {valid_agents()} (gguf and openai may add {GRAMMAR_SUFFIX})"
    modes = [str(mode) for mode in SoundMode]
    protocols = [str(protocol) for protocol in Protocol]
    protocol_help = (
        "paper: the authors' code, rule by rule (prompt, lines, sentences, lenient invalid commands); "
        "extended: the project's measured sentences, prompt and strict rejection; "
        "paraphrased: extended in held-out wording, every sentence paraphrased (default: paper)"
    )
    episode = sub.add_parser(
        "episode",
        help="run one episode (world x perception x agent) and print its transcript",
        description="Run one episode, print the chat as it unfolds, end with one JSON line of results.",
    )
    episode.add_argument("--agent", required=True, help=agent_help)
    episode.add_argument("--sound-mode", required=True, choices=modes)
    episode.add_argument("--seed", type=non_negative, required=True)
    episode.add_argument("--protocol", choices=protocols, default=str(Protocol.PAPER), help=protocol_help)
    episode.add_argument(
        "--out",
        type=Path,
        help="record the episode to this .mcap file (written under a temporary name, renamed when done)",
    )
    episode.add_argument("--force", action="store_true", help="replace --out when it exists")
    episode.set_defaults(handler=run_episode_command)

    generate = sub.add_parser(
        "generate",
        help="record the episodes of one setting into DIR/<episode_id>.mcap (resumes)",
        description="Run episodes first_seed .. first_seed+N-1 of one setting (protocol × agent × sound "
        "mode) and "
        "record each into DIR/<episode_id>.mcap. Complete recordings made from the same inputs are "
        "kept (a re-run resumes); an episode that fails is recorded as incomplete and the others go on. "
        "Defaults come from the `generate` and `ray` sections of the parameters.",
    )
    generate.add_argument("--agent", required=True, help=agent_help)
    generate.add_argument("--sound-mode", required=True, choices=modes)
    generate.add_argument("--protocol", choices=protocols, default=str(Protocol.PAPER), help=protocol_help)
    generate.add_argument(
        "--episodes",
        type=non_negative,
        help=f"episodes to run, at most {MAX_EPISODES} (default: generate.episodes)",
    )
    generate.add_argument(
        "--first-seed", type=non_negative, help="seed of the first episode (default: generate.first_seed)"
    )
    generate.add_argument(
        "--workers",
        type=positive,
        help=f"parallel workers, at most {MAX_LOCAL_WORKERS} local ones (default: generate.workers)",
    )
    generate.add_argument("--executor", choices=("local", "ray"), help="default: generate.executor")
    generate.add_argument(
        "--out", type=Path, help=f"output folder (default: {EPISODES_DIR}/<protocol>-<agent>-<sound mode>)"
    )
    generate.add_argument(
        "--replace",
        action="store_true",
        help="move recordings in DIR that this setting did not make to DIR/.superseded/<UTC time>/ "
        "instead of refusing",
    )
    generate.set_defaults(handler=run_generate)


def runnable_agent(text: str, protocol: Protocol) -> AgentSpec:
    """The agent of `--agent`, refused before anything is built when it cannot run here or, a
    planner, cannot read `protocol`'s sentences (the held-out wording)."""
    from pipeline.agent.spec import PLANNER_KINDS, parse_agent_spec
    from pipeline.protocols.paraphrased import NO_PLANNERS

    agent = parse_agent_spec(text, runnable=True)
    if protocol is Protocol.PARAPHRASED and agent.kind in PLANNER_KINDS:
        raise ValueError(f"--agent {agent.text} under --protocol {protocol}: {NO_PLANNERS}")
    return agent


def outcome_summary(outcome: EpisodeOutcome) -> dict[str, object]:
    """The JSON line `matcha episode` ends with."""
    fields = ("success", "rounds", "invalid_commands", "actions", "target", "picked", "end_reason", "error")
    return {name: getattr(outcome, name) for name in fields}


def refuse_to_overwrite(out: Path, force: bool, what: str) -> None:
    """A ValueError unless `out` may be written: it does not exist, or `force` (and it is a file)."""
    if out.is_dir():
        raise ValueError(f"{out} is a folder: --out takes the .mcap file to write")
    if out.exists() and not force:
        raise ValueError(f"{out} already exists; pass --force to replace it ({what})")


def record_episode(
    spec: EpisodeSpec, runtime: EpisodeRuntime, printer: EpisodeObserver, args: argparse.Namespace
) -> EpisodeOutcome:
    """Run the episode into a temporary file beside `args.out`, renamed to it once the file is closed.

    A killed run leaves the temporary file (`.<name>.<pid>-<random>.partial`) and `args.out` as it was.
    """
    from pipeline.agent.observers import FanOut
    from pipeline.atomic import unique_temporary_path
    from pipeline.episodes.episode import run_episode
    from pipeline.record.writer import McapRecorder

    temporary = unique_temporary_path(args.out)
    try:
        with McapRecorder(temporary) as recorder:
            outcome = run_episode(spec, runtime, FanOut(printer, recorder))
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    refuse_to_overwrite(
        args.out, args.force, f"it appeared while the episode ran; the recording is {temporary}"
    )
    temporary.replace(args.out)
    return outcome


def run_episode_command(args: argparse.Namespace, params: Params) -> int:
    """Handler of `matcha episode`: 0 when the episode completed (successfully or not), 1 on error."""
    from pipeline.agent.observers import TranscriptPrinter
    from pipeline.episodes.episode import run_episode
    from pipeline.episodes.runtime import EpisodeRuntime
    from pipeline.episodes.spec import EpisodeSpec

    protocol = Protocol(args.protocol)
    agent = runnable_agent(args.agent, protocol)  # a usage error, before anything is built
    if args.out is not None:
        refuse_to_overwrite(args.out, args.force, "nothing was run")
    spec = EpisodeSpec(agent=agent, sound_mode=SoundMode(args.sound_mode), seed=args.seed, protocol=protocol)
    runtime = EpisodeRuntime(params, render=args.out is not None)
    printer = TranscriptPrinter(turn_line=runtime.protocol(spec.protocol).chat.turn_line)
    if args.out is None:
        outcome = run_episode(spec, runtime, printer)
    else:
        outcome = record_episode(spec, runtime, printer, args)
    print(json.dumps(outcome_summary(outcome)), flush=True)
    return 0 if outcome.complete else 1


GENERATE_OPTIONS = ("episodes", "first_seed", "workers", "executor")  # options over `generate.<name>`


def generate_options(args: argparse.Namespace, defaults: GenerateParams) -> GenerateParams:
    """The `generate` parameters with the options given over them, checked as the parameter file
    is: a value out of range is a ValueError naming the option (or the parameter it left as it was)."""
    given = {name: getattr(args, name) for name in GENERATE_OPTIONS if getattr(args, name) is not None}
    try:
        return dataclasses.replace(defaults, **given)
    except FieldError as error:
        where = f"--{error.key.replace('_', '-')}" if error.key in given else f"generate.{error.key}"
        raise ValueError(f"{where} {error.message}") from None


def run_generate(args: argparse.Namespace, params: Params) -> int:
    """Handler of `matcha generate`."""
    from pipeline.executors.base import prepare_worker_environment
    from pipeline.world.gl import RENDERING_ENVIRONMENT

    prepare_worker_environment(RENDERING_ENVIRONMENT)  # before anything imports numpy, mujoco or OpenGL

    from pipeline.episodes.generate import GeneratePlan, generate_setting
    from pipeline.episodes.spec import EpisodeSpec, setting_name

    mode, protocol = SoundMode(args.sound_mode), Protocol(args.protocol)
    agent = runnable_agent(args.agent, protocol)
    options = generate_options(args, params.generate)
    plan = GeneratePlan(
        specs=[EpisodeSpec(agent, mode, options.first_seed + i, protocol) for i in range(options.episodes)],
        workers=options.workers,
        executor=options.executor,
        stop_after_failures=options.stop_after_failures,
        replace=args.replace,
    )
    setting = setting_name(protocol, agent, mode)
    status = generate_setting(plan, params, args.out or EPISODES_DIR / setting, setting)
    sys.stderr.flush()
    return status

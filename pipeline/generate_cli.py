"""`matcha generate`: record the episodes of one setting (agent × sound mode), in parallel."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

# what episodes are made from (the generate stage's deps in dvc.yaml list the same): a change
# makes a setting's recordings stale, so a re-run regenerates instead of resuming
EPISODE_PARAM_SECTIONS = ("agent", "world")
FINGERPRINT_PACKAGES = ("pipeline", "training")
SHOWN_ERRORS = 5


def register(sub: argparse._SubParsersAction) -> None:
    """Add `generate` to the `matcha` parser."""
    parser = sub.add_parser(
        "generate",
        help="record the episodes of one setting into DIR/<episode_id>.mcap (resumes)",
        description="Run episodes first_seed .. first_seed+N-1 of one setting (agent × sound mode) and "
        "record each into DIR/<episode_id>.mcap. Complete recordings made from the same inputs are "
        "kept (a re-run resumes); an episode that fails is recorded as incomplete and the others go on. "
        "Defaults come from the `generate` and `ray` sections of the parameters.",
    )
    parser.add_argument(
        "--agent",
        required=True,
        help="agent spec: bayes, sound_rule, random, gguf[+grammar], "
        "gguf:<path>, openai:<model>, replay:<file>",
    )
    parser.add_argument("--sound-mode", required=True, help="distinct | indistinct")
    parser.add_argument("--episodes", type=int, help="episodes to run (default: generate.episodes)")
    parser.add_argument(
        "--first-seed", type=int, help="seed of the first episode (default: generate.first_seed)"
    )
    parser.add_argument("--workers", type=int, help="parallel workers (default: generate.workers)")
    parser.add_argument("--executor", choices=("local", "ray"), help="default: generate.executor")
    parser.add_argument("--out", type=Path, help="output folder (default: episodes/<agent>-<sound mode>)")
    parser.set_defaults(handler=run_generate)


def _setting_plan(args: argparse.Namespace, params: dict[str, Any]) -> tuple[list[Any], dict[str, Any]]:
    """The episode specs to run and the effective `generate` options; bad values name the field."""
    from pipeline.agent.spec import parse_agent_spec
    from pipeline.episodes import SOUND_MODES, EpisodeSpec
    from pipeline.params import section

    generate = section(params, "generate")
    parse_agent_spec(args.agent)
    if args.sound_mode not in SOUND_MODES:
        raise ValueError(f"--sound-mode must be one of {', '.join(SOUND_MODES)}, got {args.sound_mode!r}")
    options = {
        "episodes": args.episodes if args.episodes is not None else generate.get("episodes"),
        "first_seed": args.first_seed if args.first_seed is not None else generate.get("first_seed"),
        "workers": args.workers if args.workers is not None else generate.get("workers", 1),
        "executor": args.executor or generate.get("executor", "local"),
    }
    for name in ("episodes", "first_seed", "workers"):
        if not isinstance(options[name], int) or isinstance(options[name], bool):
            raise ValueError(f"generate.{name} must be an integer, got {options[name]!r}")
    if options["episodes"] < 0:
        raise ValueError(f"generate.episodes must not be negative, got {options['episodes']}")
    specs = [
        EpisodeSpec(args.agent, args.sound_mode, options["first_seed"] + i, params_path=args.params)
        for i in range(options["episodes"])
    ]
    return specs, options


def _input_fingerprint(params: dict[str, Any]) -> dict[str, Any]:
    from pipeline.episodes import DATASET_DIR, LIKELIHOOD_PATH, SOUND_MODEL_PATH
    from pipeline.executors.episode_dir import fingerprint

    root = Path(__file__).resolve().parent.parent
    inputs = [SOUND_MODEL_PATH, LIKELIHOOD_PATH, DATASET_DIR / "clips.parquet"]
    episode_params = {name: params.get(name) for name in EPISODE_PARAM_SECTIONS}
    return fingerprint(episode_params, inputs, [root / name for name in FINGERPRINT_PACKAGES])


def _record_episodes(
    todo: list[Any], options: dict[str, Any], params: dict[str, Any], out_dir: Path, setting: str
) -> tuple[int, list[tuple[str, str]]]:
    """Run the episodes on the executor with a progress bar; write each recording as it arrives.

    Returns the number of successful episodes and (episode id, error) of the incomplete ones.
    """
    from tqdm import tqdm

    from pipeline.executors.atomic import write_atomically
    from pipeline.executors.base import make_executor
    from pipeline.executors.episode_dir import episode_path
    from pipeline.executors.episode_job import start_episode_worker

    failures: list[tuple[str, str]] = []
    successes = 0
    with (
        make_executor(options["executor"], options["workers"], params.get("ray") or {}) as executor,
        tqdm(total=len(todo), desc=setting, unit="episode", dynamic_ncols=True, file=sys.stderr) as progress,
    ):
        for _index, result in executor.run(start_episode_worker, todo):
            if result.mcap:
                write_atomically(episode_path(out_dir, result.episode_id), result.mcap)
            if result.complete:
                successes += result.success
            else:
                failures.append((result.episode_id, result.error or "unknown error"))
            progress.update(1)
            progress.set_postfix(success=successes, incomplete=len(failures), refresh=False)
    return successes, failures


def run_generate(args: argparse.Namespace) -> int:
    """Handler of `matcha generate`."""
    from pipeline.executors.base import prepare_worker_environment

    prepare_worker_environment()  # before anything imports numpy, mujoco or OpenGL

    from pipeline.executors.episode_dir import prepare_output
    from pipeline.params import load_params

    params = load_params(args.params)
    specs, options = _setting_plan(args, params)
    setting = specs[0].setting if specs else f"{args.agent}-{args.sound_mode}"
    out_dir = args.out or Path("episodes") / setting
    done, notes = prepare_output(out_dir, [spec.episode_id for spec in specs], _input_fingerprint(params))
    for note in notes:
        print(f"matcha generate: {note}", file=sys.stderr)
    todo = [spec for spec in specs if spec.episode_id not in done]
    print(
        f"{setting}: {len(specs)} episodes planned, {len(specs) - len(todo)} already complete, running "
        f"{len(todo)} with {options['workers']} {options['executor']} worker(s) into {out_dir}",
        file=sys.stderr,
    )
    successes, failures = _record_episodes(todo, options, params, out_dir, setting) if todo else (0, [])
    ran = len(todo) - len(failures)
    print(
        f"{setting}: {ran} of {len(todo)} episodes complete ({successes} successful), "
        f"{len(failures)} incomplete",
        file=sys.stderr,
    )
    for episode_id, error in failures[:SHOWN_ERRORS]:
        print(f"  {episode_id}: {error}", file=sys.stderr)
    if failures:
        print(
            f"matcha generate: {len(failures)} episode(s) incomplete; run the same command again to "
            "retry them (complete episodes are kept)",
            file=sys.stderr,
        )
        return 1
    return 0

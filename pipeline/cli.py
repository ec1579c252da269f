"""The `matcha` command: one subcommand per pipeline stage, plus tools to inspect results.

Each part of the project registers its own subcommands in a small `cli` module; heavy imports
happen inside the handlers so that `matcha --help` stays fast. The parameter file is read and
validated here, once, before any work: a handler receives the `Params` value (or None for the
commands that work without a parameter file, when there is none).
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

import pipeline.world.gl  # noqa: F401  (headless GL settings, before anything imports mujoco)
from pipeline.params import DEFAULT_PARAMS, ParamsError, load_params
from pipeline.printable import printable

COMMAND_MODULES = (
    "pipeline.audio.cli",  # prepare, augment
    "training.cli",  # train, test-sound
    "pipeline.perception.cli",  # predict, world demo
    "pipeline.protocols.cli",  # calibrate
    "pipeline.record.cli",  # browse, show, index
    "pipeline.episodes.cli",  # episode, generate
    "eval.cli",  # evaluate
    "pipeline.export.cli",  # export
    "finetune.cli",  # finetune
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered subcommand."""
    parser = argparse.ArgumentParser(prog="matcha", description=__doc__.splitlines()[0])
    parser.add_argument(
        "--params", type=Path, default=None, help=f"parameter file (default: {DEFAULT_PARAMS})"
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module_name in COMMAND_MODULES:
        importlib.import_module(module_name).register(sub)
    return parser


def command_params(args: argparse.Namespace):
    """The validated parameters for this command.

    An explicit --params, or a params.yaml in the working directory, is always read and checked
    (a typo fails every command). Without either, commands that set `needs_params=False`
    (inspecting recordings, predicting a clip) run with None; the others fail naming the file. The
    paraphrase table the parameters name is checked too (`pipeline.protocols.check_protocols`).
    """
    path = args.params or DEFAULT_PARAMS
    if args.params is None and not path.is_file() and not getattr(args, "needs_params", True):
        return None
    params = load_params(path)
    from pipeline.protocols import check_protocols  # the sentence models: not imported for --help

    check_protocols(params.protocols, str(path))
    return params


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `matcha` console script."""
    args = build_parser().parse_args(argv)
    try:
        params = command_params(args)
        return int(args.handler(args, params) or 0)
    except ParamsError as error:
        print(f"matcha {args.command}: error: {printable(str(error))}", file=sys.stderr)
        return 2
    except (FileNotFoundError, ValueError, KeyError, RuntimeError) as error:
        message = error.args[0] if isinstance(error, KeyError) and error.args else error
        print(f"matcha {args.command}: error: {printable(str(message))}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

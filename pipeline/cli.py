"""The `matcha` command: one subcommand per pipeline stage, plus tools to inspect results.

Each part of the project registers its own subcommands in a small `cli` module; heavy imports
happen inside the handlers so that `matcha --help` stays fast.
"""

from __future__ import annotations

import argparse
import importlib
import sys

import pipeline.world.gl  # noqa: F401  (headless GL settings, before anything imports mujoco)

COMMAND_MODULES = (
    "pipeline.audio.cli",  # prepare, augment
    "training.cli",  # train, predict
    "pipeline.world.cli",  # world demo
    "pipeline.perception.cli",  # calibrate
    "pipeline.agent.cli",  # episode
    "pipeline.record.cli",  # browse, show, index
    "pipeline.generate_cli",  # generate
    "eval.cli",  # evaluate
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered subcommand."""
    parser = argparse.ArgumentParser(prog="matcha", description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml", help="parameter file (default: params.yaml)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module_name in COMMAND_MODULES:
        importlib.import_module(module_name).register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the `matcha` console script."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except (FileNotFoundError, ValueError, KeyError, RuntimeError) as error:
        message = error.args[0] if isinstance(error, KeyError) and error.args else error
        print(f"matcha {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())

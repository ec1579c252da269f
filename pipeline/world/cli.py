"""Subcommands of this part (registered by pipeline.cli)."""

from __future__ import annotations

import argparse


def register(sub: argparse._SubParsersAction) -> None:
    """Add this part's subcommands to the `matcha` parser (filled in by the part's owner)."""

"""Strict command handling (the extended protocol): a line that is not exactly one executable command
is rejected with a message saying why; the loop ends the episode after `max_invalid` of them.

The paper protocol's lenient rules, as the authors' code runs them, are in `pipeline.protocols.paper`.
"""

from __future__ import annotations

from collections.abc import Sequence

from pipeline.agent.grammar import parse_command
from pipeline.agent.rules import Resolution


class StrictCommands:
    """Reject anything that is not exactly one executable command (`pipeline.agent.grammar`)."""

    def resolve(self, line: str, names: Sequence[str], invalid_so_far: int) -> Resolution:
        parsed = parse_command(line, names)
        if parsed.command is None:
            return Resolution(None, True, reply=parsed.error)
        return Resolution(parsed.command, False)

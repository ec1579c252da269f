"""What the chat loop does with an agent's line, per protocol.

`extended` (StrictCommands): a line that is not exactly one executable command is rejected with a
message saying why, and the episode ends after `max_invalid` of them. `paper` (PaperCommands), as
the paper's code runs it: nothing is rejected. An unknown skill becomes `knock_on`; an object that is
not in the scene (or none, or several) becomes a random scene object, and the feedback starts with
"Invalid target. Randomly <skill> the <object> instead."; at the `max_invalid`-th invalid line a
`pick_up` of a random object is forced.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol as Interface

import numpy as np

from pipeline.agent.grammar import Command, parse_command, read_command, scene_name
from pipeline.types import SKILLS, Protocol, Skill


@dataclass(frozen=True)
class Resolution:
    """What one agent line leads to."""

    command: Command | None  # what is executed; None: nothing (the line was rejected)
    invalid: bool  # the line was not one executable command
    message: str | None = None  # rejection (nothing executed) or the note put before the feedback
    forced: bool = False  # the paper's forced pick_up after too many invalid lines


class CommandReader(Interface):
    """Turns each agent line of one episode into a Resolution."""

    def resolve(self, line: str, names: Sequence[str], invalid_so_far: int) -> Resolution: ...


class StrictCommands:
    """The extended protocol: reject anything that is not exactly one executable command."""

    def resolve(self, line: str, names: Sequence[str], invalid_so_far: int) -> Resolution:
        parsed = parse_command(line, names)
        if parsed.command is None:
            return Resolution(None, True, parsed.error)
        return Resolution(parsed.command, False)


def _verb(skill: str) -> str:
    return skill.replace("_", " ")


class PaperCommands:
    """The paper protocol: substitute instead of rejecting (module docstring); seeded per episode."""

    def __init__(self, seed: int, max_invalid: int) -> None:
        self.rng = np.random.default_rng([int(seed), zlib.crc32(b"paper-commands")])
        self.max_invalid = int(max_invalid)

    def _random_object(self, names: Sequence[str]) -> str:
        return names[int(self.rng.integers(len(names)))]

    def resolve(self, line: str, names: Sequence[str], invalid_so_far: int) -> Resolution:
        parts = read_command(line)
        skill = parts.skill if parts is not None and parts.skill in SKILLS else Skill.KNOCK_ON
        arguments = parts.arguments if parts is not None else ()
        name = scene_name(arguments[0], names) if len(arguments) == 1 else None
        invalid = parts is None or parts.skill not in SKILLS or name is None
        if invalid and invalid_so_far + 1 >= self.max_invalid:
            target = self._random_object(names)
            note = f"Too many invalid commands. Randomly pick up the {target} instead."
            return Resolution(Command(Skill.PICK_UP, target), True, note, forced=True)
        if name is None:
            target = self._random_object(names)
            note = f"Invalid target. Randomly {_verb(skill)} the {target} instead."
            return Resolution(Command(str(skill), target), True, note)
        return Resolution(Command(str(skill), name), invalid)


def command_reader(protocol: Protocol, seed: int, max_invalid: int) -> CommandReader:
    """The command handling of `protocol` for one episode."""
    if Protocol(protocol) is Protocol.PAPER:
        return PaperCommands(seed, max_invalid)
    return StrictCommands()

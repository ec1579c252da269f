"""The one command grammar of the chat loop: `> robot.<skill>(<object name>)`.

Harmless variations are normalised (letter case, spacing, a missing '>', `knock on` for `knock_on`,
text after the command). A short note may come before the command's '>' (`glass? no > robot.…`: the
`bayes` planner says there what it concluded, and an agent fine-tuned on it does the same). Nothing
is guessed: an object that is not named exactly as in the scene, several objects, an unknown skill
or a line without a command is invalid, and the message says what was wrong and what is valid.
(What the loop then does depends on the protocol: pipeline.agent.commands.)
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

from pipeline.types import SKILLS

# an optional note before the command ends at its '>' ("glass? no > robot.knock_on(red block)")
_COMMAND = re.compile(r"^(?:[^>]*?>)?\s*robot\s*\.\s*(?P<skill>[a-z_\- ]+?)\s*\((?P<args>[^()]*)\)")
_QUOTES = "\"'`"


@dataclass(frozen=True)
class Command:
    """An executable command: a skill and the display name of one scene object."""

    skill: str
    object_name: str

    @property
    def text(self) -> str:
        """The canonical command line, as the prompt's examples write it."""
        return f"> robot.{self.skill}({self.object_name})"


@dataclass(frozen=True)
class ParseResult:
    """The outcome of reading one agent line: a command, or the reason it is not one."""

    command: Command | None
    error: str | None = None

    @property
    def valid(self) -> bool:
        return self.command is not None


def _normalise(text: str) -> str:
    return " ".join(text.strip().lower().split())


def valid_commands_hint(names: Sequence[str]) -> str:
    """One sentence saying what a valid command looks like in a scene with `names`."""
    return (
        f"A valid command is '> robot.<skill>(<object>)' with <skill> one of {', '.join(SKILLS)} "
        f"and <object> exactly one of [{', '.join(names)}]."
    )


@dataclass(frozen=True)
class CommandParts:
    """What a line in the command form says, before it is checked against the skills and the scene."""

    skill: str  # normalised: 'knock on' → 'knock_on'
    arguments: tuple[str, ...]  # the object arguments as written (quotes and blanks stripped)


def read_command(line: str) -> CommandParts | None:
    """The skill and arguments of a line of the form `> robot.<skill>(<args>)`, None for any other line."""
    match = _COMMAND.match(_normalise(line))
    if match is None:
        return None
    skill = re.sub(r"[\s\-]+", "_", match["skill"].strip())
    arguments = [part.strip().strip(_QUOTES).strip() for part in match["args"].split(",")]
    return CommandParts(skill, tuple(part for part in arguments if part))


def scene_name(argument: str, names: Sequence[str]) -> str | None:
    """The scene's display name that `argument` spells (case and spacing aside), None if none does."""
    by_key = {_normalise(name): name for name in names}
    return by_key.get(_normalise(argument))


def parse_command(line: str, names: Sequence[str]) -> ParseResult:
    """Read one agent line against the scene's object `names` (display names)."""

    def invalid(reason: str) -> ParseResult:
        return ParseResult(None, f"Invalid command: {reason}. {valid_commands_hint(names)}")

    if not _normalise(line):
        return invalid("the answer is empty, no command was given")
    parts = read_command(line)
    if parts is None:
        return invalid(f"no command of the form '> robot.<skill>(<object>)' in {line.strip()!r}")
    skill, arguments = parts.skill, parts.arguments
    if skill not in SKILLS:
        return invalid(f"unknown skill {skill!r}")
    if not arguments:
        return invalid(f"robot.{skill}() names no object")
    if len(arguments) > 1:
        return invalid(f"robot.{skill}() names {len(arguments)} objects ({', '.join(arguments)}); use one")
    name = scene_name(arguments[0], names)
    if name is None:
        return invalid(f"{arguments[0]!r} is not an object in the scene")
    return ParseResult(Command(skill, name))


def _gbnf_literal(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def command_gbnf(names: Sequence[str]) -> str:
    """A GBNF grammar (llama.cpp) that admits exactly the executable commands of this scene."""
    skills = " | ".join(_gbnf_literal(skill) for skill in SKILLS)
    objects = " | ".join(_gbnf_literal(name) for name in names)
    return f'root ::= " "? "> robot." skill "(" object ")"\nskill ::= {skills}\nobject ::= {objects}\n'

"""The command grammar: a table of agent lines and what the parser makes of them."""

from __future__ import annotations

import pytest

from pipeline.agent.grammar import Command, command_gbnf, parse_command

NAMES = ("yellow block", "blue block", "green block on the left", "green block on the right")

VALID = [
    ("> robot.weigh(yellow block)", Command("weigh", "yellow block")),
    ("> robot.knock_on(blue block)", Command("knock_on", "blue block")),
    ("> robot.pick_up(blue block)", Command("pick_up", "blue block")),
    ("robot.touch(yellow block)", Command("touch", "yellow block")),  # missing '>'
    ("  >   ROBOT.Knock_On( Blue  Block )  ", Command("knock_on", "blue block")),  # case and spaces
    ("> robot.knock on(blue block)", Command("knock_on", "blue block")),
    ("> robot.pick up(green block on the left)", Command("pick_up", "green block on the left")),
    ("> robot.weigh(yellow block) because it may be heavy", Command("weigh", "yellow block")),
    ("> robot.pick_up(blue block) done()", Command("pick_up", "blue block")),
    ('> robot.touch("green block on the right")', Command("touch", "green block on the right")),
    (">robot . weigh (yellow block)", Command("weigh", "yellow block")),
    ("glass? no > robot.knock_on(blue block)", Command("knock_on", "blue block")),  # a note before the '>'
    ("Let me check: > robot.weigh(yellow block)", Command("weigh", "yellow block")),
]

INVALID = [
    ("> robot.knock_on(metal block)", "'metal block' is not an object in the scene"),  # the paper's example
    ("> robot.weigh(yellow block, blue block)", "names 2 objects"),  # the paper's example
    ("> robot.lift(yellow block)", "unknown skill 'lift'"),
    ("> robot.weigh()", "names no object"),
    ("", "empty"),
    ("   ", "empty"),
    ("I think the blue block is glass.", "no command"),
    ("> robot.weigh(yellow block", "no command"),
    ("> robot.knock_on(green block)", "'green block' is not an object"),  # ambiguous: not guessed
    ("> robot.knock_on(the blue block)", "is not an object"),
    ("Let me check: robot.weigh(yellow block)", "no command"),  # a note ends at the command's '>'
    ("glass? no > because > robot.weigh(yellow block)", "no command"),  # ... at its only '>'
    ("> robot.weigh(yellow block and blue block)", "is not an object"),
]


@pytest.mark.parametrize(("line", "expected"), VALID)
def test_valid_lines_become_commands(line: str, expected: Command) -> None:
    result = parse_command(line, NAMES)
    assert result.valid, result.error
    assert result.command == expected
    assert result.error is None


@pytest.mark.parametrize(("line", "reason"), INVALID)
def test_invalid_lines_say_what_is_wrong_and_what_is_valid(line: str, reason: str) -> None:
    result = parse_command(line, NAMES)
    assert not result.valid
    assert reason in str(result.error)
    for skill in ("knock_on", "touch", "weigh", "pick_up"):
        assert skill in str(result.error)
    assert "[yellow block, blue block, green block on the left, green block on the right]" in str(
        result.error
    )


def test_canonical_text_round_trips() -> None:
    for _, command in VALID:
        assert parse_command(command.text, NAMES).command == command


def test_gbnf_lists_every_skill_and_scene_name() -> None:
    grammar = command_gbnf(NAMES)
    assert grammar.startswith("root ::=")
    for text in ('"knock_on"', '"pick_up"', '"green block on the right"', '"> robot."'):
        assert text in grammar

"""A hostile parameter file: a YAML alias bomb is refused before it expands, no error message
quotes more of a bad value than a person can read, and whatever the loader cannot take (deep
nesting, a huge integer, bytes that are not UTF-8, a key given twice, infinity) is named with the
file and its line or key."""

from __future__ import annotations

import math
import re

import pytest
from helpers_audio import REPO_PARAMS

from pipeline.cli import main
from pipeline.params import FieldError, OpenAIParams, ParamsError, WorldParams, load_params

MESSAGE_LIMIT = 400  # characters: a line or two in a terminal


def alias_bomb(levels: int, width: int = 9) -> str:
    """A YAML list whose items are anchors nesting `width` aliases of the item before, `levels` deep
    (a billion laughs): small as text, `width**levels` leaves once expanded."""
    items = ['&a0 ["lol"]']
    for level in range(1, levels + 1):
        items.append(f"&a{level} [{', '.join([f'*a{level - 1}'] * width)}]")
    return f"[{', '.join(items)}]"


def params_with(tmp_path, text: str):
    path = tmp_path / "params.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "line"),
    [
        ("seed: {bomb}\naudio: {{source: clips}}\n", 1),  # 9 levels took 5.6 GB and a traceback
        ("seed: 1\naudio: {{source: clips, materials: {bomb}}}\n", 2),  # 312 MB of error message
    ],
)
def test_a_yaml_alias_bomb_is_refused_before_it_expands(tmp_path, capsys, text, line):
    path = params_with(tmp_path, text.format(bomb=alias_bomb(6)))  # 9**6 = 531441 leaves expanded
    with pytest.raises(ParamsError) as caught:
        load_params(path)
    message = str(caught.value)
    assert len(message) < MESSAGE_LIMIT, f"{len(message)} characters"
    assert str(path) in message and "anchors and aliases" in message and f"line {line}," in message
    assert main(["--params", str(path), "index", str(tmp_path)]) == 2  # every command refuses it
    assert "anchors and aliases" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("text", "key"),
    [
        ('seed: "{}"\naudio: {{source: clips}}\n'.format("9" * 100_000), "seed"),
        (
            "seed: 1\naudio: {{source: clips, materials: [[{}]]}}\n".format(",".join(["[1, 2]"] * 20_000)),
            None,
        ),
        (f"seed: 1\naudio: {{source: clips, sample_rate: {[[i] * 50 for i in range(200)]}}}\n", None),
    ],
)
def test_a_huge_bad_value_is_quoted_in_a_few_words(tmp_path, text, key):
    with pytest.raises(ParamsError) as caught:
        load_params(params_with(tmp_path, text))
    message = str(caught.value)
    assert len(message) < MESSAGE_LIMIT, f"{len(message)} characters"
    assert "..." in message  # the value is shown, shortened
    if key:
        assert f"{key} must be an integer" in message


def test_the_repository_parameters_still_load():
    assert load_params(REPO_PARAMS).seed >= 0


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("seed: 1\naudio: {source: clips}\nworld: " + "[" * 5000 + "]" * 5000 + "\n", "line 3,"),  # recursion
        ("seed: " + "9" * 100_000 + "\naudio: {source: clips}\n", "line 1,"),  # int() past 4300 digits
        (
            "seed: 1\nseed: 2\naudio: {source: clips}\n",
            "line 2, column 1: duplicate key 'seed' (first at line 1",
        ),
        ("seed: 1\naudio: {source: a, source: b}\n", "duplicate key 'source'"),  # won silently
    ],
)
def test_a_file_the_loader_cannot_take_is_named_with_its_line(tmp_path, capsys, text, expected):
    path = params_with(tmp_path, text)
    with pytest.raises(ParamsError) as caught:
        load_params(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: ") and expected in message
    assert len(message) < MESSAGE_LIMIT, f"{len(message)} characters"
    assert main(["--params", str(path), "index", str(tmp_path)]) == 2
    assert str(path) in capsys.readouterr().err


def test_a_file_that_is_not_utf8_is_named_with_the_byte_and_line(tmp_path):
    path = tmp_path / "params.yaml"
    path.write_bytes("seed: 1\naudio: {source: café}\n".encode("latin-1"))  # a UnicodeDecodeError
    with pytest.raises(ParamsError, match=r"params.yaml: not UTF-8 text \(byte 0xe9 at line 2\)"):
        load_params(path)


@pytest.mark.parametrize("value", [".inf", "-.inf", ".nan", "9" * 400 + ".0"])  # the last is inf as a float
@pytest.mark.parametrize(
    ("section", "key"),
    [
        ("agent: {openai: {timeout_s: %s}}", "agent.openai.timeout_s"),  # .inf was accepted
        ("train: {gate_margin_db: %s}", "train.gate_margin_db"),  # a field without a range check
        ("shift: {gain_db: [-12, %s]}", "shift.gain_db[1]"),
    ],
)
def test_a_number_must_be_finite(tmp_path, section, key, value):
    path = params_with(tmp_path, "seed: 1\naudio: {source: clips}\n" + section % value + "\n")
    with pytest.raises(ParamsError, match=rf"{re.escape(key)} must be a finite number"):
        load_params(path)


def test_a_section_built_in_code_refuses_infinity_too():
    with pytest.raises(FieldError, match="timeout_s must be finite, got inf"):
        OpenAIParams(timeout_s=math.inf)
    with pytest.raises(FieldError, match="settle_s must be finite, got inf"):
        WorldParams(settle_s=math.inf)

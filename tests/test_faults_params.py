"""A hostile parameter file: a YAML alias bomb is refused before it expands, and no error message
quotes more of a bad value than a person can read."""

from __future__ import annotations

import pytest
from helpers_audio import REPO_PARAMS

from pipeline.cli import main
from pipeline.params import ParamsError, load_params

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

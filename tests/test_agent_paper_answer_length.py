"""Under the paper protocol an answer gets 16 tokens and a line cut before its `)` is invalid:
`bayes`'s paper lines (note run into the command, no `>`) fit, counted by SmolLM2's own tokenizer."""

from __future__ import annotations

from itertools import product

import llama_cpp
import pytest

from pipeline.agent.backends.gguf import default_model_path
from pipeline.agent.planners.base import Planner
from pipeline.agent.planners.bayes import COUNT_WORDS
from pipeline.perception.vocabulary import DESCRIPTIONS
from pipeline.protocols.paper import ACTION_TOKENS
from pipeline.world.materials import ANY_COLOUR

PLACES = ("on the left", "in the middle", "on the right")  # up to three look-alikes
VERDICTS = ("yes", "no", "maybe")


@pytest.fixture(scope="module")
def tokens():
    vocabulary = llama_cpp.Llama(model_path=str(default_model_path()), vocab_only=True, verbose=False)
    # the answer's first token follows the chat template's newline: no leading space
    return lambda text: len(vocabulary.tokenize(text.encode(), add_bos=False, special=False))


def longest(tokens, skill: str, arrow: bool) -> int:
    """The most tokens a `bayes` paper line of `skill` takes over every note and look-alike name."""
    return max(
        tokens(Planner.say(skill, f"{colour} block {place}", f"{material} {verdict} {count}", arrow=arrow))
        for colour, place, material, verdict, count in product(
            ANY_COLOUR, PLACES, DESCRIPTIONS, VERDICTS, COUNT_WORDS[1:4]
        )
    )


@pytest.mark.parametrize("skill", ["pick_up", "weigh", "touch"])
def test_a_paper_line_without_the_arrow_fits_the_16_token_answer(tokens, skill: str) -> None:
    assert longest(tokens, skill, arrow=False) <= ACTION_TOKENS


def test_with_the_arrow_a_pick_of_a_look_alike_would_be_cut_before_its_bracket(tokens) -> None:
    assert longest(tokens, "pick_up", arrow=True) > ACTION_TOKENS
    line = Planner.say("weigh", "red block", "glass? three", arrow=False)
    assert line == "glass? three robot.weigh(red block)"

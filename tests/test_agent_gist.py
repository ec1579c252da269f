"""The gist a planner's note restates: the canonical words of a sentence that carry evidence."""

from __future__ import annotations

import pytest

from pipeline.agent.planners.gist import evidence_gist
from pipeline.perception.measured import failure_sentence, pick_sentence
from pipeline.perception.vocabulary import DESCRIPTIONS
from pipeline.types import FailureKind, Skill


@pytest.mark.parametrize(
    ("sentence", "gist"),
    [
        ("It is probably made of glass.", "probably glass"),
        ("It could be glass with a 55% chance, or ceramic with a 40% chance.", "glass or ceramic"),
        ("There is no obvious impact sound.", "no impact"),
        ("It sounds tinkling and brittle.", "tinkling and brittle"),
        ("It sounds dull mostly and also a little bit muffled.", "dull"),
        ("It feels rigid, cold, and smooth.", "rigid, cold, and smooth"),
        ("It weighs not too light nor not too heavy.", "not too light nor not too heavy"),
        ("It weighs 148g.", "148g"),
        ("The robot failed to weigh it.", ""),
        ("It is not in the container.", ""),
        ("The grasp failed.", ""),
    ],
)
def test_the_gist_is_the_evidence_of_the_sentence(sentence: str, gist: str) -> None:
    assert evidence_gist(sentence) == gist


def test_every_material_word_is_its_own_gist_and_failures_have_none() -> None:
    """Each Table 1 word comes back from its sentence unchanged, so two materials' sentences never
    share a gist unless they share the word; a failed skill's sentence says nothing of the material."""
    for words in DESCRIPTIONS.values():
        for word in words.sound:
            assert evidence_gist(f"It sounds {word}.") == word
        for word in words.haptics:
            assert evidence_gist(f"It feels {word}.") == word
        for word in words.paper_weight:
            assert evidence_gist(f"It weighs {word}.") == word
    for skill in Skill:
        for failure in (None, *FailureKind):
            assert evidence_gist(failure_sentence(skill, failure)) == ""
    for in_container in (True, False):
        assert evidence_gist(pick_sentence(in_container)) == ""

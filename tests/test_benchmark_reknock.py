"""The re-knock measurement (`benchmarks/reknock.py`) counts what a second knock changed."""

from __future__ import annotations

from benchmarks.reknock import Changes
from pipeline.protocols.paper import PaperSentences
from pipeline.types import Feedback


def knock(text: str, **probabilities: float) -> Feedback:
    return Feedback(text, "sound", {"probabilities": probabilities})


def test_a_second_knock_counts_as_changed_when_its_sentence_or_heard_material_differs() -> None:
    heard = PaperSentences().materials_heard
    changes = Changes()
    same = knock("It is made of glass.", glass=0.9, ceramic=0.1)
    changes.add("glass", same, knock("It is made of glass.", glass=0.9, ceramic=0.1), heard)
    changes.add("glass", same, knock("It is made of glass.", glass=0.95, ceramic=0.05), heard)
    changes.add(
        "metal", knock("It sounds metallic.", metal=0.9), knock("It sounds ringing.", metal=0.9), heard
    )
    changes.add(
        "ceramic", knock("It sounds rattling.", ceramic=0.6), knock("It sounds tinkling.", glass=0.6), heard
    )
    assert changes.knocks == {"glass": 2, "metal": 1, "ceramic": 1}
    assert changes.changed["classifier output"] == {"glass": 1, "metal": 0, "ceramic": 1}
    assert changes.changed["sentence"] == {"glass": 0, "metal": 1, "ceramic": 1}
    # a redrawn adjective of the same material is not another material heard
    assert changes.changed["heard material"] == {"glass": 0, "metal": 0, "ceramic": 1}
    line = changes.line("paper indistinct")
    assert line.startswith("paper indistinct: 4 second knocks; classifier output changed 2/4 = 50.0% [")
    assert "heard material changed 1/4 = 25.0%" in line and "(ceramic 1/1, glass 0/2, metal 0/1)" in line
    assert line.endswith("; largest change of a class probability 60.00 points")  # ceramic 0.6 → 0

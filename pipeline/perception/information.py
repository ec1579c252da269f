"""Bits per action: the mutual information between an object's material and the sentence a skill
says about it (uniform prior over materials), from sentence counts or probabilities."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

from pipeline.perception.vocabulary import DESCRIPTIONS


def mutual_information(table: Mapping[str, Mapping[str, float]], materials: Sequence[str]) -> float:
    """I(material; sentence) in bits, with P(sentence | material) from `table` (sentence → material →
    count or probability) and a uniform prior over `materials`; a material never counted is left out."""
    totals = {m: sum(float(row.get(m, 0.0)) for row in table.values()) for m in materials}
    present = [m for m in materials if totals[m] > 0]
    if not present:
        return 0.0
    prior = 1.0 / len(present)
    bits = 0.0
    for row in table.values():
        conditional = {m: float(row.get(m, 0.0)) / totals[m] for m in present}
        marginal = prior * sum(conditional.values())
        for p in conditional.values():
            if p > 0:
                bits += prior * p * math.log2(p / marginal)
    return bits


def word_model_table(modality: str) -> dict[str, dict[str, float]]:
    """P(phrase | material) of the paper's word model: one phrase drawn uniformly from the material's
    Table 1 list (`modality`: sound, haptics or weight, whose list includes the number)."""
    table: dict[str, dict[str, float]] = {}
    for material, words in DESCRIPTIONS.items():
        phrases = words.paper_weight if modality == "weight" else getattr(words, modality)
        for phrase in phrases:
            table.setdefault(phrase, {})[material] = 1.0 / len(phrases)
    return table


# The rows of the bits-per-action table: (skill, sentence table of knock_on, Table 1 modality).
ACTION_ROWS: tuple[tuple[str, str | None, str | None], ...] = (
    ("knock_on", "distinct", None),
    ("knock_on", "indistinct", "sound"),
    ("touch", None, "haptics"),
    ("weigh", None, "weight"),
)

"""The sentences each skill can produce, with P(sentence | material), for planning ahead.

The candidate sentences of a skill are those the calibration saw for the episode's description mode
(`SentenceLikelihood.tables[skill][mode]`), or - for a likelihood without tables, and for numeric
weights, which have a density instead - the sentence forms of the perception modules built from
the Table 1 words. Each is scored by the likelihood and re-normalised per material over the
candidates; sentences the likelihood does not know (uniform over materials) carry no information
and are left out.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from itertools import permutations
from typing import Protocol

import numpy as np

from pipeline.perception.vocabulary import DESCRIPTIONS

NUMERIC_WEIGHTS_G = range(1, 451)


class Likelihood(Protocol):
    """The part of `pipeline.perception.likelihood.SentenceLikelihood` the planner needs."""

    materials: list[str]
    repeatable: frozenset[str]  # skills whose repeat on the same object is new evidence

    def likelihood(self, skill: str, sentence: str) -> dict[str, float]: ...


@dataclass(frozen=True)
class OutcomeTable:
    """For one skill: candidate sentences and P(sentence | material), columns in `materials` order."""

    sentences: tuple[str, ...]
    probability: np.ndarray  # (S, M), every column sums to 1 (no rows: the skill tells nothing)


def vocabulary_sentences(skill: str, mode: str | None) -> list[str]:
    """The sentence forms the perception modules write for `skill` in description `mode`."""
    materials = list(DESCRIPTIONS)
    if skill == "knock_on":
        if mode == "indistinct":
            return [f"It sounds {w}." for w in sorted({w for t in DESCRIPTIONS.values() for w in t.sound})]
        two_way = [
            f"It could be {a} with a 50% chance, or {b} with a 30% chance."
            for a, b in permutations(materials, 2)
        ]
        return [
            *(f"It is probably made of {m}." for m in materials),
            *two_way,
            "There is no obvious impact sound.",
        ]
    if skill == "touch":
        return [f"It feels {w}." for w in sorted({w for t in DESCRIPTIONS.values() for w in t.haptics})]
    if skill == "weigh":
        if mode == "numeric":
            return [f"It weighs {g}g." for g in NUMERIC_WEIGHTS_G]
        return [f"It weighs {w}." for w in sorted({w for t in DESCRIPTIONS.values() for w in t.weight})]
    raise ValueError(f"no outcome table for skill {skill!r}")


def candidate_sentences(likelihood: Likelihood, skill: str, mode: str | None) -> list[str]:
    """The sentences `skill` can produce in `mode`, as the calibration saw them where it can tell."""
    if skill == "weigh" and mode == "numeric":
        return vocabulary_sentences(skill, mode)
    seen: dict[str, dict] = getattr(likelihood, "tables", {}).get(skill, {})
    if mode in seen:
        return list(seen[mode])
    if len(seen) == 1:
        return list(next(iter(seen.values())))
    return vocabulary_sentences(skill, mode)


def outcome_table(
    likelihood: Likelihood, skill: str, materials: Iterable[str], sentences: Iterable[str]
) -> OutcomeTable:
    """Score `sentences` for every material (no rows when none of them tells the materials apart)."""
    materials = list(materials)
    rows: list[tuple[str, list[float]]] = []
    for sentence in sentences:
        scores = likelihood.likelihood(skill, sentence)
        row = [float(scores[m]) for m in materials]
        if max(row) > min(row) * (1 + 1e-9):
            rows.append((sentence, row))
    if not rows:
        return OutcomeTable((), np.zeros((0, len(materials))))
    matrix = np.array([row for _, row in rows])
    return OutcomeTable(tuple(s for s, _ in rows), matrix / matrix.sum(axis=0, keepdims=True))


def mixture(tables: list[OutcomeTable]) -> OutcomeTable:
    """The outcome table of a skill whose description mode is one of `tables`' at equal odds.

    The modes' sentences are told apart (a sentence of two modes is counted once per mode).
    """
    informative = [table for table in tables if table.sentences]
    if len(informative) <= 1:
        return informative[0] if informative else tables[0]
    sentences = tuple(sentence for table in informative for sentence in table.sentences)
    probability = np.concatenate([table.probability for table in informative]) / len(informative)
    return OutcomeTable(sentences, probability)

"""P(sentence | material) of one protocol, for the planners: counted per material by the calibration,
or fixed by the protocol's rules (`SentenceRules.exact_tables`)."""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from pathlib import Path

from pipeline.perception.calibration import Calibration
from pipeline.perception.sentences import SentenceRules, SentenceTable
from pipeline.types import Protocol, Skill

_TWO_WAY = re.compile(r"^(.*?)It could be (.+?) with a \d+% chance, or (.+?) with a \d+% chance\.$")
_NUMERIC_WEIGHT = re.compile(r"^It weighs (\d+(?:\.\d+)?)\s*g\.$")
SMOOTHING = 0.5  # additive (Lidstone) pseudo-count per sentence and material
MIN_LIKELIHOOD = 1e-6


def canonical_sentence(sentence: str) -> str:
    """The sentence with what varies from knock to knock removed: percentages of two-way guesses."""
    text = " ".join(sentence.strip().split())
    match = _TWO_WAY.match(text)
    return f"{match.group(1)}It could be {match.group(2)} or {match.group(3)}." if match else text


class SentenceLikelihood:
    """Per-material sentence probabilities of every skill and table of one protocol.

    `counted` tables (sentence → material → count, from the calibration) are smoothed; `exact`
    tables (sentence → material → probability) are the protocol's own rules and used as they are.
    A numeric weight ("It weighs 148g.") is scored against the calibrated mass densities.
    """

    def __init__(
        self,
        materials: list[str],
        counted: Mapping[str, Mapping[str, SentenceTable]],
        exact: Mapping[str, Mapping[str, SentenceTable]],
        weight_density: Mapping[str, Mapping[str, float]],
        repeatable: frozenset[Skill],
        smoothing: float = SMOOTHING,
    ) -> None:
        self.materials = list(materials)
        self.counted = counted
        self.exact = exact
        self.density = weight_density
        self.repeatable = repeatable
        self.smoothing = float(smoothing)

    @classmethod
    def of_protocol(
        cls, calibration: Calibration, protocol: Protocol, rules: SentenceRules
    ) -> SentenceLikelihood:
        """The likelihood of `protocol` (whose sentence model is `rules`) from a calibration."""
        if rules.counted_tables and str(protocol) not in calibration.sentences:
            raise ValueError(
                f"the calibration counts no sentences of protocol {str(protocol)!r}; re-run calibrate"
            )
        return cls(
            calibration.materials,
            calibration.sentences.get(str(protocol), {}),
            rules.exact_tables(),
            calibration.weight_density,
            rules.repeatable,
        )

    @classmethod
    def load(cls, path: Path, protocol: Protocol, rules: SentenceRules) -> SentenceLikelihood:
        """From models/perception.json (written by `matcha calibrate`)."""
        return cls.of_protocol(Calibration.load(path), protocol, rules)

    @property
    def tables(self) -> dict[str, dict[str, SentenceTable]]:
        """skill → table → sentences with their counts or probabilities (every table of the protocol)."""
        merged: dict[str, dict[str, SentenceTable]] = {}
        for source in (self.counted, self.exact):
            for skill, tables in source.items():
                merged.setdefault(skill, {}).update(tables)
        return merged

    def uniform(self) -> dict[str, float]:
        return dict.fromkeys(self.materials, 1.0 / len(self.materials))

    def likelihood(self, skill: str, sentence: str) -> dict[str, float]:
        """P(sentence | material) for every material; a sentence no table knows gives uniform."""
        text = canonical_sentence(sentence)
        for table in self.exact.get(skill, {}).values():
            if text in table:
                return {m: float(table[text].get(m, 0.0)) for m in self.materials}
        for table in self.counted.get(skill, {}).values():
            if text in table:
                return self._from_counts(table, text)
        if skill == Skill.WEIGH and (match := _NUMERIC_WEIGHT.match(text)):
            return self._numeric_weight(float(match.group(1)))
        return self.uniform()

    def probabilities(self, skill: str, table: str) -> dict[str, dict[str, float]]:
        """One table as sentence → material → P(sentence | material) (counts smoothed)."""
        if table in self.exact.get(skill, {}):
            return {s: dict(row) for s, row in self.exact[skill][table].items()}
        counts = self.counted.get(skill, {}).get(table, {})
        return {s: self._from_counts(counts, s) for s in counts}

    def _from_counts(self, table: SentenceTable, text: str) -> dict[str, float]:
        vocabulary = len(table) + 1  # +1: room for sentences never seen in calibration
        out = {}
        for material in self.materials:
            total = sum(counts.get(material, 0) for counts in table.values())
            count = table[text].get(material, 0)
            out[material] = (count + self.smoothing) / (total + self.smoothing * vocabulary)
        return out

    def _numeric_weight(self, grams: float) -> dict[str, float]:
        """Probability of reading `grams` (to the gram) under each material's normal mass density."""
        out = {}
        for material in self.materials:
            stats = self.density.get(material)
            if stats is None:
                out[material] = MIN_LIKELIHOOD
                continue
            sigma = max(stats["std_g"], 0.02 * stats["mean_g"], 0.5)
            z = (grams - stats["mean_g"]) / sigma
            out[material] = max(math.exp(-0.5 * z * z) / (sigma * math.sqrt(2 * math.pi)), MIN_LIKELIHOOD)
        return out

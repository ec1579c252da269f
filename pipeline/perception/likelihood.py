"""P(sentence | material) from the calibration's sentence counts of one protocol, for the planners."""

from __future__ import annotations

import math
import re
from pathlib import Path

from pipeline.perception.calibration import Calibration
from pipeline.types import Protocol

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
    """Smoothed per-material sentence frequencies of every skill and description mode of one protocol."""

    def __init__(self, calibration: Calibration, protocol: Protocol, smoothing: float = SMOOTHING):
        self.protocol = Protocol(protocol)
        if self.protocol not in calibration.sentences:
            raise ValueError(
                f"the calibration counts no sentences of protocol {str(self.protocol)!r}; re-run calibrate"
            )
        self.materials = list(calibration.materials)
        self.tables = calibration.sentences[self.protocol]
        self.density = calibration.weight_density
        self.smoothing = float(smoothing)

    @classmethod
    def load(cls, path: Path, protocol: Protocol) -> SentenceLikelihood:
        """From models/perception.json (written by `matcha calibrate`)."""
        return cls(Calibration.load(path), protocol)

    def uniform(self) -> dict[str, float]:
        return dict.fromkeys(self.materials, 1.0 / len(self.materials))

    def likelihood(self, skill: str, sentence: str) -> dict[str, float]:
        """P(sentence | material) for every material, smoothed (> 0); an unknown sentence gives uniform."""
        text = canonical_sentence(sentence)
        numeric = self.protocol is Protocol.EXTENDED and skill == "weigh"
        if numeric and (match := _NUMERIC_WEIGHT.match(text)):
            return self._numeric_weight(float(match.group(1)))
        for table in self.tables.get(skill, {}).values():
            if text in table:
                return self._from_counts(table, text)
        return self.uniform()

    def _from_counts(self, table: dict[str, dict[str, int]], text: str) -> dict[str, float]:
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

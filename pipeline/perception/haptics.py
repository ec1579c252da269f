"""Haptics: touch readings (stiffness, temperature drop, friction) → "It feels hard and cold."

Each Table 1 haptic adjective describes one reading on one side of a threshold; the thresholds are
fitted by `matcha calibrate` and stored in models/perception.json. The sentence uses the most
specific Table 1 phrase whose adjectives all hold (a phrase that does not describe softness also
needs the object to be hard).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from pipeline.perception.vocabulary import DESCRIPTIONS
from pipeline.types import TouchReadings


@dataclass(frozen=True)
class Adjective:
    """Which touch reading a haptic word describes, and on which side of its threshold it holds."""

    reading: str
    below: bool
    log: bool = False


ADJECTIVES: dict[str, Adjective] = {
    "soft": Adjective("stiffness", below=True, log=True),
    "hard": Adjective("stiffness", below=False, log=True),
    "flexible": Adjective("stiffness", below=True, log=True),
    "rigid": Adjective("stiffness", below=False, log=True),
    "cold": Adjective("temperature_drop_c", below=False),
    "smooth": Adjective("friction", below=True),
    "tough": Adjective("stiffness", below=False, log=True),
}
# Opposites share one threshold: "hard" holds exactly when "soft" does not.
OPPOSITES: dict[str, str] = {"hard": "soft"}


def phrase_words(phrase: str) -> tuple[str, ...]:
    """Adjectives of a Table 1 phrase: 'rigid, cold, and smooth' -> ('rigid', 'cold', 'smooth')."""
    return tuple(word for word in re.split(r",\s*(?:and\s+)?|\s+and\s+", phrase) if word)


def required_words(phrase: str) -> tuple[str, ...]:
    """Adjectives that must hold for `phrase`: its own, plus "hard" unless it describes softness."""
    words = phrase_words(phrase)
    return words if {"soft", "flexible", "hard"} & set(words) else (*words, "hard")


def haptic_phrases() -> list[str]:
    """Every Table 1 haptics phrase, once, in table order."""
    return list(dict.fromkeys(p for words in DESCRIPTIONS.values() for p in words.haptics))


def material_uses(material: str, word: str) -> bool:
    """True if any Table 1 haptics phrase of `material` contains `word`."""
    return any(word in phrase_words(p) for p in DESCRIPTIONS[material].haptics)


def adjective_holds(word: str, readings: TouchReadings, thresholds: dict[str, float]) -> bool:
    """Whether `word` describes readings, given the calibrated thresholds."""
    if word in OPPOSITES:
        return not adjective_holds(OPPOSITES[word], readings, thresholds)
    spec = ADJECTIVES[word]
    value = getattr(readings, spec.reading)
    if not np.isfinite(value):
        return False
    return value < thresholds[word] if spec.below else value >= thresholds[word]


def haptic_sentence(readings: TouchReadings, thresholds: dict[str, float], rng: np.random.Generator) -> str:
    """'It feels <phrase>.' with the most specific Table 1 phrase that holds (ties drawn by `rng`)."""
    holding = [
        p
        for p in haptic_phrases()
        if all(adjective_holds(w, readings, thresholds) for w in required_words(p))
    ]
    if not holding:
        raise ValueError("no Table 1 haptics phrase holds; calibration thresholds are inconsistent")
    most = max(len(set(required_words(p))) for p in holding)
    best = [p for p in holding if len(set(required_words(p))) == most]
    return f"It feels {best[int(rng.integers(len(best)))]}."


MIN_STD = 1e-3  # floor of a touch density's spread (a material whose readings never vary)


def touch_features(stiffness: float, temperature_drop_c: float, friction: float) -> dict[str, float]:
    """The touch readings the haptic densities are fitted on (stiffness on a log scale)."""
    return {
        "log10_stiffness": math.log10(max(stiffness, 1e-9)),
        "temperature_drop_c": temperature_drop_c,
        "friction": friction,
    }


def touch_material(readings: TouchReadings, density: Mapping[str, Mapping[str, Mapping[str, float]]]) -> str:
    """The material whose calibrated touch-reading densities (independent normals) explain `readings`
    best; a reading that is not finite (no stroke samples) is left out."""
    features = touch_features(readings.stiffness, readings.temperature_drop_c, readings.friction)
    if not density:
        raise ValueError("the calibration has no touch densities; re-run `matcha calibrate`")

    def log_likelihood(material: str) -> float:
        total = 0.0
        for name, value in features.items():
            stats = density[material].get(name)
            if stats is None or not math.isfinite(value):
                continue
            std = max(stats["std"], MIN_STD)
            total += -0.5 * ((value - stats["mean"]) / std) ** 2 - math.log(std)
        return total

    return max(density, key=log_likelihood)

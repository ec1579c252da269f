"""The paper's sentence model: Table 1 phrases assigned per object, and the paper's sound sentences.

Touch and weight: the object's *measured* readings decide which material they indicate (touch: the
calibrated touch-reading densities; weight: the calibrated weight bands), and the object is given one
phrase drawn uniformly from that material's Table 1 list, seeded once per object and episode, so
touching or weighing it again says the same. Sound: the classifier's probabilities in the paper's
phrasing (85% / 50% thresholds, two-class sentences); a knock without a recording (fibre) is that
material with certainty.
"""

from __future__ import annotations

import math
import zlib
from collections.abc import Mapping, Sequence

import numpy as np

from pipeline.perception.vocabulary import DESCRIPTIONS, NO_IMPACT_MATERIAL, words_for
from pipeline.perception.weight import weight_band
from pipeline.types import SoundMode, TouchReadings

CERTAIN_ABOVE = 0.85  # "It is made of X."
PROBABLE_ABOVE = 0.50  # "It is probably made of X."; at or below: two classes
UNCERTAIN_PREFIX = "The material cannot be certainly confirmed according to the impact sound."
MIN_STD = 1e-3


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


def assigned_phrase(seed: int, object_key: str, modality: str, phrases: Sequence[str]) -> str:
    """One of `phrases`, fixed by the episode seed, the object (`object_key` names it within the
    episode) and the modality, so that repeats agree."""
    key = zlib.crc32(f"paper|{object_key}|{modality}".encode())
    rng = np.random.default_rng([int(seed), key])
    return phrases[int(rng.integers(len(phrases)))]


def paper_touch_sentence(material: str, seed: int, object_key: str) -> str:
    """'It feels <phrase>.' with a Table 1 haptics phrase of the indicated `material`."""
    return f"It feels {assigned_phrase(seed, object_key, 'haptics', words_for(material).haptics)}."


def paper_weight_sentence(mass_g: float, bands: list[dict], seed: int, object_key: str) -> str:
    """'It weighs <phrase>.' with a Table 1 weight phrase (numbers included) of the mass's band."""
    phrases = words_for(weight_band(mass_g, bands)).paper_weight
    return f"It weighs {assigned_phrase(seed, object_key, 'weight', phrases)}."


def ranked_materials(probabilities: Mapping[str, float]) -> list[tuple[str, float]]:
    """Material classes by probability, highest first; a knock with no clear impact is the
    material without recordings, with certainty."""
    ranked = sorted(
        ((m, float(p)) for m, p in probabilities.items() if m in DESCRIPTIONS),
        key=lambda item: item[1],
        reverse=True,
    )
    if not ranked or sum(p for _, p in ranked) <= 0.0:
        return [(NO_IMPACT_MATERIAL, 1.0)]
    return ranked


def paper_distinct_sentence(probabilities: Mapping[str, float]) -> str:
    """'It is made of X.' above 85%, 'It is probably made of X.' above 50%, else the two-class sentence."""
    ranked = ranked_materials(probabilities)
    (best, p_best), *rest = ranked
    if p_best > CERTAIN_ABOVE or not rest:
        return f"It is made of {best}."
    if p_best > PROBABLE_ABOVE:
        return f"It is probably made of {best}."
    second, p_second = rest[0]
    return (
        f"{UNCERTAIN_PREFIX} It could be {best} with a {round(100 * p_best)}% chance, "
        f"or {second} with a {round(100 * p_second)}% chance."
    )


def paper_indistinct_sentence(probabilities: Mapping[str, float], rng: np.random.Generator) -> str:
    """'It sounds A.' or, at ≤ 50%, 'It sounds A mostly and also a little bit B.' (Table 1 sound words)."""
    ranked = ranked_materials(probabilities)
    (best, p_best), *rest = ranked
    first_words = words_for(best).sound
    first = first_words[int(rng.integers(len(first_words)))]
    if p_best > PROBABLE_ABOVE or not rest:
        return f"It sounds {first}."
    second_words = [w for w in words_for(rest[0][0]).sound if w != first] or list(words_for(rest[0][0]).sound)
    second = second_words[int(rng.integers(len(second_words)))]
    return f"It sounds {first} mostly and also a little bit {second}."


def paper_sound_sentence(probabilities: Mapping[str, float], mode: str, rng: np.random.Generator) -> str:
    """The paper's knock sentence in `mode` (distinct | indistinct)."""
    if mode == SoundMode.DISTINCT:
        return paper_distinct_sentence(probabilities)
    if mode == SoundMode.INDISTINCT:
        return paper_indistinct_sentence(probabilities, rng)
    raise ValueError(f"unknown sound mode {mode!r}; modes: {', '.join(SoundMode)}")

"""Weight: the wrist sensor's mass → "It weighs 148g." (numeric) or "It weighs light." (adjective).

Adjective mode puts the mass into the band of the material it is most typical of (band edges fitted
by `matcha calibrate`) and uses that material's Table 1 weight words.
"""

from __future__ import annotations

import numpy as np

from pipeline.perception.vocabulary import words_for
from pipeline.types import WeightMode


def numeric_weight_sentence(mass_g: float) -> str:
    return f"It weighs {round(mass_g)}g."


def weight_band(mass_g: float, bands: list[dict]) -> str:
    """The material whose band holds `mass_g`; `bands` are sorted by upper edge (last one open)."""
    for band in bands:
        if band["upper_g"] is None or mass_g < band["upper_g"]:
            return band["material"]
    return bands[-1]["material"]


def adjective_weight_sentence(mass_g: float, bands: list[dict], rng: np.random.Generator) -> str:
    words = words_for(weight_band(mass_g, bands)).weight
    return f"It weighs {words[int(rng.integers(len(words)))]}."


def weight_sentence(mass_g: float, mode: str, bands: list[dict], rng: np.random.Generator) -> str:
    """The weigh sentence in `mode` (adjective | numeric)."""
    if mode == "numeric":
        return numeric_weight_sentence(mass_g)
    if mode == "adjective":
        return adjective_weight_sentence(mass_g, bands, rng)
    raise ValueError(f"unknown weight mode {mode!r}; modes: {', '.join(WeightMode)}")

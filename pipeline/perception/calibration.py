"""The perception calibration (models/perception.json): thresholds fitted from sampled objects, and
how often each sentence occurs per material under each protocol."""

from __future__ import annotations

import itertools
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipeline.perception.haptics import ADJECTIVES, OPPOSITES, material_uses, touch_features
from pipeline.perception.thresholds import best_split

FORMAT = "matcha-perception-calibration/2"
READINGS = (
    "impact_speed",
    "peak_force",
    "contact_time",
    "impulse",
    "stiffness",
    "temperature_drop_c",
    "friction",
    "mass_g",
)


@dataclass
class Calibration:
    """Everything perception needs that is measured rather than typed in."""

    materials: list[str]
    haptic_thresholds: dict[str, float]  # adjective -> threshold on its reading
    weight_bands: list[dict[str, Any]]  # [{material, upper_g}] sorted by mass; last upper_g is None
    reference_impulse: dict[str, float]  # typical knock impulse (N·s) per material
    thud_level_db: float  # loudness of a knock on a material without recordings
    sample_rate: int  # audio rate of the sound model the sentences were measured with
    weight_density: dict[str, dict[str, float]]  # material -> {mean_g, std_g} of weighed masses
    touch_density: dict[str, dict[str, dict[str, float]]]  # material -> touch feature -> {mean, std}
    sentences: dict[str, dict[str, dict[str, dict[str, dict[str, int]]]]] = field(default_factory=dict)
    # protocol -> skill -> table -> canonical sentence -> material -> count
    readings: dict[str, dict[str, dict[str, float]]] = field(
        default_factory=dict
    )  # material -> reading -> stats
    objects: int = 0
    seed: int = 0

    def save(self, path: Path) -> None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"format": FORMAT, **asdict(self)}, indent=1, sort_keys=False) + "\n")

    @classmethod
    def load(cls, path: Path) -> Calibration:
        """Read models/perception.json; a missing or foreign file is an error naming it."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"perception calibration {path} not found (run `matcha calibrate`)")
        try:
            content = json.loads(path.read_text())
        except json.JSONDecodeError as error:
            raise ValueError(f"perception calibration {path} is not valid JSON: {error}") from None
        if content.pop("format", None) != FORMAT:
            raise ValueError(f"{path} is not a perception calibration of format {FORMAT}")
        try:
            return cls(**content)
        except TypeError as error:
            raise ValueError(f"perception calibration {path} has unexpected fields: {error}") from None


def fit_haptic_thresholds(table: pd.DataFrame) -> dict[str, float]:
    """Per haptic adjective, the threshold on its reading that best matches Table 1.

    An object counts as positive for an adjective if its material uses the adjective in Table 1
    ("soft" instead follows whether the object is soft: plastic is either).
    """
    thresholds = {}
    for word, spec in ADJECTIVES.items():
        if word in OPPOSITES:
            continue
        if word == "soft":
            positive = table["soft"].to_numpy(bool)
        else:
            positive = table["material"].map(lambda m, w=word: material_uses(m, w)).to_numpy(bool)
        values = table[spec.reading].to_numpy(float)
        finite = np.isfinite(values)
        thresholds[word] = best_split(values[finite], positive[finite], spec.below, spec.log)
    return thresholds


def fit_weight_bands(table: pd.DataFrame) -> list[dict[str, Any]]:
    """Mass bands, one per material in order of typical mass, split where neighbours separate best."""
    medians = table.groupby("material")["mass_g"].median().sort_values()
    order = list(medians.index)
    bands = []
    for lighter, heavier in itertools.pairwise(order):
        pair = table[table["material"].isin([lighter, heavier])]
        upper = best_split(
            pair["mass_g"].to_numpy(float), (pair["material"] == lighter).to_numpy(), True, log=True
        )
        bands.append({"material": lighter, "upper_g": upper})
    bands.append({"material": order[-1], "upper_g": None})
    return bands


def weight_density(table: pd.DataFrame) -> dict[str, dict[str, float]]:
    """Mean and spread of the weighed mass per material (for numeric weight likelihoods)."""
    stats = table.groupby("material")["mass_g"].agg(["mean", "std"])
    return {m: {"mean_g": float(row["mean"]), "std_g": float(row["std"])} for m, row in stats.iterrows()}


def touch_density(table: pd.DataFrame) -> dict[str, dict[str, dict[str, float]]]:
    """Mean and spread of each touch feature per material: which material a touch's readings indicate
    (recorded beside every touch sentence, so that sentence and readings can be compared)."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for material, group in table.groupby("material"):
        rows = group[["stiffness", "temperature_drop_c", "friction"]].to_dict("records")
        features = pd.DataFrame([touch_features(**row) for row in rows])
        out[str(material)] = {
            name: {"mean": float(values.mean()), "std": float(values.std())}
            for name, values in features.items()
            if values.notna().any()
        }
    return out


def reading_stats(table: pd.DataFrame) -> dict[str, dict[str, dict[str, float]]]:
    """Mean, std, min and max of every reading per material (a summary for people)."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for material, group in table.groupby("material"):
        out[str(material)] = {
            name: {stat: float(getattr(group[name], stat)()) for stat in ("mean", "std", "min", "max")}
            for name in READINGS
            if name in group
        }
    return out

"""Stratified, grouped k-fold assignment: every material spread evenly, no recording divided."""

from __future__ import annotations

import zlib
from collections.abc import Sequence

import numpy as np
import pandas as pd


def stratified_group_folds(
    materials: Sequence[str], groups: Sequence[str], folds: int, seed: list[int]
) -> np.ndarray:
    """The fold (0..folds-1) of each clip.

    Within each material the groups are shuffled with a generator seeded by (`seed`, material) and
    dealt, largest first, to the fold holding the fewest clips of that material (ties: fewest clips
    overall, then the lowest index). All clips of a group share a fold. A material needs clips from
    at least two groups, so that every fold's training part holds it.
    """
    if folds < 2:
        raise ValueError(f"cross-validation needs at least 2 folds, got {folds}")
    clips = pd.DataFrame({"material": list(materials), "group": list(groups)})
    assignment = np.full(len(clips), -1, dtype=int)
    fold_sizes = np.zeros(folds, dtype=int)
    for material, rows in clips.groupby("material", sort=True):
        sizes = rows.groupby("group", sort=True).size()
        if len(sizes) < 2:
            raise ValueError(
                f"material {material!r} has clips from {len(sizes)} group; cross-validation needs at least 2"
            )
        rng = np.random.default_rng([*seed, zlib.crc32(str(material).encode())])
        shuffled = sizes.iloc[rng.permutation(len(sizes))]
        ordered = shuffled.iloc[np.argsort(-shuffled.to_numpy(), kind="stable")]
        material_sizes = np.zeros(folds, dtype=int)
        for group, size in ordered.items():
            fold = min(range(folds), key=lambda f: (material_sizes[f], fold_sizes[f], f))
            material_sizes[fold] += size
            fold_sizes[fold] += size
            assignment[rows.index[rows["group"] == group]] = fold
    return assignment

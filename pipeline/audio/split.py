"""Seeded, per-material, group-aware train/val/test split."""

from __future__ import annotations

import zlib

import numpy as np
import pandas as pd

SPLITS = ("train", "val", "test")


def split_targets(n_clips: int, val_fraction: float, test_fraction: float) -> tuple[int, int]:
    """Clip counts wanted in (val, test) for one material: the fractions rounded, at least one each
    (none in test when `test_fraction` is 0)."""
    test = max(1, round(n_clips * test_fraction)) if test_fraction > 0 else 0
    return max(1, round(n_clips * val_fraction)), test


def assign_splits(clips: pd.DataFrame, val_fraction: float, test_fraction: float, seed: int) -> pd.Series:
    """The split of each row of `clips` (columns material, group).

    Within each material the groups are shuffled with a generator seeded by (seed, material) and
    dealt to test, then val: in shuffled order, each group that still fits into the split's share
    of clips is taken (when none fits, the smallest group), so a long recording cut into many clips
    cannot fill a split on its own. The rest is train. A group is never divided. Every material
    needs clips in at least three groups (two with `test_fraction` 0: the test split comes from
    elsewhere, and none is drawn here).
    """
    if not 0 < val_fraction < 1 or not 0 <= test_fraction < 1 or val_fraction + test_fraction >= 1:
        raise ValueError(
            f"split fractions must be in (0, 1) ([0, 1) for test) with val + test < 1; got "
            f"val_fraction={val_fraction}, test_fraction={test_fraction}"
        )
    names = SPLITS if test_fraction > 0 else ("train", "val")
    split = pd.Series("train", index=clips.index, dtype=object)
    for material, rows in clips.groupby("material", sort=True):
        sizes = rows.groupby("group", sort=True).size()
        if len(sizes) < len(names):
            raise ValueError(
                f"material {material!r} has clips from {len(sizes)} group(s); "
                f"at least {len(names)} are needed "
                f"to put one in each of {', '.join(names)}"
            )
        rng = np.random.default_rng([seed, zlib.crc32(str(material).encode())])
        order = list(sizes.index[rng.permutation(len(sizes))])
        val_target, test_target = split_targets(len(rows), val_fraction, test_fraction)
        # test keeps two groups back (for val and train), val keeps one back (for train)
        for name, target, reserve in (("test", test_target, 2), ("val", val_target, 1)):
            if target:
                groups = deal_groups(order, sizes, target, reserve)
                split[rows.index[rows["group"].isin(groups)]] = name
    return split


def deal_groups(order: list[str], sizes: pd.Series, target: int, reserve: int) -> list[str]:
    """Take groups from `order` (in place) that fit into `target` clips, leaving `reserve` groups."""
    taken: list[str] = []
    held = 0
    for group in list(order):
        if len(order) <= reserve or held >= target:
            break
        if held + sizes[group] <= target:
            taken.append(group)
            held += sizes[group]
            order.remove(group)
    if not taken and len(order) > reserve:
        smallest = min(order, key=lambda group: sizes[group])
        taken.append(smallest)
        order.remove(smallest)
    return taken

"""Stratified, grouped k-fold assignment of the cross-validation."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from training.folds import stratified_group_folds

# The shipped clip counts (metal 7, glass 19, ceramic 25, plastic 13), one group per clip
SHIPPED = [("metal", 7), ("glass", 19), ("ceramic", 25), ("plastic", 13)]


def singleton_clips() -> tuple[list[str], list[str]]:
    materials = [m for m, n in SHIPPED for _ in range(n)]
    groups = [f"{m}/Clip_{i}" for m, n in SHIPPED for i in range(n)]
    return materials, groups


def test_every_material_is_spread_evenly_over_the_folds():
    materials, groups = singleton_clips()
    folds = stratified_group_folds(materials, groups, 5, [1, 0])
    table = pd.crosstab(pd.Series(materials, name="material"), pd.Series(folds, name="fold"))
    assert sorted(set(folds)) == [0, 1, 2, 3, 4]
    assert (table.max(axis=1) - table.min(axis=1) <= 1).all()  # e.g. metal 2/2/1/1/1
    sizes = np.bincount(folds)
    assert sizes.max() - sizes.min() <= 1 and sizes.sum() == 64


def test_groups_stay_whole_and_other_seeds_give_other_folds():
    materials = ["glass"] * 6 + ["metal"] * 6
    groups = ["g/a", "g/a", "g/a", "g/b", "g/c", "g/d", "m/a", "m/a", "m/b", "m/b", "m/c", "m/d"]
    for repeat in range(4):
        folds = stratified_group_folds(materials, groups, 3, [7, repeat])
        by_group = pd.Series(folds).groupby(pd.Series(groups)).nunique()
        assert (by_group == 1).all()
    materials, groups = singleton_clips()
    first = stratified_group_folds(materials, groups, 5, [1, 0])
    np.testing.assert_array_equal(first, stratified_group_folds(materials, groups, 5, [1, 0]))
    assert (first != stratified_group_folds(materials, groups, 5, [1, 1])).any()


def test_a_material_from_one_recording_is_an_error_naming_it():
    with pytest.raises(ValueError, match=r"material 'metal' has clips from 1 group"):
        stratified_group_folds(["metal", "metal", "glass", "glass"], ["m", "m", "g1", "g2"], 2, [0])

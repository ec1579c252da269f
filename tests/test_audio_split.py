"""The seeded, stratified, group-aware split."""

from __future__ import annotations

import pandas as pd
import pytest

from pipeline.audio.split import SPLITS, assign_splits

REAL_COUNTS = {"metal": 7, "glass": 19, "ceramic": 25, "plastic": 13}  # the shipped clips


def clip_table(counts: dict[str, int], group_size: int = 1) -> pd.DataFrame:
    rows = [
        {"clip_id": f"{material}-{i}", "material": material, "group": f"{material}/{i // group_size}"}
        for material, n in counts.items()
        for i in range(n)
    ]
    return pd.DataFrame(rows)


def test_same_seed_same_split_other_seed_other_split():
    clips = clip_table(REAL_COUNTS)
    first = assign_splits(clips, 0.15, 0.25, seed=1)
    assert first.equals(assign_splits(clips, 0.15, 0.25, seed=1))
    assert not first.equals(assign_splits(clips, 0.15, 0.25, seed=2))


@pytest.mark.parametrize("seed", range(5))
def test_every_material_is_in_every_split_in_proportion(seed):
    clips = clip_table(REAL_COUNTS)
    clips["split"] = assign_splits(clips, 0.15, 0.25, seed)
    counts = clips.groupby(["material", "split"]).size().unstack(fill_value=0)
    assert (counts[list(SPLITS)] >= 1).all().all()
    assert counts.loc["metal"].to_dict() == {"test": 2, "train": 4, "val": 1}
    assert counts.loc["ceramic"].to_dict() == {"test": 6, "train": 15, "val": 4}


@pytest.mark.parametrize("seed", range(5))
def test_groups_never_straddle_splits(seed):
    clips = clip_table({"glass": 30, "metal": 9}, group_size=3)
    clips["split"] = assign_splits(clips, 0.2, 0.2, seed)
    assert (clips.groupby("group")["split"].nunique() == 1).all()
    assert set(clips.loc[clips["material"] == "metal", "split"]) == set(SPLITS)


def test_material_with_too_few_groups_is_an_error_naming_it():
    clips = clip_table({"glass": 10, "metal": 4}, group_size=2)
    with pytest.raises(ValueError, match=r"material 'metal' has clips from 2 group\(s\)"):
        assign_splits(clips, 0.15, 0.25, seed=0)


def test_bad_fractions_are_an_error():
    with pytest.raises(ValueError, match=r"val_fraction=0\.6, test_fraction=0\.5"):
        assign_splits(clip_table(REAL_COUNTS), 0.6, 0.5, seed=0)


@pytest.mark.parametrize("seed", range(6))
def test_a_recording_cut_into_many_clips_cannot_fill_test_or_val(seed):
    clips = clip_table({"glass": 12, "metal": 7})
    recording = pd.DataFrame(
        {"clip_id": [f"run-{i}" for i in range(20)], "material": "glass", "group": "glass/run"}
    )
    clips = pd.concat([clips, recording], ignore_index=True)
    clips["split"] = assign_splits(clips, 0.15, 0.25, seed)
    glass = clips[clips["material"] == "glass"]
    assert glass.groupby("split").size().to_dict() == {"test": 8, "train": 20, "val": 4}
    assert set(glass.loc[glass["group"] == "glass/run", "split"]) == {"train"}


@pytest.mark.parametrize("seed", range(3))
def test_without_a_test_fraction_only_val_is_drawn_and_two_groups_suffice(seed):
    clips = clip_table({**REAL_COUNTS, "fibre": 2})  # the test split comes from another folder
    clips["split"] = assign_splits(clips, 0.15, 0.0, seed)
    counts = clips.groupby(["material", "split"]).size().unstack(fill_value=0)
    assert set(clips["split"]) == {"train", "val"}
    assert counts.loc["ceramic"].to_dict() == {"train": 21, "val": 4}
    assert counts.loc["fibre"].to_dict() == {"train": 1, "val": 1}

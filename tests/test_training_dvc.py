"""End to end: `dvc repro test-sound` runs prepare, augment, train and test-sound in a copy of the
repository; a forced re-run on the same machine gives the same dvc.lock (no wall-clock time in any
output)."""

from __future__ import annotations

import json

import pandas as pd

from benchmarks.workspace import copy_repo, run_dvc, shared_sources

TINY = {
    "augment": {"copies": 1},
    "shift": {"versions": 1},
    "train": {"epochs": 2, "channels": [8, 16], "ensemble": 2, "cv": {"folds": 2, "repeats": 1}},
}


def test_dvc_repro_of_the_audio_stages_on_tiny_parameters(tmp_path):
    repo = copy_repo(tmp_path, params={"audio": shared_sources(), **TINY})
    printed = run_dvc(repo, "repro", "test-sound").stdout
    assert "cross-validated accuracy" in printed and "95% CI" in printed and "wall time (log only)" in printed
    assert "test accuracy " in printed and "/15 = " in printed and "the paper: 14/15 = 93.33%" in printed

    manifest = pd.read_parquet(repo / "datasets/ycb_impact/clips.parquet")
    assert len(manifest) == 64 + 15 and set(manifest["split"]) == {"train", "val", "test"}
    assert (manifest["split"] == "test").sum() == 15
    assert len(list((repo / "datasets/ycb_impact/clips").glob("*.wav"))) == 64 + 15
    assert pd.read_parquet(repo / "datasets/ycb_impact/rejects.parquet").empty
    augmented = pd.read_parquet(repo / "datasets/ycb_impact/augmented.parquet")
    assert len(augmented) == 64  # one copy of every train and val clip, none of a test clip
    sound = json.loads((repo / "metrics/sound.json").read_text())
    assert sound["test_clips"] == 15 and sound["paper_test_correct"] == 14
    metrics = json.loads((repo / "metrics/sound_train.json").read_text())
    assert 0 <= metrics["cv_ci_low"] <= metrics["cv_accuracy"] <= metrics["cv_ci_high"] <= 1
    assert 0 <= metrics["shift_ci_low"] <= metrics["shift_accuracy"] <= metrics["shift_ci_high"] <= 1
    assert metrics["cv"]["n_clips"] == 64 and metrics["epochs"] == 2
    assert (repo / "models/sound.pt").stat().st_size > 0
    assert metrics["out_of_fold"]["n_clips"] == int((manifest["split"] != "test").sum())
    assert (repo / "models/sound_folds.pt").stat().st_size > 0

    status = run_dvc(repo, "status", "test-sound")  # test-sound and the stages upstream of it
    assert "up to date" in status.stdout, status.stdout
    shown = run_dvc(repo, "metrics", "show", "--json")
    assert "cv_accuracy" in shown.stdout and "test_accuracy" in shown.stdout
    plots = json.loads(run_dvc(repo, "plots", "show", "--json").stdout)
    mine = {
        "Sound classifier training curves",
        "plots/sound_confusion.csv",
        "plots/sound_confusion.png",
        "plots/sound_shift.csv",
        "plots/sound_shift.png",
    }
    assert mine <= set(plots["data"])
    assert not mine & {error["name"] for error in plots.get("errors", [])}

    lock = (repo / "dvc.lock").read_text()
    run_dvc(repo, "repro", "-f", "test-sound")
    assert (repo / "dvc.lock").read_text() == lock

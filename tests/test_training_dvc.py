"""End to end: `dvc repro train` runs prepare, augment and train in a copy of the repository."""

from __future__ import annotations

import json

import pandas as pd
from helpers_repo import copy_repo, run_dvc

TINY = {
    "augment": {"copies": 1},
    "train": {"epochs": 2, "patience": 2, "channels": [8, 16]},
}


def test_dvc_repro_of_the_audio_stages_on_tiny_parameters(tmp_path, shared_clips):
    repo = copy_repo(tmp_path, params={"audio": {"source": str(shared_clips)}, **TINY})
    run_dvc(repo, "repro", "train")

    manifest = pd.read_parquet(repo / "datasets/ycb_impact/clips.parquet")
    assert len(manifest) == 64 and set(manifest["split"]) == {"train", "val", "test"}
    assert len(list((repo / "datasets/ycb_impact/clips").glob("*.wav"))) == 64
    assert pd.read_parquet(repo / "datasets/ycb_impact/rejects.parquet").empty
    augmented = pd.read_parquet(repo / "datasets/ycb_impact/augmented.parquet")
    assert len(augmented) == (manifest["split"] == "train").sum()
    metrics = json.loads((repo / "metrics/sound.json").read_text())
    assert 0 <= metrics["test_accuracy"] <= 1 and metrics["epochs_run"] <= 2
    assert (repo / "models/sound.pt").stat().st_size > 0

    status = run_dvc(repo, "status", "train")  # train and the stages upstream of it
    assert "up to date" in status.stdout, status.stdout
    shown = run_dvc(repo, "metrics", "show", "--json")
    assert "test_accuracy" in shown.stdout
    plots = json.loads(run_dvc(repo, "plots", "show", "--json").stdout)
    mine = {"Sound classifier training curves", "plots/sound_confusion.csv", "plots/sound_confusion.png"}
    assert mine <= set(plots["data"])
    assert not mine & {error["name"] for error in plots.get("errors", [])}

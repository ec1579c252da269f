"""`matcha evaluate DIR` scores a folder of MCAP recordings, one of them incomplete."""

from __future__ import annotations

import dataclasses
import json
from contextlib import nullcontext
from pathlib import Path

import pandas as pd
import pytest
from PIL import Image

from eval.stats import sound_only_success, wilson_interval
from pipeline.cli import main
from pipeline.record import synthetic
from pipeline.record.writer import McapRecorder


def _record(
    path: Path, episode_id: str, agent: str, sound_mode: str, *, picked: str | None, crash: bool = False
) -> None:
    """A synthetic episode through the real recorder; `crash` raises inside it (incomplete)."""
    world, scene = synthetic.make_world(), synthetic.make_scene(seed=int(episode_id.rsplit("-s", 1)[1]))
    metadata = synthetic.episode_metadata(scene, episode_id) | {"agent": agent, "sound_mode": sound_mode}
    events = list(synthetic.episode_events(world, scene, frames_per_skill=0))
    with pytest.raises(RuntimeError) if crash else nullcontext(), McapRecorder(path, world=world) as recorder:
        recorder.on_scene(scene, metadata)
        for name, argument in events[: 3 if crash else None]:
            getattr(recorder, name)(*(argument if name == "on_skill" else (argument,)))
        if crash:
            raise RuntimeError("LLM server down")
        outcome = synthetic.outcome(scene, sim_duration_s=9.0)
        target = outcome.target
        recorder.on_end(dataclasses.replace(outcome, picked=picked, success=picked == target))


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("recordings")
    scene = synthetic.make_scene()
    glass, metal = scene.objects[0].name, scene.objects[1].name  # the target is the glass block
    _record(
        folder / "bayes-distinct" / "bayes-distinct-s0.mcap",
        "bayes-distinct-s0",
        "bayes",
        "distinct",
        picked=glass,
    )
    _record(
        folder / "bayes-distinct" / "bayes-distinct-s1.mcap",
        "bayes-distinct-s1",
        "bayes",
        "distinct",
        picked=metal,
    )
    _record(
        folder / "bayes-distinct" / "bayes-distinct-s2.mcap",
        "bayes-distinct-s2",
        "bayes",
        "distinct",
        picked=None,
        crash=True,
    )
    _record(
        folder / "other" / "gguf-indistinct-s5.mcap", "gguf-indistinct-s5", "gguf", "indistinct", picked=glass
    )
    return folder


def test_evaluate_scores_a_folder_with_an_incomplete_episode(recordings, tmp_path):
    sound = tmp_path / "sound.json"
    sound.write_text(json.dumps({"test_accuracy": 0.9, "val_accuracy": 0.9}))
    out = tmp_path / "out"
    code = main(
        [
            "--params",
            str(tmp_path / "none.yaml"),
            "evaluate",
            str(recordings),
            "--sound-metrics",
            str(sound),
            "--report",
            str(out / "table.md"),
            "--metrics",
            str(out / "episodes.json"),
            "--plots-dir",
            str(out / "plots"),
        ]
    )
    assert code == 0
    metrics = json.loads((out / "episodes.json").read_text())
    bayes = metrics["settings"]["bayes-distinct"]
    assert (bayes["episodes"], bayes["complete"]) == (3, 2)
    assert bayes["success_rate"] == pytest.approx(0.5)
    assert [bayes["ci_low"], bayes["ci_high"]] == pytest.approx(wilson_interval(1, 2), abs=1e-6)
    assert metrics["settings"]["gguf-indistinct"]["success_rate"] == 1.0
    assert metrics["baselines"]["sound_only_theory"] == pytest.approx(sound_only_success(0.9), abs=1e-6)
    report = (out / "table.md").read_text()
    assert "| `bayes-distinct` | 1 | glass → metal (1) |" in report  # what was picked instead
    assert "| `gguf` | text-ada-001 |" in report and "28.57%" in report and "19.05%" in report
    assert "1 incomplete episode(s)" in report
    success = pd.read_csv(out / "plots" / "success.csv")
    assert list(success["setting"]) == ["bayes-distinct", "gguf-indistinct"]
    assert success["success_rate"].tolist() == pytest.approx([50.0, 100.0])
    assert set(pd.read_csv(out / "plots" / "actions.csv").columns) >= {"setting", "knock_on", "actions"}
    for name in ("success.png", "actions.png"):
        with Image.open(out / "plots" / name) as image:
            assert image.format == "PNG" and image.width > 100


def test_evaluate_names_a_missing_source(tmp_path, capsys):
    code = main(["evaluate", str(tmp_path / "nowhere.parquet"), "--report", str(tmp_path / "t.md")])
    assert code == 2
    assert "nowhere.parquet not found" in capsys.readouterr().err
    assert not (tmp_path / "t.md").exists()


def test_evaluate_refuses_sound_metrics_without_test_accuracy(recordings, tmp_path, capsys):
    sound = tmp_path / "sound.json"
    sound.write_text(json.dumps({"accuracy": 0.9}))
    code = main(
        ["evaluate", str(recordings), "--sound-metrics", str(sound), "--report", str(tmp_path / "t.md")]
    )
    assert code == 2
    assert "test_accuracy" in capsys.readouterr().err

"""`matcha evaluate DIR` scores a folder of real recorded episodes, one of them incomplete."""

from __future__ import annotations

import json
from contextlib import nullcontext
from pathlib import Path

import pandas as pd
import pytest
from helpers_episodes import EpisodeEvents, planner_episode, relabelled, replay
from PIL import Image

from eval.stats import sound_only_success
from pipeline.cli import main
from pipeline.record.writer import McapRecorder
from pipeline.stats import wilson_interval

pytestmark = pytest.mark.usefixtures("episode_models")  # real episodes need trained models


def _record(path: Path, episode_id: str, agent: str, sound_mode: str, *, pick: int | None) -> EpisodeEvents:
    """The bayes planner's real episode of the id's seed, recorded as `episode_id` of `agent`,
    ending with the pick of scene object `pick` (None: it crashes after its first skill)."""
    seed = int(episode_id.rsplit("-s", 1)[1])
    identity = {"episode_id": episode_id, "setting": episode_id.rsplit("-s", 1)[0], "agent": agent}
    episode = relabelled(planner_episode("bayes", seed), identity | {"sound_mode": sound_mode})
    with pytest.raises(RuntimeError) if pick is None else nullcontext(), McapRecorder(path) as recorder:
        if pick is None:
            replay(episode, recorder, skills=1)
            raise RuntimeError("LLM server down")
        scene = episode.scene
        picked = scene.objects[pick]
        replay(
            episode, recorder, outcome={"picked": picked.name, "success": picked.object_id == scene.target_id}
        )
    return episode


def _target(episode: EpisodeEvents) -> int:
    return next(k for k, o in enumerate(episode.scene.objects) if o.object_id == episode.scene.target_id)


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> tuple[Path, str]:
    """Four episodes, one incomplete; returns the folder and the expected confusion entry."""
    folder = tmp_path_factory.mktemp("recordings")
    setting = folder / "bayes-distinct"
    _record(
        setting / "bayes-distinct-s0.mcap",
        "bayes-distinct-s0",
        "bayes",
        "distinct",
        pick=_target(planner_episode("bayes", 0)),
    )
    wrong = planner_episode("bayes", 1)
    other = (_target(wrong) + 1) % len(wrong.scene.objects)
    _record(setting / "bayes-distinct-s1.mcap", "bayes-distinct-s1", "bayes", "distinct", pick=other)
    _record(setting / "bayes-distinct-s2.mcap", "bayes-distinct-s2", "bayes", "distinct", pick=None)
    gguf = folder / "other" / "gguf-indistinct-s5.mcap"
    _record(gguf, "gguf-indistinct-s5", "gguf", "indistinct", pick=_target(planner_episode("bayes", 5)))
    confusion = f"{wrong.scene.target_material} → {wrong.scene.objects[other].truth.material} (1)"
    return folder, confusion


def test_evaluate_scores_a_folder_with_an_incomplete_episode(recordings, tmp_path):
    recordings, confusion = recordings
    sound = tmp_path / "sound.json"
    sound.write_text(json.dumps({"cv_accuracy": 0.9, "cv_ci_low": 0.8, "cv_ci_high": 0.95}))
    out = tmp_path / "out"
    code = main(
        [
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
    assert f"| `bayes-distinct` | 1 | {confusion} |" in report  # what was picked instead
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


def test_evaluate_refuses_sound_metrics_without_cv_accuracy(recordings, tmp_path, capsys):
    recordings, _ = recordings
    sound = tmp_path / "sound.json"
    sound.write_text(json.dumps({"accuracy": 0.9}))
    code = main(
        ["evaluate", str(recordings), "--sound-metrics", str(sound), "--report", str(tmp_path / "t.md")]
    )
    assert code == 2
    assert "cv_accuracy" in capsys.readouterr().err

"""`matcha evaluate DIR` scores a folder of real recorded episodes, one of them incomplete."""

from __future__ import annotations

import json
import shutil
from contextlib import nullcontext
from pathlib import Path

import pandas as pd
import pytest
from helpers_episodes import planner_episode
from PIL import Image

from eval.stats import sound_only_success
from pipeline.agent.observers import EpisodeEvents
from pipeline.cli import main
from pipeline.record.writer import McapRecorder
from pipeline.stats import wilson_interval

pytestmark = pytest.mark.usefixtures("episode_models")  # real episodes need trained models


def _record(path: Path, episode_id: str, agent: str, sound_mode: str, *, pick: int | None) -> EpisodeEvents:
    """The bayes planner's real episode of the id's seed, recorded as `episode_id` of `agent`,
    ending with the pick of scene object `pick` (None: it crashes after its first skill)."""
    seed = int(episode_id.rsplit("-s", 1)[1])
    setting = episode_id.rsplit("-s", 1)[0]
    identity = {
        "episode_id": episode_id,
        "setting": setting,
        "protocol": setting.split("-", 1)[0],
        "agent": agent,
    }
    episode = planner_episode("bayes", seed).relabelled(**identity | {"sound_mode": sound_mode})
    with pytest.raises(RuntimeError) if pick is None else nullcontext(), McapRecorder(path) as recorder:
        if pick is None:
            episode.replay(recorder, skills=1)
            raise RuntimeError("LLM server down")
        scene = episode.scene
        picked = scene.objects[pick]
        episode.replay(
            recorder, outcome={"picked": picked.name, "success": picked.object_id == scene.target_id}
        )
    return episode


def _target(episode: EpisodeEvents) -> int:
    return next(k for k, o in enumerate(episode.scene.objects) if o.object_id == episode.scene.target_id)


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> tuple[Path, str]:
    """Four episodes, one incomplete; returns the folder and the expected confusion entry."""
    folder = tmp_path_factory.mktemp("recordings")
    setting = folder / "paper-bayes-distinct"
    _record(
        setting / "paper-bayes-distinct-s0.mcap",
        "paper-bayes-distinct-s0",
        "bayes",
        "distinct",
        pick=_target(planner_episode("bayes", 0)),
    )
    wrong = planner_episode("bayes", 1)
    other = (_target(wrong) + 1) % len(wrong.scene.objects)
    _record(
        setting / "paper-bayes-distinct-s1.mcap", "paper-bayes-distinct-s1", "bayes", "distinct", pick=other
    )
    _record(
        setting / "paper-bayes-distinct-s2.mcap", "paper-bayes-distinct-s2", "bayes", "distinct", pick=None
    )
    gguf = folder / "other" / "paper-gguf-indistinct-s5.mcap"
    _record(gguf, "paper-gguf-indistinct-s5", "gguf", "indistinct", pick=_target(planner_episode("bayes", 5)))
    confusion = f"{wrong.scene.target_material} → {wrong.scene.objects[other].truth.material} (1)"
    return folder, confusion


def evaluate(source: Path, out: Path, *options: str) -> int:
    """`matcha evaluate SOURCE` with its report, metrics and plots in `out`."""
    outputs = ["--report", str(out / "table.md"), "--metrics", str(out / "episodes.json")]
    return main(["evaluate", str(source), *outputs, "--plots-dir", str(out / "plots"), *options])


def test_evaluate_scores_a_folder_with_an_incomplete_episode(recordings, tmp_path):
    recordings, confusion = recordings
    sound = tmp_path / "sound.json"
    headline = {"test_accuracy": 0.9, "test_ci_low": 0.8, "test_ci_high": 0.95}
    sound.write_text(json.dumps({**headline, "test_correct": 9, "test_clips": 10}))
    out = tmp_path / "out"
    assert evaluate(recordings, out, "--sound-metrics", str(sound)) == 0
    metrics = json.loads((out / "episodes.json").read_text())
    bayes = metrics["settings"]["paper-bayes-distinct"]
    assert bayes["protocol"] == "paper" and (bayes["episodes"], bayes["complete"]) == (3, 2)
    assert bayes["success_rate"] == pytest.approx(0.5)
    assert [bayes["ci_low"], bayes["ci_high"]] == pytest.approx(wilson_interval(1, 2), abs=1e-6)
    assert metrics["settings"]["paper-gguf-indistinct"]["success_rate"] == 1.0
    baselines = metrics["baselines"]
    assert baselines["sound_only_theory"] == pytest.approx(sound_only_success(0.9), abs=1e-6)
    assert baselines["sound_test_accuracy"] == pytest.approx(0.9)
    report = (out / "table.md").read_text()
    assert f"| `paper-bayes-distinct` | 1 | {confusion} |" in report  # what was picked instead
    assert "## Paper protocol" in report and "## Extended protocol" not in report  # only paper episodes
    lines = report.splitlines()
    gguf = next(line for line in lines if line.startswith("| `gguf` |"))
    assert gguf.startswith("| `gguf` | ours, paper protocol | LLM: SmolLM2-135M-Instruct")
    assert "100.00%" in gguf.split(" | ")[4]  # the indistinct column: 1/1
    ada = next(line for line in lines if line.startswith("| paper: text-ada-001 |"))
    assert "paper (reported)" in ada and "28.57%" in ada and "19.05%" in ada  # the paper's own row
    sound_only = next(line for line in lines if line.startswith("| sound-only baseline | ours"))
    assert f"{100 * sound_only_success(0.9):.2f}%" in sound_only
    assert "p on the test clips = 90.00% (9/10)" in sound_only
    assert "1 incomplete episode(s)" in report
    success = pd.read_csv(out / "plots" / "success.csv")
    ours = success[success["source"] != "paper (reported)"]
    assert list(ours["setting"]) == ["paper-bayes-distinct", "paper-gguf-indistinct"]
    assert ours["success_rate"].tolist() == pytest.approx([50.0, 100.0])
    assert set(ours["protocol"]) == {"paper"} and len(success) > len(ours)  # the paper's rows beside ours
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
    recordings, _ = recordings
    sound = tmp_path / "sound.json"
    sound.write_text(json.dumps({"accuracy": 0.9}))
    code = main(
        ["evaluate", str(recordings), "--sound-metrics", str(sound), "--report", str(tmp_path / "t.md")]
    )
    assert code == 2
    assert "test_accuracy" in capsys.readouterr().err


def test_a_recording_under_two_names_is_scored_once(recordings, tmp_path, capsys):
    recordings, _ = recordings
    folder = tmp_path / "recordings"
    shutil.copytree(recordings, folder)
    original = folder / "paper-bayes-distinct" / "paper-bayes-distinct-s0.mcap"
    copy = folder / "backup" / "s0 again.mcap"
    copy.parent.mkdir()
    copy.write_bytes(original.read_bytes())
    out = tmp_path / "out"
    assert evaluate(folder, out) == 0
    bayes = json.loads((out / "episodes.json").read_text())["settings"]["paper-bayes-distinct"]
    assert (bayes["episodes"], bayes["complete"]) == (3, 2) and bayes["success_rate"] == pytest.approx(0.5)
    said = capsys.readouterr()
    assert (
        f"left out {copy}: episode paper-bayes-distinct-s0 again ({original} is the one counted)" in said.err
    )
    assert "(1/2, 1 incomplete)" in said.out
    assert "1 recording(s) repeat the episode id of one already counted" in (out / "table.md").read_text()

"""End to end: `dvc repro` on tiny parameters in a copy of the repository, then `matcha generate`
in that copy: parallel and Ray runs equal the serial one, a killed run resumes, failures are
recorded as incomplete."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import time
from pathlib import Path

import pandas as pd
import pytest
import yaml
from PIL import Image

from benchmarks.workspace import matcha, run_dvc, tool_environment
from pipeline.episodes.output import is_complete
from pipeline.record.index import CACHE_COLUMNS

SETTINGS = [
    "paper-bayes-distinct",
    "paper-sound_rule-distinct",
]  # LLM settings: tests/test_agent_* (slow on 2 cores)
# columns that measure the machine (times, file names, the bytes, which hold wall times), not the episode
MACHINE_COLUMNS = ["wall_duration_s", "llm_latency_s", "path", *CACHE_COLUMNS]


def index_of(repo: Path, folder: Path, scratch: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The episodes and turns tables of a folder of recordings (indexed into `scratch`), without
    machine-dependent columns."""
    out = scratch / f"{folder.name}-index" / "episodes.parquet"
    done = matcha(
        repo, "index", str(folder), "--out", str(out), "--turns", str(out.with_name("turns.parquet"))
    )
    assert done.returncode == 0, done.stderr
    episodes = pd.read_parquet(out).drop(columns=MACHINE_COLUMNS).sort_values("episode_id", ignore_index=True)
    turns = pd.read_parquet(out.with_name("turns.parquet"))
    turns = turns.drop(columns=[c for c in MACHINE_COLUMNS if c in turns.columns])
    return episodes, turns.sort_values(["episode_id", "sim_time"], kind="stable", ignore_index=True)


@pytest.fixture(scope="module")
def repo(calibrated_repo) -> Path:
    """The calibrated repository copy after a whole `dvc repro` (its generate section: SETTINGS)."""
    run_dvc(calibrated_repo, "repro")
    return calibrated_repo


def test_dvc_repro_makes_every_output_and_then_has_nothing_to_do(repo):
    for setting in SETTINGS:
        recordings = sorted((repo / "episodes" / setting).glob("*.mcap"))
        assert [p.stem for p in recordings] == [f"{setting}-s1000", f"{setting}-s1001"]
        assert all(is_complete(p) for p in recordings)
    episodes = pd.read_parquet(repo / "index/episodes.parquet")
    assert sorted(episodes["setting"].unique()) == sorted(SETTINGS) and len(episodes) == 4
    assert episodes["complete"].all()
    assert set(pd.read_parquet(repo / "index/turns.parquet")["episode_id"]) == set(episodes["episode_id"])
    metrics = json.loads((repo / "metrics/episodes.json").read_text())
    assert set(metrics["settings"]) == set(SETTINGS)
    sound = json.loads((repo / "metrics/sound.json").read_text())  # the final model on the 15 test clips
    assert sound["test_clips"] == 15 and sound["test_accuracy"] == sound["test_correct"] / 15
    assert metrics["baselines"]["sound_test_accuracy"] == pytest.approx(sound["test_accuracy"], abs=1e-6)
    table = (repo / "reports/table.md").read_text()
    assert (
        "| `bayes` | ours, paper protocol |" in table and "| `sound_rule` | ours, paper protocol |" in table
    )
    assert "text-davinci-003" in table  # the paper's rows stand beside ours
    plotted = set(pd.read_csv(repo / "plots/success.csv")["setting"])
    assert {name for name in plotted if not name.startswith("paper: ")} == set(SETTINGS)  # and the paper's
    assert len(pd.read_csv(repo / "plots/actions.csv")) == 2
    for name in ("success.png", "actions.png"):
        with Image.open(repo / "plots" / name) as image:
            assert image.format == "PNG"

    shown = json.loads(run_dvc(repo, "metrics", "show", "--json").stdout)
    assert "paper-bayes-distinct" in json.dumps(shown)
    plots = run_dvc(repo, "plots", "show", "--json", "plots/success.csv").stdout
    assert "paper-bayes-distinct" in plots
    again = run_dvc(repo, "repro")  # only the cheap `source` stage runs: it lists the audio source
    assert "didn't change, skipping" in again.stdout
    assert re.findall(r"Running stage '([^']+)'", again.stdout) == ["source"]
    assert run_dvc(repo, "status").stdout.split() == ["source:", "always", "changed"]


def test_two_workers_and_ray_record_the_serial_episodes(repo, tmp_path):
    serial = index_of(repo, repo / "episodes" / "paper-bayes-distinct", tmp_path)
    for executor in ("local", "ray"):
        out = tmp_path / executor
        done = matcha(
            repo,
            "generate",
            "--agent",
            "bayes",
            "--sound-mode",
            "distinct",
            "--workers",
            "2",
            "--executor",
            executor,
            "--out",
            str(out),
        )
        assert done.returncode == 0, done.stderr
        assert f"2 {executor} worker(s)" in done.stderr
        episodes, turns = index_of(repo, out, tmp_path)
        pd.testing.assert_frame_equal(episodes, serial[0])
        pd.testing.assert_frame_equal(turns, serial[1])


def test_a_killed_generate_resumes_without_redoing_complete_episodes(repo, tmp_path):
    out = tmp_path / "resume"
    command = [
        "matcha",
        "generate",
        "--agent",
        "bayes",
        "--sound-mode",
        "indistinct",
        "--episodes",
        "4",
        "--workers",
        "1",
        "--out",
        str(out),
    ]
    process = subprocess.Popen(
        command,
        cwd=repo,
        env=tool_environment(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    deadline = time.monotonic() + 180
    while not list(out.glob("*.mcap")) and time.monotonic() < deadline and process.poll() is None:
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    before = {p.name: p.stat().st_mtime_ns for p in out.glob("*.mcap")}
    assert 1 <= len(before) < 4, "the run should have been killed part-way"
    assert all(is_complete(out / name) for name in before)  # nothing half-written under a final name

    done = matcha(repo, *command[1:])
    assert done.returncode == 0, done.stderr
    assert f"{len(before)} already complete, running {4 - len(before)}" in done.stderr
    after = {p.name: p.stat().st_mtime_ns for p in out.glob("*.mcap")}
    assert len(after) == 4 and all(after[name] == mtime for name, mtime in before.items())
    assert not list(out.glob(".*.partial"))


def test_failed_episodes_are_recorded_incomplete_and_retried(repo, tmp_path):
    params = yaml.safe_load((repo / "params.yaml").read_text())
    params["agent"]["openai"].update({"retries": 0, "timeout_s": 2})
    params_file = tmp_path / "params.yaml"
    params_file.write_text(yaml.safe_dump(params))
    env = tool_environment() | {"OPENAI_BASE_URL": "http://127.0.0.1:9/v1", "OPENAI_API_KEY": "none"}
    out = tmp_path / "down"
    command = [
        "--params",
        str(params_file),
        "generate",
        "--agent",
        "openai:text-davinci-003",
        "--sound-mode",
        "distinct",
        "--episodes",
        "2",
        "--out",
        str(out),
    ]
    done = matcha(repo, *command, env=env)
    assert done.returncode == 1
    assert "2 incomplete" in done.stderr and "run the same command again" in done.stderr
    recordings = sorted(out.glob("*.mcap"))
    assert len(recordings) == 2 and not any(is_complete(p) for p in recordings)
    episodes, _ = index_of(repo, out, tmp_path)
    assert not episodes["complete"].any() and episodes["error"].str.len().gt(0).all()

    again = matcha(repo, *command, env=env)  # still down: both are tried again, none is skipped
    assert again.returncode == 1 and "0 already complete, running 2" in again.stderr

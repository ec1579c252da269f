"""`matcha generate` under faults, with real episodes in a calibrated repository copy: it keeps what it
did not write, never deletes a recording, asks the server it is pointed at, stops a setting whose
LLM server is down, keeps a killed run's scratch files beside the output and records the same code
version on every executor; lets one run at a time write a folder, counts only intact
recordings as complete, cuts a trickling server at its deadline and leaves no orphan workers."""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
import yaml
from helpers_damage import flip_bit, largest_chunk_middle, reads_through
from helpers_llm_server import completion_reply, scripted_server, trickling_server

from benchmarks.llama_server import free_port
from benchmarks.workspace import matcha, merge, run_dvc, tool_environment
from pipeline.episodes.episode import code_version
from pipeline.episodes.output import FINGERPRINT_FILE, is_complete
from pipeline.params import ParamsError, load_params
from pipeline.record.reader import read_episode

SETTING = "paper-bayes-indistinct"  # matcha generate runs the paper protocol by default
PLANNER = ["--agent", "bayes", "--sound-mode", "indistinct", "--workers", "1"]
OPENAI = ["--agent", "openai:tiny-model", "--sound-mode", "distinct", "--workers", "1"]


def params_file(repo: Path, folder: Path, updates: dict) -> Path:
    """The copy's params.yaml with `updates` merged in, written into `folder`."""
    path = folder / "params.yaml"
    path.write_text(yaml.safe_dump(merge(yaml.safe_load((repo / "params.yaml").read_text()), updates)))
    return path


def episode_meta(path: Path) -> dict[str, str]:
    return read_episode(path, topics=()).metadata["episode"]


def superseded(out: Path) -> list[Path]:
    """The files moved aside into `out/.superseded/<time>/`."""
    return sorted((out / ".superseded").glob("*/*"))


@pytest.fixture(scope="module")
def recorded(calibrated_repo: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder where `matcha generate` recorded three complete bayes-indistinct episodes (copy it)."""
    out = tmp_path_factory.mktemp("recorded") / SETTING
    done = matcha(calibrated_repo, "generate", *PLANNER, "--episodes", "3", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert len(list(out.glob("*.mcap"))) == 3
    return out


def copy_of(folder: Path, target: Path) -> Path:
    shutil.copytree(folder, target)
    return target


# 1. generate deletes recordings --------------------------------------------------------------


def test_a_shorter_run_keeps_the_recordings_outside_its_seeds(calibrated_repo, recorded, tmp_path):
    out = copy_of(recorded, tmp_path / SETTING)
    before = {p.name: p.read_bytes() for p in out.glob("*.mcap")}
    done = matcha(calibrated_repo, "generate", *PLANNER, "--episodes", "1", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "kept 2 recording(s) outside the planned seeds" in done.stderr
    assert "1 already complete, running 0" in done.stderr
    assert {p.name: p.read_bytes() for p in out.glob("*.mcap")} == before


def test_a_folder_of_someone_elses_recordings_is_refused_and_replace_moves_them_aside(
    calibrated_repo, recorded, tmp_path
):
    out = tmp_path / "drives"
    out.mkdir()
    theirs = sorted(recorded.glob("*.mcap"))
    for index, source in enumerate(theirs):  # valid MCAP files of someone else, no generation.json
        shutil.copy2(source, out / f"drive-{index}.mcap")
    shutil.copy2(theirs[0], out / f"{SETTING}-s1000.mcap")  # even one under a planned name
    before = {p.name: p.read_bytes() for p in out.iterdir()}

    refused = matcha(calibrated_repo, "generate", *PLANNER, "--episodes", "2", "--out", str(out))
    assert refused.returncode == 2
    assert "--replace" in refused.stderr and "nothing was changed" in refused.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before  # not even a generation.json

    replaced = matcha(
        calibrated_repo, "generate", *PLANNER, "--episodes", "2", "--out", str(out), "--replace"
    )
    assert replaced.returncode == 0, replaced.stderr
    assert "0 already complete, running 2" in replaced.stderr  # their s1000 was not taken for ours
    assert {p.name: p.read_bytes() for p in superseded(out)} == before
    assert sorted(p.name for p in out.glob("*.mcap")) == [f"{SETTING}-s1000.mcap", f"{SETTING}-s1001.mcap"]


def test_another_settings_folder_is_refused(calibrated_repo, recorded, tmp_path):
    out = copy_of(recorded, tmp_path / SETTING)
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    random_agent = ["--agent", "random", "--sound-mode", "indistinct", "--episodes", "1"]
    refused = matcha(calibrated_repo, "generate", *random_agent, "--out", str(out))
    assert refused.returncode == 2 and f"{FINGERPRINT_FILE} is for the setting '{SETTING}'" in refused.stderr
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_foreign_file_under_a_planned_name_is_refused_in_our_own_folder(
    calibrated_repo, recorded, tmp_path
):
    out = copy_of(recorded, tmp_path / SETTING)
    other = tmp_path / "paper-random-indistinct"
    made = matcha(calibrated_repo, "generate", "--agent", "random", "--sound-mode", "indistinct",
                  "--episodes", "1", "--first-seed", "1003", "--out", str(other))  # fmt: skip
    assert made.returncode == 0, made.stderr
    shutil.copy2(other / "paper-random-indistinct-s1003.mcap", out / f"{SETTING}-s1003.mcap")
    refused = matcha(calibrated_repo, "generate", *PLANNER, "--episodes", "4", "--out", str(out))
    assert refused.returncode == 2 and f"{SETTING}-s1003.mcap" in refused.stderr
    assert episode_meta(out / f"{SETTING}-s1003.mcap")["setting"] == "paper-random-indistinct"  # untouched


def test_stale_recordings_are_moved_aside_not_deleted(calibrated_repo, recorded, tmp_path):
    out = copy_of(recorded, tmp_path / SETTING)
    before = {p.name: p.read_bytes() for p in out.glob("*.mcap")}
    changed = params_file(calibrated_repo, tmp_path, {"agent": {"bayes": {"confidence": 0.9}}})
    args = ["--params", str(changed), "generate", *PLANNER, "--episodes", "2", "--out", str(out)]
    done = matcha(calibrated_repo, *args)
    assert done.returncode == 0, done.stderr
    assert "inputs changed since the 3 recording(s) were made; moved them to" in done.stderr
    assert {p.name: p.read_bytes() for p in superseded(out)} == before
    assert sorted(p.name for p in out.glob("*.mcap")) == [f"{SETTING}-s1000.mcap", f"{SETTING}-s1001.mcap"]
    assert all(is_complete(p) for p in out.glob("*.mcap"))


def test_hidden_folders_in_a_generate_out_leave_dvc_up_to_date(calibrated_repo):
    stage = "generate-paper@bayes-distinct"
    run_dvc(calibrated_repo, "repro", stage)  # with the stages it depends on (the fine-tune's, tiny)
    out = calibrated_repo / "episodes" / "paper-bayes-distinct"
    for hidden in (".superseded/2026-01-01T00-00-00Z", ".partial"):
        (out / hidden).mkdir(parents=True, exist_ok=True)
        shutil.copy2(next(out.glob("*.mcap")), out / hidden / "moved.mcap")
    try:
        assert "up to date" in run_dvc(calibrated_repo, "status", stage).stdout
        again = run_dvc(calibrated_repo, "repro", "--single-item", stage)
        assert "didn't change, skipping" in again.stdout and (out / ".superseded").is_dir()
    finally:
        for hidden in (".superseded", ".partial"):
            shutil.rmtree(out / hidden)


# 2. the response cache and the recorded server -------------------------------------------------


def test_another_server_behind_the_same_model_name_is_asked_and_recorded(calibrated_repo, tmp_path):
    changed = params_file(calibrated_repo, tmp_path, {"agent": {"cache_dir": str(tmp_path / "llm-cache")}})
    seen = {}  # server name → (requests it got, its URL, the recorded server, the recorded answers)
    for name in ("first", "second"):  # the same model name, one shared response cache
        with scripted_server() as (url, script):
            script.default = (200, completion_reply(f"the {name} server has no idea"), 0.0)
            out = tmp_path / name
            args = ["--params", str(changed), "generate", *OPENAI, "--episodes", "1", "--out", str(out)]
            done = matcha(calibrated_repo, *args, env=tool_environment() | {"OPENAI_BASE_URL": url})
            assert done.returncode == 0, done.stderr
            record = read_episode(next(out.glob("*.mcap")))
            answers = {call["response"] for call in record.llm_calls}
            seen[name] = (len(script.requests), url, record.metadata["episode"].get("llm_server"), answers)
    assert seen["second"][0] > 0, "the second server was never asked"
    for name, (requests, url, recorded_server, answers) in seen.items():
        assert requests > 0 and answers == {f"the {name} server has no idea"}
        assert recorded_server == url  # the server used (OPENAI_BASE_URL), not params.yaml's base_url


# 3. a dead server stops the setting ---------------------------------------------------------------


def test_a_dead_server_stops_the_setting_and_the_resume_runs_the_rest(calibrated_repo, tmp_path):
    updates = {
        "agent": {"cache_dir": str(tmp_path / "llm-cache"), "openai": {"retries": 1, "backoff_s": 0.01}},
        "generate": {"stop_after_failures": 2},
    }
    changed = params_file(calibrated_repo, tmp_path, updates)
    out = tmp_path / "openai"
    args = ["--params", str(changed), "generate", *OPENAI, "--episodes", "5", "--out", str(out)]
    dead = tool_environment() | {"OPENAI_BASE_URL": f"http://127.0.0.1:{free_port()}/v1"}
    stopped = matcha(calibrated_repo, *args, env=dead)
    assert stopped.returncode == 1
    assert "stopped after 2 episode(s) in a row found the LLM server down" in stopped.stderr
    assert "3 episode(s) not run" in stopped.stderr
    assert len(list(out.glob("*.mcap"))) == 2 and not any(is_complete(p) for p in out.glob("*.mcap"))

    with scripted_server() as (url, script):
        script.default = (200, completion_reply("no idea"), 0.0)
        resumed = matcha(calibrated_repo, *args, env=tool_environment() | {"OPENAI_BASE_URL": url})
    assert resumed.returncode == 0, resumed.stderr
    assert "0 already complete, running 5" in resumed.stderr
    assert len(list(out.glob("*.mcap"))) == 5 and all(is_complete(p) for p in out.glob("*.mcap"))


def test_stop_after_failures_is_validated(calibrated_repo, tmp_path):
    bad = params_file(calibrated_repo, tmp_path, {"generate": {"stop_after_failures": 0}})
    with pytest.raises(ParamsError, match=r"generate\.stop_after_failures must be at least 1"):
        load_params(bad)


# 8. a killed run's scratch recording --------------------------------------------------------------


def test_a_killed_runs_partial_recording_is_kept_beside_the_output_and_cleaned_next_time(
    calibrated_repo, tmp_path
):
    out = tmp_path / SETTING
    command = ["matcha", "generate", *PLANNER, "--episodes", "6", "--out", str(out)]
    process = subprocess.Popen(
        command, cwd=calibrated_repo, env=tool_environment(), stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip
    deadline = time.monotonic() + 180
    while not list((out / ".partial").glob("*.mcap")) and time.monotonic() < deadline:
        assert process.poll() is None, "generate ended before it was killed"
        time.sleep(0.005)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    assert list((out / ".partial").glob("*.mcap")), "the scratch recording lies beside the output"
    assert not list(Path(tempfile.gettempdir()).glob(f"matcha-worker-{process.pid}-*"))  # none in /tmp

    done = matcha(calibrated_repo, *command[1:])
    assert done.returncode == 0, done.stderr
    assert not (out / ".partial").exists() and len(list(out.glob("*.mcap"))) == 6


# 11. provenance does not depend on the executor ---------------------------------------------------


def test_ray_and_local_workers_record_the_drivers_code_version(calibrated_repo, tmp_path):
    versions = {}
    for executor in ("local", "ray"):
        out = tmp_path / executor
        args = ["generate", *PLANNER, "--episodes", "1", "--executor", executor, "--out", str(out)]
        done = matcha(calibrated_repo, *args)
        assert done.returncode == 0, done.stderr
        versions[executor] = episode_meta(next(out.glob("*.mcap")))["code_version"]
    assert versions["local"] == versions["ray"]
    assert versions["local"].split("+g")[0] == code_version().split("+g")[0] and "+g" in versions["local"]


# ---- two runs into one folder -----------------------------------------------------
def start_generate(repo: Path, *args: str, env: dict | None = None) -> subprocess.Popen:
    return subprocess.Popen(
        ["matcha", "generate", *args], cwd=repo, env=env or tool_environment(), stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE, text=True, start_new_session=True,
    )  # fmt: skip


def test_two_generate_runs_into_one_folder_never_corrupt_a_recording(calibrated_repo, tmp_path):
    out = tmp_path / SETTING
    runs = [start_generate(calibrated_repo, *PLANNER, "--episodes", "8", "--out", str(out)) for _ in range(2)]
    errors = [run.communicate(timeout=600)[1] for run in runs]
    recordings = sorted(out.glob("*.mcap"))
    broken = [p.name for p in recordings if not (reads_through(p) and is_complete(p))]
    assert len(recordings) == 8 and not broken, f"damaged: {broken}"
    assert sorted(run.returncode for run in runs) == [0, 2], errors
    winner, loser = sorted(range(2), key=lambda i: runs[i].returncode)
    message = errors[loser]
    assert f"{out} is being written by another `matcha generate`" in message, message
    assert f"pid {runs[winner].pid} on {socket.gethostname()}, started 20" in message
    assert "nothing was changed" in message


def test_a_lock_whose_holder_is_no_longer_running_is_taken_over(calibrated_repo, recorded, tmp_path):
    out = copy_of(recorded, tmp_path / SETTING)
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    holder = {"pid": gone.pid, "host": socket.gethostname(), "started": "2026-01-01T00:00:00Z"}
    (out / ".generate.lock").write_text(json.dumps(holder))  # what a killed run leaves
    done = matcha(calibrated_repo, "generate", *PLANNER, "--episodes", "3", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert f"took over the lock of pid {gone.pid} on {socket.gethostname()}" in done.stderr
    assert "no longer running" in done.stderr
    assert not (out / ".generate.lock").exists()


def test_a_damaged_recording_of_ours_is_not_counted_complete(calibrated_repo, recorded, tmp_path):
    out = copy_of(recorded, tmp_path / SETTING)
    damaged = out / f"{SETTING}-s1001.mcap"
    flip_bit(damaged, largest_chunk_middle(damaged))  # camera frames: the metadata still reads
    assert not reads_through(damaged)
    done = matcha(calibrated_repo, "generate", *PLANNER, "--episodes", "3", "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert "2 already complete, running 1" in done.stderr
    assert all(reads_through(p) and is_complete(p) for p in out.glob("*.mcap"))


# ---- a server that trickles its answer ----------------------------------------
def test_a_server_that_trickles_its_answer_stops_the_setting(calibrated_repo, tmp_path):
    updates = {
        "agent": {"cache_dir": str(tmp_path / "llm-cache"), "openai": {"timeout_s": 1.0, "retries": 0}},
        "generate": {"stop_after_failures": 2},
    }
    changed = params_file(calibrated_repo, tmp_path, updates)
    out = tmp_path / "openai"
    with trickling_server("headers", interval_s=0.3) as url:  # a byte well within every read timeout
        command = [
            "matcha",
            "--params",
            str(changed),
            "generate",
            *OPENAI,
            "--episodes",
            "4",
            "--out",
            str(out),
        ]
        done = subprocess.run(
            command, cwd=calibrated_repo, env=tool_environment() | {"OPENAI_BASE_URL": url},
            capture_output=True, text=True, timeout=240,
        )  # fmt: skip
    assert done.returncode == 1, done.stderr
    assert "stopped after 2 episode(s) in a row found the LLM server down" in done.stderr
    assert "no complete answer within 1 s" in done.stderr


# ---- a server's error body printed by generate -------------------------------
def test_generate_prints_a_servers_error_body_with_control_characters_visible(calibrated_repo, tmp_path):
    changed = params_file(calibrated_repo, tmp_path, {"agent": {"cache_dir": str(tmp_path / "llm-cache")}})
    out = tmp_path / "openai"
    with scripted_server() as (url, script):
        script.default = (400, b'{"error": "\x1b[2J\x1b]0;owned\x07 unknown model"}', 0.0)
        args = ["--params", str(changed), "generate", *OPENAI, "--episodes", "1", "--out", str(out)]
        done = matcha(calibrated_repo, *args, env=tool_environment() | {"OPENAI_BASE_URL": url})
    assert done.returncode == 1
    assert "\x1b" not in done.stderr and "\x07" not in done.stderr
    assert "\\x1b[2J\\x1b]0;owned\\x07 unknown model" in done.stderr


# ---- kill -9 of the driver ------------------------------------------------------
def children(pid: int) -> list[int]:
    """The live processes whose parent is `pid`."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            found.append(int(stat.parent.name))
    return found


def running(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def test_killing_the_driver_ends_its_workers(calibrated_repo, tmp_path):
    out = tmp_path / SETTING
    args = ["--agent", "bayes", "--sound-mode", "indistinct", "--workers", "2", "--episodes", "30"]
    driver = start_generate(calibrated_repo, *args, "--out", str(out))
    workers: list[int] = []
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            assert driver.poll() is None, "generate ended before it was killed"
            workers = children(driver.pid)
            if len(workers) >= 2 and list((out / ".partial").glob("*.mcap")):
                break  # the workers are recording episodes
            time.sleep(0.05)
        os.kill(driver.pid, signal.SIGKILL)
        driver.wait()
        deadline = time.monotonic() + 10
        while any(map(running, workers)) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not [pid for pid in workers if running(pid)], "workers outlived their driver"
    finally:
        for pid in workers:
            if running(pid):
                os.kill(pid, signal.SIGKILL)

"""Throw-away copies of the repository to run DVC and `matcha` in (the pipeline benchmark and the
end-to-end tests of the stages).

    repo = copy_repo(tmp_path, params={"audio": shared_sources(), "train": {"epochs": 2}})
    run_dvc(repo, "repro", "train")

The copy holds the files git knows about (tracked, plus untracked ones that are not ignored), so it
sees the working tree as it is, without outputs, caches or the virtual environment.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import yaml

REPO_ROOT = Path(__file__).resolve().parent.parent
VENV_BIN = Path(sys.executable).parent


def repository_files(root: Path = REPO_ROOT) -> list[str]:
    """Paths (relative to `root`) of tracked files and of untracked files that git does not ignore."""
    listed = subprocess.run(
        ["git", "ls-files", "--cached", "--others", "--exclude-standard", "-z"],
        cwd=root,
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return [name for name in listed.split("\0") if name and (root / name).is_file()]


def shared_sources() -> dict[str, str]:
    """`audio.source` and `audio.test_source` of the checkout's params.yaml as absolute paths, for a
    copy made elsewhere (the folders lie beside the checkout)."""
    audio = yaml.safe_load((REPO_ROOT / "params.yaml").read_text(encoding="utf-8"))["audio"]
    return {key: str((REPO_ROOT / audio[key]).resolve()) for key in ("source", "test_source")}


def merge(base: dict[str, Any], updates: dict[str, Any]) -> dict[str, Any]:
    """`base` with `updates` merged in, section by section."""
    merged = dict(base)
    for key, value in updates.items():
        merged[key] = merge(merged.get(key, {}), value) if isinstance(value, dict) else value
    return merged


def copy_repo(tmp_path: Path, params: dict[str, Any] | None = None) -> Path:
    """A copy of the working tree in `tmp_path/repo`, a git + DVC repository of its own.

    `params` are merged into the copy's params.yaml (e.g. tiny epochs, an absolute audio.source).
    """
    repo = tmp_path / "repo"
    for name in repository_files():
        target = repo / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO_ROOT / name, target)
    subprocess.run(["git", "init", "-q"], cwd=repo, check=True)
    if not (repo / ".dvc" / "config").is_file():
        run_dvc(repo, "init", "-q")
    if params:
        params_file = repo / "params.yaml"
        merged = merge(yaml.safe_load(params_file.read_text()), params)
        params_file.write_text(yaml.safe_dump(merged, sort_keys=False))
    return repo


def tool_environment() -> dict[str, str]:
    """The environment for commands in the copy: the virtual environment's tools first on PATH."""
    env = dict(os.environ)
    env["PATH"] = f"{VENV_BIN}{os.pathsep}{env.get('PATH', '')}"
    return env


def run_dvc(repo: Path, *args: str, timeout: float = 600) -> subprocess.CompletedProcess[str]:
    """Run `dvc <args>` in `repo`; a failure raises AssertionError with DVC's output."""
    dvc = shutil.which("dvc", path=tool_environment()["PATH"]) or "dvc"
    completed = subprocess.run(
        [dvc, *args], cwd=repo, env=tool_environment(), capture_output=True, text=True, timeout=timeout
    )
    if completed.returncode != 0:
        raise AssertionError(
            f"dvc {' '.join(args)} failed ({completed.returncode}) in {repo}:\n"
            f"{completed.stdout}\n{completed.stderr}"
        )
    return completed


def matcha(repo: Path, *args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """Run `matcha <args>` in the repository copy."""
    return subprocess.run(
        ["matcha", *args],
        cwd=repo,
        env=env or tool_environment(),
        capture_output=True,
        text=True,
        timeout=600,
    )

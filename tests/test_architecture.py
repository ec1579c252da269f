"""The layer contracts of pyproject.toml hold: imports point one way and no package has cycles."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent


def test_import_contracts_are_kept() -> None:
    lint = shutil.which("lint-imports")
    assert lint, "lint-imports (import-linter) is not installed"
    completed = subprocess.run(
        [lint, "--no-cache"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=120
    )
    assert completed.returncode == 0, completed.stdout[-3000:]
    assert "0 broken" in completed.stdout


def test_no_test_double_lives_in_the_package() -> None:
    package = REPO_ROOT / "pipeline"
    assert not [p for p in package.rglob("*.py") if p.stem in {"synthetic", "fake", "fakes", "mock"}]

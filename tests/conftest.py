"""Shared test fixtures."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

REPO_ROOT = Path(__file__).resolve().parent.parent
SHARED_CLIPS = (REPO_ROOT / ".." / "shared" / "data" / "ycb_impact_sounds").resolve()


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def shared_clips() -> Path:
    """The real YCB impact clips beside the checkout (../shared/data/ycb_impact_sounds)."""
    if not SHARED_CLIPS.is_dir():
        pytest.fail(f"real clips not found at {SHARED_CLIPS}")
    return SHARED_CLIPS

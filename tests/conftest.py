"""Shared test fixtures."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers_episodes import use_models_of

import pipeline.world.gl  # noqa: F401  (MUJOCO_GL=egl, and triton before any GL context: see there)
from benchmarks.workspace import copy_repo, run_dvc, shared_sources

REPO_ROOT = Path(__file__).resolve().parent.parent
SHARED_CLIPS, SHARED_TEST_CLIPS = (Path(folder) for folder in shared_sources().values())

# Small but real: enough training and calibration for planners to behave as they do at full size.
SMALL_PIPELINE = {
    "augment": {"copies": 2},
    "train": {"epochs": 12, "cv": {"folds": 2, "repeats": 1}},
    "shift": {"versions": 1},
    "calibrate": {"objects_per_material": 6, "sentence_draws": 2},
    "generate": {
        "agents": {"paper": ["bayes", "sound_rule"], "extended": [], "paraphrased": []},
        "sound_modes": ["distinct"],
        "episodes": 2,
        "workers": 1,
    },
    # the fine-tuned agent's stages run too (generate depends on models/agent): a few steps on 4
    # episodes, 2 under each protocol
    "finetune": {
        "demo_objects": [2],
        "demo_weight_modes": ["numeric"],
        "demo_episodes": 2,
        "lora_rank": 4,
        "lora_layers": 2,
        "batch_size": 2,
    },
}


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


@pytest.fixture(scope="session")
def shared_clips() -> Path:
    """The real YCB impact clips beside the checkout (the default `audio.source` of params.yaml)."""
    if not SHARED_CLIPS.is_dir():
        pytest.fail(f"real clips not found at {SHARED_CLIPS}")
    return SHARED_CLIPS


@pytest.fixture(scope="session")
def shared_test_clips() -> Path:
    """The release's 15 test clips beside the checkout (the default `audio.test_source`)."""
    if not SHARED_TEST_CLIPS.is_dir():
        pytest.fail(f"real test clips not found at {SHARED_TEST_CLIPS}")
    return SHARED_TEST_CLIPS


@pytest.fixture(scope="session")
def calibrated_repo(
    tmp_path_factory: pytest.TempPathFactory, shared_clips: Path, shared_test_clips: Path
) -> Path:
    """A copy of the repository where `dvc repro calibrate` ran on SMALL_PIPELINE parameters:
    the dataset (the release split: the 15 test clips), a trained sound model, its test score and
    the perception calibration, made from the real clips."""
    repo = copy_repo(
        tmp_path_factory.mktemp("pipeline"), params={"audio": shared_sources(), **SMALL_PIPELINE}
    )
    run_dvc(repo, "repro", "calibrate")
    return repo


@pytest.fixture(scope="session")
def episode_models(calibrated_repo: Path) -> Path:
    """Real episodes of `helpers_episodes` run with the calibrated copy's models."""
    use_models_of(calibrated_repo)
    return calibrated_repo

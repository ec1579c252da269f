"""The sound model is read at the first clip it must name, once, and a missing file fails at once."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pipeline.perception.lazy_classifier import ClassifierOnFirstUse
from training.prediction import SoundPrediction


class CountingClassifier:
    """A classifier double that names every clip glass."""

    sample_rate = 16000

    def predict(self, audio: np.ndarray, clip_id: str | None = None) -> SoundPrediction:
        return SoundPrediction("glass", {"glass": 1.0})


def test_the_model_is_loaded_at_the_first_prediction_only(tmp_path: Path) -> None:
    path = tmp_path / "sound.pt"
    path.write_bytes(b"a checkpoint")
    loads: list[CountingClassifier] = []

    def load() -> CountingClassifier:
        loads.append(CountingClassifier())
        return loads[-1]

    classifier = ClassifierOnFirstUse(path, load, 16000)
    assert loads == [] and classifier.sample_rate == 16000
    assert classifier.predict(np.zeros(10)).material == "glass"
    assert classifier.predict(np.zeros(10), "clip-1").material == "glass"
    assert len(loads) == 1


def test_a_missing_model_fails_when_the_perception_models_are_built(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match=r"sound model .*missing\.pt not found"):
        ClassifierOnFirstUse(tmp_path / "missing.pt", CountingClassifier, 16000)


def test_the_perception_models_load_without_torch(calibrated_repo: Path) -> None:
    """A worker that never knocks never imports torch (a fresh interpreter, as a spawned worker);
    one that does gets the worker's one torch thread."""
    code = (
        "import sys; from pathlib import Path; from pipeline.types import ClipPool; "
        "from pipeline.episodes.job import limit_torch_threads; "
        "from pipeline.perception.perceiver import PerceptionModels; "
        "limit_torch_threads(1); "
        f"PerceptionModels.load(Path({str(calibrated_repo)!r}), ClipPool.EVALUATION); "
        "print('torch' in sys.modules); import torch; print(torch.get_num_threads())"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["False", "1"]

"""A sound model read from its file at the first clip it must name.

Most episodes never knock (the planners and the fine-tuned agent weigh and touch), so most worker
processes never need torch: loading the model on first use spares each of them the import.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Protocol

import numpy as np

from training.prediction import SoundPrediction


class ClipClassifier(Protocol):
    """A sound model that names the material of a recorded clip (`clip_id`: which recording it is)."""

    sample_rate: int

    def predict(self, audio: np.ndarray, clip_id: str | None = None) -> SoundPrediction: ...


class ClassifierOnFirstUse:
    """Stands for the classifier `load()` returns, calling it at the first prediction only."""

    def __init__(self, path: Path, load: Callable[[], ClipClassifier], sample_rate: int) -> None:
        if not Path(path).is_file():
            raise FileNotFoundError(f"sound model {path} not found (run `matcha train` or `dvc repro train`)")
        self.path = Path(path)
        self.sample_rate = sample_rate
        self._load = load
        self._loaded: ClipClassifier | None = None

    def predict(self, audio: np.ndarray, clip_id: str | None = None) -> SoundPrediction:
        """The loaded classifier's prediction for `audio`."""
        if self._loaded is None:
            self._loaded = self._load()
        return self._loaded.predict(audio, clip_id)

"""Using a trained sound classifier: one clip in, a material (or "no clear impact") and probabilities out."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pipeline.audio.reader import impact_level_db
from training.checkpoint import check_expectations, load_checkpoint
from training.features import FeatureConfig, fit_window
from training.model import SoundCNN, SoundEnsemble

NO_CLEAR_IMPACT = "no clear impact"  # the classifier's answer for a clip below its silence gate


@dataclass(frozen=True)
class SoundPrediction:
    material: str | None  # None means "no clear impact"
    probabilities: dict[str, float]  # every class and NO_CLEAR_IMPACT


class SoundClassifier:
    """A trained ensemble with its feature settings and its silence gate.

    A clip whose loudest 10 ms is below `gate_db` (dBFS) is "no clear impact" without consulting the
    network; the gate is calibrated at training time (quietest train clip minus `train.gate_margin_db`).
    """

    def __init__(self, model: SoundEnsemble, classes: list[str], features: FeatureConfig, gate_db: float):
        self.model = model.eval()
        self.classes = list(classes)
        self.features = features
        self.gate_db = float(gate_db)
        self.sample_rate = features.sample_rate
        self.clip_seconds = features.clip_seconds

    @classmethod
    def load(cls, path: str | Path, expect: dict[str, Any] | None = None) -> SoundClassifier:
        """Load `path`; with `expect`, refuse a checkpoint whose fields differ (ValueError naming them)."""
        content = load_checkpoint(Path(path))
        if expect:
            check_expectations(Path(path), content, expect)
        features = FeatureConfig(**content["features"])
        members = []
        for state in content["members"]:
            member = SoundCNN(len(content["classes"]), **content["architecture"])
            member.load_state_dict(state)
            members.append(member)
        return cls(SoundEnsemble(features, members), content["classes"], features, content["gate_db"])

    def is_silent(self, audio: np.ndarray) -> bool:
        """True when the clip holds no impact louder than the gate."""
        return impact_level_db(audio, self.sample_rate) < self.gate_db

    def class_probabilities(self, clips: list[np.ndarray]) -> np.ndarray:
        """The ensemble's mean softmax outputs (N, classes) for clips at `sample_rate` (no gate)."""
        windows = np.stack([fit_window(np.asarray(clip, dtype=np.float32), self.features) for clip in clips])
        with torch.inference_mode():
            return self.model(torch.from_numpy(windows)).numpy()

    def predict_many(self, clips: list[np.ndarray]) -> list[SoundPrediction]:
        """Predictions for several clips in one batch."""
        for clip in clips:
            if np.ndim(clip) != 1 or np.size(clip) == 0:
                raise ValueError(f"expected non-empty mono audio (1-D array), got shape {np.shape(clip)}")
        audible = [index for index, clip in enumerate(clips) if not self.is_silent(np.asarray(clip))]
        probabilities = self.class_probabilities([clips[i] for i in audible]) if audible else np.empty((0, 0))
        predictions = [self.silent_prediction() for _ in clips]
        for row, index in enumerate(audible):
            by_class = {name: float(p) for name, p in zip(self.classes, probabilities[row], strict=True)}
            by_class[NO_CLEAR_IMPACT] = 0.0
            predictions[index] = SoundPrediction(
                material=max(self.classes, key=by_class.get), probabilities=by_class
            )
        return predictions

    def predict(self, audio: np.ndarray) -> SoundPrediction:
        """The material heard in one mono float32 clip at `sample_rate`."""
        return self.predict_many([audio])[0]

    def silent_prediction(self) -> SoundPrediction:
        probabilities = dict.fromkeys(self.classes, 0.0)
        probabilities[NO_CLEAR_IMPACT] = 1.0
        return SoundPrediction(material=None, probabilities=probabilities)

"""Using a trained sound classifier: one clip in, a material (or "no clear impact") and probabilities out."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from pipeline.audio.reader import impact_level_db
from training.checkpoint import FOLDS_FORMAT, check_expectations, load_checkpoint
from training.features import FeatureConfig, fit_window
from training.model import SoundCNN, SoundEnsemble
from training.prediction import NO_CLEAR_IMPACT, SoundPrediction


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
        return cls.from_state(content, content)

    @classmethod
    def from_state(cls, content: dict[str, Any], state: dict[str, Any]) -> SoundClassifier:
        """The ensemble of `state` ("members", "gate_db") with the classes, features and architecture
        of the checkpoint `content` it belongs to."""
        features = FeatureConfig(**content["features"])
        members = []
        for weights in state["members"]:
            member = SoundCNN(len(content["classes"]), **content["architecture"])
            member.load_state_dict(weights)
            members.append(member)
        return cls(SoundEnsemble(features, members), content["classes"], features, state["gate_db"])

    def state(self) -> dict[str, Any]:
        """What `from_state` needs besides the checkpoint's shared fields: member weights and gate."""
        return {"members": [member.state_dict() for member in self.model.members], "gate_db": self.gate_db}

    def is_silent(self, audio: np.ndarray) -> bool:
        """True when the clip holds no impact louder than the gate."""
        return impact_level_db(audio, self.sample_rate) < self.gate_db

    def class_probabilities(self, clips: list[np.ndarray]) -> np.ndarray:
        """The ensemble's mean softmax outputs (N, classes) for clips at `sample_rate` (no gate)."""
        windows = np.stack([fit_window(np.asarray(clip, dtype=np.float32), self.features) for clip in clips])
        with torch.inference_mode():
            return self.model(torch.from_numpy(windows)).numpy()

    def predict_many(
        self, clips: list[np.ndarray], clip_ids: list[str] | None = None
    ) -> list[SoundPrediction]:
        """Predictions for several clips in one batch (`clip_ids` is accepted and ignored, as by
        `OutOfFoldClassifier.predict_many`, so that either classifier can be passed)."""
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

    def predict(self, audio: np.ndarray, clip_id: str | None = None) -> SoundPrediction:
        """The material heard in one mono float32 clip at `sample_rate` (`clip_id` is ignored)."""
        return self.predict_many([audio])[0]

    def silent_prediction(self) -> SoundPrediction:
        probabilities = dict.fromkeys(self.classes, 0.0)
        probabilities[NO_CLEAR_IMPACT] = 1.0
        return SoundPrediction(material=None, probabilities=probabilities)


class OutOfFoldClassifier:
    """Cross-validation fold models over the non-test clips (`models/sound_folds.pt`).

    Each clip of the train and val splits was held out by exactly one fold, whose ensemble (trained
    like the final model on the other folds' clips and their copies) classifies it: the answers are
    those of a classifier that never heard the clip. Test clips were used by no fold and are refused.
    """

    def __init__(self, folds: list[SoundClassifier], fold_of: dict[str, int], path: Path):
        self.folds = folds
        self.fold_of = dict(fold_of)
        self.path = Path(path)
        self.clip_ids = frozenset(self.fold_of)
        self.classes = folds[0].classes
        self.sample_rate = folds[0].sample_rate
        self.clip_seconds = folds[0].clip_seconds

    @classmethod
    def load(cls, path: str | Path, expect: dict[str, Any] | None = None) -> OutOfFoldClassifier:
        """Load `path`; with `expect`, refuse a checkpoint whose fields differ (ValueError naming them)."""
        content = load_checkpoint(Path(path), FOLDS_FORMAT)
        if expect:
            check_expectations(Path(path), content, expect)
        folds = [SoundClassifier.from_state(content, state) for state in content["folds"]]
        return cls(folds, content["fold_of"], Path(path))

    def fold(self, clip_id: str | None) -> int:
        """The fold that held `clip_id` out; a clip no fold held out is a ValueError. A sound that is
        no recording (`None`: the thud of a material without recordings) was heard by no fold: the
        first answers."""
        if clip_id is None:
            return 0
        if clip_id not in self.fold_of:
            raise ValueError(
                f"{self.path} has no fold model that held out clip {clip_id!r}: it classifies only the "
                f"{len(self.fold_of)} train and val clips it was made from (a test clip, or a clip of "
                "another manifest, was never held out)"
            )
        return self.fold_of[clip_id]

    def predict_many(self, clips: list[np.ndarray], clip_ids: list[str | None]) -> list[SoundPrediction]:
        """Each clip classified by the fold model that held its clip id out, one batch per fold."""
        if len(clips) != len(clip_ids):
            raise ValueError(f"got {len(clips)} clips but {len(clip_ids)} clip ids")
        folds = [self.fold(clip_id) for clip_id in clip_ids]
        predictions: list[SoundPrediction | None] = [None] * len(clips)
        for fold in sorted(set(folds)):
            rows = [row for row, f in enumerate(folds) if f == fold]
            for row, prediction in zip(
                rows, self.folds[fold].predict_many([clips[r] for r in rows]), strict=True
            ):
                predictions[row] = prediction
        return [p for p in predictions if p is not None]

    def predict(self, audio: np.ndarray, clip_id: str | None) -> SoundPrediction:
        """The material heard in one clip, by the fold model that held `clip_id` out."""
        return self.predict_many([audio], [clip_id])[0]

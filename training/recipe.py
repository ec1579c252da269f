"""The training recipe applied to some of the clips: an ensemble fitted on them and their augmented
copies, with a silence gate calibrated on them. The final model, every cross-validation fold and
every out-of-fold model are made by this one function."""

from __future__ import annotations

import numpy as np

from pipeline.params import TrainParams
from training.data import ClipSet
from training.evaluation import calibrate_gate
from training.features import FeatureConfig
from training.fitting import Examples, fit_ensemble
from training.model import SoundEnsemble
from training.predict import SoundClassifier


def fit_classifier(
    data: ClipSet,
    rows: np.ndarray,
    classes: list[str],
    features: FeatureConfig,
    train: TrainParams,
    seeds: list[int],
    desc: str,
    monitor: Examples | None = None,
) -> tuple[SoundClassifier, list[dict[str, float]]]:
    """A classifier trained on the real clips at `rows` and their copies (one member per seed),
    and its per-epoch history (with `monitor`: also the loss and accuracy on it)."""
    networks, history = fit_ensemble(
        data.fit_examples(rows), len(classes), train, seeds, monitor=monitor, desc=desc
    )
    gate = calibrate_gate([data.clips[i] for i in rows], features.sample_rate, train.gate_margin_db)
    return SoundClassifier(SoundEnsemble(features, networks), classes, features, gate), history

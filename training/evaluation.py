"""Scores of a classifier on labelled clips: accuracy, macro-F1, per-class precision/recall, confusion."""

from __future__ import annotations

from typing import Any

import numpy as np

from pipeline.audio.reader import impact_level_db
from pipeline.stats import wilson_interval
from training.predict import SoundClassifier
from training.prediction import NO_CLEAR_IMPACT


def score(actual: list[str], predicted: list[str], classes: list[str]) -> dict[str, Any]:
    """Metrics of one set of predictions; "no clear impact" counts as wrong for every class."""
    labels = [*classes, NO_CLEAR_IMPACT] if NO_CLEAR_IMPACT in predicted else list(classes)
    index = {name: i for i, name in enumerate(labels)}
    confusion = np.zeros((len(labels), len(labels)), dtype=int)
    for truth, guess in zip(actual, predicted, strict=True):
        confusion[index[truth], index[guess]] += 1
    per_class: dict[str, dict[str, float]] = {}
    for name in classes:
        i = index[name]
        true_positive = confusion[i, i]
        precision = true_positive / confusion[:, i].sum() if confusion[:, i].sum() else 0.0
        recall = true_positive / confusion[i, :].sum() if confusion[i, :].sum() else 0.0
        f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
        per_class[name] = {
            "precision": float(precision),
            "recall": float(recall),
            "f1": float(f1),
            "support": int(confusion[i, :].sum()),
        }
    present = [name for name in classes if per_class[name]["support"]]
    return {
        "accuracy": float(np.trace(confusion) / max(1, len(actual))),
        "macro_f1": float(np.mean([per_class[name]["f1"] for name in present])) if present else 0.0,
        "n_clips": len(actual),
        "per_class": per_class,
        "confusion": {"labels": labels, "matrix": confusion.tolist()},
    }


def accuracy_interval(accuracy: float, n_clips: int) -> tuple[float, float]:
    """Wilson 95% interval of an accuracy measured on `n_clips` distinct clips.

    Repeating a cross-validation with other folds does not add clips, so the interval counts each
    clip once, whatever the number of repeats.
    """
    low, high = wilson_interval(accuracy * n_clips, n_clips)
    return min(low, accuracy), max(high, accuracy)  # rounding can put an end a hair past p = 0 or 1


def calibrate_gate(train_clips: list[np.ndarray], sample_rate: int, margin_db: float) -> float:
    """Silence gate in dBFS: the quietest real train clip's impact level minus `margin_db`."""
    return min(impact_level_db(clip, sample_rate) for clip in train_clips) - margin_db


def predicted_names(classifier: SoundClassifier, clips: list[np.ndarray]) -> list[str]:
    """What `matcha predict` answers for each clip, "no clear impact" included."""
    return [p.material or NO_CLEAR_IMPACT for p in classifier.predict_many(clips)]

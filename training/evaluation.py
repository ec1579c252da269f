"""Scores of a classifier on labelled clips: accuracy, macro-F1, per-class precision/recall, confusion."""

from __future__ import annotations

from typing import Any

import numpy as np

from training.predict import NO_CLEAR_IMPACT


def score(actual: list[str], predicted: list[str], classes: list[str]) -> dict[str, Any]:
    """Metrics of one split; a prediction of "no clear impact" counts as wrong for every class."""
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

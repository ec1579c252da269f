"""The headline figures of the sound classifier: repeated, stratified, grouped k-fold accuracy, on
the held-out clips as they are and under the session shifts of `training.shift`.

Every labelled clip is held out once per repeat; the model of each fold is trained exactly like the
final one (same epochs, augmentation, ensemble, gate) on the other folds' clips and their
augmented copies, and scored through the same gate and network as `matcha predict`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from pipeline.params import TrainParams
from training.data import ClipSet
from training.evaluation import accuracy_interval, predicted_names, score
from training.features import FeatureConfig
from training.fitting import member_seed
from training.folds import stratified_group_folds
from training.recipe import FitJob, Fitted, fit_classifiers
from training.shift import ShiftedClips


@dataclass(frozen=True)
class CrossValidation:
    """Held-out predictions of every repeat, in clip order, repeat after repeat."""

    folds: int
    repeats: int
    actual: list[str]
    predicted: list[str]
    fold_accuracy: list[float]  # repeat after repeat, fold by fold
    shifted: dict[str, list[float]] = field(default_factory=dict)  # condition -> share right, per prediction

    @property
    def n_clips(self) -> int:
        return len(self.actual) // self.repeats

    def repeat_accuracy(self) -> list[float]:
        pairs = np.array(self.actual) == np.array(self.predicted)
        return [float(chunk.mean()) for chunk in np.split(pairs, self.repeats)]

    def summary(self, classes: list[str]) -> dict[str, Any]:
        """Mean accuracy with its 95% interval, per-class recall and the pooled confusion matrix."""
        pooled = score(self.actual, self.predicted, classes)
        low, high = accuracy_interval(pooled["accuracy"], self.n_clips)
        return {
            "accuracy": pooled["accuracy"],
            "ci_low": low,
            "ci_high": high,
            "interval": "Wilson 95%, one count per clip",
            "folds": self.folds,
            "repeats": self.repeats,
            "n_clips": self.n_clips,
            "repeat_accuracy": self.repeat_accuracy(),
            "fold_accuracy": self.fold_accuracy,
            "per_class_recall": {name: pooled["per_class"][name]["recall"] for name in classes},
            "macro_f1": pooled["macro_f1"],
            "per_class": pooled["per_class"],
            "confusion": pooled["confusion"],
        }

    def shift_summary(self, classes: list[str]) -> dict[str, dict[str, Any]]:
        """Per shift condition: the mean share of shifted versions right, with its 95% interval (one
        count per clip), and the recall of each material."""
        actual = np.array(self.actual)
        summary = {}
        for condition, shares in self.shifted.items():
            right = np.array(shares)
            accuracy = float(right.mean())
            low, high = accuracy_interval(accuracy, self.n_clips)
            recall = {name: float(right[actual == name].mean()) for name in classes}
            summary[condition] = {
                "accuracy": accuracy,
                "ci_low": low,
                "ci_high": high,
                "per_class_recall": recall,
            }
        return summary


@dataclass(frozen=True)
class Fold:
    """One fold of one repeat: the rows it holds out."""

    repeat: int
    held: np.ndarray


def cross_validation_jobs(
    data: ClipSet, features: FeatureConfig, train: TrainParams, seed: int
) -> tuple[list[Fold], list[FitJob]]:
    """The folds of `train.cv.repeats` × `train.cv.folds` (fold seeds (seed, repeat), groups kept
    whole; a fold left empty by too few groups is skipped) and the training job of each."""
    materials, groups = list(data.manifest["material"]), list(data.manifest["group"])
    folds, jobs = [], []
    for repeat in range(train.cv.repeats):
        assignment = stratified_group_folds(materials, groups, train.cv.folds, [seed, repeat])
        for fold in range(train.cv.folds):
            held, kept = np.flatnonzero(assignment == fold), np.flatnonzero(assignment != fold)
            if held.size == 0:
                continue
            seeds = [member_seed(seed, repeat, fold, member) for member in range(train.ensemble)]
            folds.append(Fold(repeat, held))
            jobs.append(
                FitJob(data, features, train, kept, seeds, f"train: repeat {repeat + 1} fold {fold + 1}")
            )
    return folds, jobs


def score_folds(
    data: ClipSet,
    train: TrainParams,
    folds: list[Fold],
    fitted: list[Fitted],
    shifted: ShiftedClips | None = None,
) -> CrossValidation:
    """The held-out answers of the fold models (and, with `shifted`, their shares under each shift)."""
    materials = list(data.manifest["material"])
    n_clips, repeats = len(materials), train.cv.repeats
    answers = [""] * (n_clips * repeats)
    shares = {c: np.zeros(n_clips * repeats) for c in (shifted.versions if shifted else {})}
    fold_accuracy = []
    for fold, result in zip(folds, fitted, strict=True):
        guesses = predicted_names(result.classifier, [data.clips[i] for i in fold.held])
        offset = fold.repeat * n_clips
        for row, guess in zip(fold.held, guesses, strict=True):
            answers[offset + row] = guess
        fold_accuracy.append(float(np.mean(np.array(guesses) == np.array(data.materials(fold.held)))))
        if shifted is not None:
            for condition, right in shifted.accuracy(
                result.classifier, fold.held, data.materials(fold.held)
            ).items():
                shares[condition][offset + fold.held] = right
    return CrossValidation(
        train.cv.folds,
        repeats,
        materials * repeats,
        answers,
        fold_accuracy,
        {condition: values.tolist() for condition, values in shares.items()},
    )


def cross_validate(
    data: ClipSet,
    classes: list[str],
    features: FeatureConfig,
    train: TrainParams,
    seed: int,
    shifted: ShiftedClips | None = None,
) -> CrossValidation:
    """Train every fold model (in `train.workers` processes) and score the held-out clips."""
    folds, jobs = cross_validation_jobs(data, features, train, seed)
    fitted = fit_classifiers(jobs, classes, train.workers, "train: cross-validation folds")
    return score_folds(data, train, folds, fitted, shifted)

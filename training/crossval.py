"""The headline figure of the sound classifier: repeated, stratified, grouped k-fold accuracy.

Every labelled clip is held out once per repeat; the model of each fold is trained exactly like the
final one (same epochs, augmentation, ensemble, gate) on the other folds' clips and their
augmented copies, and scored through the same gate and network as `matcha predict`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from pipeline.params import TrainParams
from training.data import ClipSet
from training.evaluation import accuracy_interval, predicted_names, score
from training.features import FeatureConfig
from training.fitting import member_seed
from training.folds import stratified_group_folds
from training.recipe import fit_classifier


@dataclass(frozen=True)
class CrossValidation:
    """Held-out predictions of every repeat, in clip order, repeat after repeat."""

    folds: int
    repeats: int
    actual: list[str]
    predicted: list[str]
    fold_accuracy: list[float]  # repeat after repeat, fold by fold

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


def cross_validate(
    data: ClipSet, classes: list[str], features: FeatureConfig, train: TrainParams, seed: int
) -> CrossValidation:
    """`train.cv.repeats` × `train.cv.folds` trainings; fold seeds (seed, repeat), groups kept whole."""
    folds, repeats = train.cv.folds, train.cv.repeats
    materials, groups = list(data.manifest["material"]), list(data.manifest["group"])
    actual, predicted, fold_accuracy = [], [], []
    jobs = tqdm(total=folds * repeats, desc="train: cross-validation folds", unit="fold")
    for repeat in range(repeats):
        assignment = stratified_group_folds(materials, groups, folds, [seed, repeat])
        answers = [""] * len(materials)
        for fold in range(folds):
            held, kept = np.flatnonzero(assignment == fold), np.flatnonzero(assignment != fold)
            if held.size == 0:  # fewer groups than folds
                jobs.update()
                continue
            seeds = [member_seed(seed, repeat, fold, member) for member in range(train.ensemble)]
            classifier, _ = fit_classifier(
                data,
                kept,
                classes,
                features,
                train,
                seeds,
                desc=f"train: repeat {repeat + 1} fold {fold + 1}",
            )
            guesses = predicted_names(classifier, [data.clips[i] for i in held])
            for row, guess in zip(held, guesses, strict=True):
                answers[row] = guess
            fold_accuracy.append(float(np.mean(np.array(guesses) == np.array(data.materials(held)))))
            jobs.update()
        actual += materials
        predicted += answers
    jobs.close()
    return CrossValidation(folds, repeats, actual, predicted, fold_accuracy)

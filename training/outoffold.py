"""Out-of-fold models over the non-test clips (`models/sound_folds.pt`).

The perception calibration and the fine-tune's demonstrations must see the classifier as it
behaves on clips it never heard, and must never hear the test split (the evaluation's). So the
train and val clips are dealt into `train.cv.folds` stratified, grouped folds; each fold's
ensemble is trained exactly like the final model (same recipe, epochs, ensemble, gate) on the
other folds' clips and their augmented copies, and answers for the clips it held out.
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
from training.predict import SoundClassifier
from training.recipe import fit_classifier

OUT_OF_FOLD_KEY = 2**31 - 2  # seed key of the fold assignment and members (CV uses repeat, fold)


@dataclass(frozen=True)
class OutOfFold:
    """One fold model per fold, which clip each fold held out, and the held-out answers."""

    classifiers: list[SoundClassifier]
    fold_of: dict[str, int]  # clip id -> fold (every train and val clip, manifest order)
    trained_on: list[int]  # real clips each fold model was fitted on
    actual: list[str]
    predicted: list[str]

    def summary(self, classes: list[str]) -> dict[str, Any]:
        """Held-out accuracy over the train and val clips, with its Wilson 95% interval."""
        scored = score(self.actual, self.predicted, classes)
        low, high = accuracy_interval(scored["accuracy"], len(self.actual))
        return {
            "accuracy": scored["accuracy"],
            "ci_low": low,
            "ci_high": high,
            "folds": len(self.classifiers),
            "n_clips": len(self.actual),
            "per_class_recall": {name: scored["per_class"][name]["recall"] for name in classes},
        }


def train_out_of_fold(
    data: ClipSet, classes: list[str], features: FeatureConfig, train: TrainParams, seed: int
) -> OutOfFold:
    """`train.cv.folds` fold models over the train and val clips; the test clips are not used at all."""
    rows = np.flatnonzero(data.manifest["split"].to_numpy() != "test")
    chosen = data.manifest.iloc[rows]
    assignment = stratified_group_folds(
        list(chosen["material"]), list(chosen["group"]), train.cv.folds, [seed, OUT_OF_FOLD_KEY]
    )
    held_folds = [fold for fold in range(train.cv.folds) if (assignment == fold).any()]
    classifiers, trained_on = [], []
    answers = [""] * len(rows)
    for index, fold in enumerate(tqdm(held_folds, desc="train: out-of-fold models", unit="fold")):
        held, kept = np.flatnonzero(assignment == fold), np.flatnonzero(assignment != fold)
        seeds = [member_seed(seed, OUT_OF_FOLD_KEY, fold, member) for member in range(train.ensemble)]
        classifier, _ = fit_classifier(
            data, rows[kept], classes, features, train, seeds, desc=f"train: out-of-fold {index + 1}"
        )
        for position, guess in zip(
            held, predicted_names(classifier, [data.clips[rows[i]] for i in held]), strict=True
        ):
            answers[position] = guess
        classifiers.append(classifier)
        trained_on.append(int(kept.size))
    fold_index = {fold: index for index, fold in enumerate(held_folds)}
    fold_of = {clip_id: fold_index[f] for clip_id, f in zip(chosen["clip_id"], assignment, strict=True)}
    return OutOfFold(classifiers, fold_of, trained_on, list(chosen["material"]), answers)

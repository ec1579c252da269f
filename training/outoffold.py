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

from pipeline.params import TrainParams
from training.data import ClipSet
from training.evaluation import accuracy_interval, predicted_names, score
from training.features import FeatureConfig
from training.fitting import member_seed
from training.folds import stratified_group_folds
from training.predict import SoundClassifier
from training.recipe import FitJob, Fitted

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


@dataclass(frozen=True)
class OutOfFoldPlan:
    """Which train and val clips each fold holds out, and the training job of each fold."""

    rows: np.ndarray  # manifest rows of the train and val clips
    held: list[np.ndarray]  # per fold, positions in `rows` it holds out
    jobs: list[FitJob]


def out_of_fold_jobs(data: ClipSet, features: FeatureConfig, train: TrainParams, seed: int) -> OutOfFoldPlan:
    """`train.cv.folds` stratified, grouped folds over the train and val clips; the test clips are
    not used at all (a fold left empty by too few groups is skipped)."""
    rows = np.flatnonzero(data.manifest["split"].to_numpy() != "test")
    chosen = data.manifest.iloc[rows]
    assignment = stratified_group_folds(
        list(chosen["material"]), list(chosen["group"]), train.cv.folds, [seed, OUT_OF_FOLD_KEY]
    )
    held, jobs = [], []
    for fold in range(train.cv.folds):
        if not (assignment == fold).any():
            continue
        seeds = [member_seed(seed, OUT_OF_FOLD_KEY, fold, member) for member in range(train.ensemble)]
        held.append(np.flatnonzero(assignment == fold))
        jobs.append(
            FitJob(
                data, features, train, rows[assignment != fold], seeds, f"train: out-of-fold {len(jobs) + 1}"
            )
        )
    return OutOfFoldPlan(rows, held, jobs)


def collect_out_of_fold(data: ClipSet, plan: OutOfFoldPlan, fitted: list[Fitted]) -> OutOfFold:
    """The fold models, the fold of each clip and the held-out answers."""
    clip_ids = list(data.manifest["clip_id"].to_numpy()[plan.rows])
    answers, fold_of = [""] * len(plan.rows), {}
    for index, (held, result) in enumerate(zip(plan.held, fitted, strict=True)):
        for position, guess in zip(
            held, predicted_names(result.classifier, [data.clips[plan.rows[i]] for i in held]), strict=True
        ):
            answers[position] = guess
            fold_of[clip_ids[position]] = index
    return OutOfFold(
        [result.classifier for result in fitted],
        {clip_id: fold_of[clip_id] for clip_id in clip_ids},
        [int(job.rows.size) for job in plan.jobs],
        data.materials(plan.rows),
        answers,
    )

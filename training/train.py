"""Stage `train`: cross-validate the training recipe on the train and val clips, fit the out-of-fold
models over the same clips, then fit the final model on the train split (+ its augmented copies),
monitored on val.

The stage never reads a test clip: everything it chooses or reports comes from the train and val
clips, and the test split is scored by the stage `test-sound` alone (`training.final_evaluation`)."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
import torch

from pipeline.atomic import write_atomically
from pipeline.audio.manifest import MANIFEST_FILE, manifest_hash, read_manifest
from pipeline.params import Params, TrainParams, as_plain
from training.checkpoint import FOLDS_FORMAT, save_checkpoint
from training.crossval import CrossValidation, cross_validation_jobs, score_folds
from training.data import ClipSet, class_order, load_clip_set
from training.evaluation import predicted_names, score
from training.features import FeatureConfig
from training.fitting import member_seed
from training.outoffold import OutOfFold, collect_out_of_fold, out_of_fold_jobs
from training.plots import write_plots, write_shift_plots
from training.predict import SoundClassifier
from training.recipe import FitJob, Fitted, fit_classifiers
from training.shift import SESSION, ShiftedClips

FINAL_MODEL_KEY = 2**31 - 1  # seed key of the final model's members (fold models use repeat, fold)


@dataclass(frozen=True)
class TrainResult:
    """The final model and how it did on the val split."""

    classifier: SoundClassifier
    metrics: dict[str, Any]
    curves: pd.DataFrame


@dataclass(frozen=True)
class TrainingRun:
    """What the stage writes, plus wall-clock times (kept out of every cached file)."""

    final: TrainResult
    cross_validation: CrossValidation
    out_of_fold: OutOfFold
    metrics: dict[str, Any]
    seconds: dict[str, float]


def final_job(data: ClipSet, features: FeatureConfig, train: TrainParams, seed: int) -> FitJob:
    """The final model's job: the train split, watched on val."""
    seeds = [member_seed(seed, FINAL_MODEL_KEY, member) for member in range(train.ensemble)]
    return FitJob(
        data, features, train, data.rows("train"), seeds, "train: final model epochs", data.rows("val")
    )


def score_final(data: ClipSet, classes: list[str], fitted: Fitted) -> TrainResult:
    """The final model's score on val (watched only: nothing is chosen on it)."""
    classifier, train_rows, val_rows = fitted.classifier, data.rows("train"), data.rows("val")
    predicted = predicted_names(classifier, [data.clips[i] for i in val_rows])
    counts = pd.Series(data.materials(train_rows)).value_counts()
    metrics = {
        "val": score(data.materials(val_rows), predicted, classes),
        "train_clips": {name: int(counts.get(name, 0)) for name in classes},
        "train_examples": len(data.fit_examples(train_rows).labels),
        "gate_db": classifier.gate_db,
    }
    return TrainResult(classifier, metrics, pd.DataFrame(fitted.history))


def trained_on(manifest: pd.DataFrame) -> pd.DataFrame:
    """The clips the stage reads: the train and val splits (never a test clip)."""
    return manifest[manifest["split"] != "test"].reset_index(drop=True)


def train_classifier(
    manifest: pd.DataFrame,
    dataset_dir: Path,
    materials: list[str],
    sample_rate: int,
    train: TrainParams,
    seed: int,
    use_augmented: bool = True,
) -> TrainResult:
    """The final model alone (no cross-validation), from a manifest and its dataset folder."""
    manifest = trained_on(manifest)
    classes = class_order(manifest, materials)
    features = FeatureConfig.from_params(sample_rate, train)
    data = load_clip_set(manifest, dataset_dir, classes, features, use_augmented)
    (fitted,) = fit_classifiers([final_job(data, features, train, seed)], classes, 1, "train: final model")
    return score_final(data, classes, fitted)


def stage_metrics(
    cv: CrossValidation, out_of_fold: OutOfFold, final: TrainResult, params: Params, classes: list[str]
) -> dict[str, Any]:
    """`metrics/sound_train.json`: the cross-validated figure and its session-shift twin first, then
    the out-of-fold models' and the final model's val split (no test clip: `metrics/sound.json`)."""
    summary, shift = cv.summary(classes), cv.shift_summary(classes)
    return {
        "cv_accuracy": summary["accuracy"],
        "cv_ci_low": summary["ci_low"],
        "cv_ci_high": summary["ci_high"],
        "shift_accuracy": shift[SESSION]["accuracy"],
        "shift_ci_low": shift[SESSION]["ci_low"],
        "shift_ci_high": shift[SESSION]["ci_high"],
        "cv": summary,
        "shift": {"versions": params.shift.versions, "conditions": shift},
        "out_of_fold": out_of_fold.summary(classes),
        "val_accuracy": final.metrics["val"]["accuracy"],
        "epochs": params.train.epochs,
        "ensemble": params.train.ensemble,
        **final.metrics,
    }


def build_checkpoint(
    result: TrainResult, train: TrainParams, manifest: pd.DataFrame, metrics: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The checkpoint dictionary: member weights, classes, features, architecture, gate, provenance."""
    return {
        **result.classifier.state(),
        **shared_fields(result.classifier, train, manifest),
        "metrics": json.loads(json.dumps(metrics if metrics is not None else result.metrics)),
    }


def build_folds_checkpoint(
    out_of_fold: OutOfFold, train: TrainParams, manifest: pd.DataFrame
) -> dict[str, Any]:
    """The out-of-fold checkpoint: each fold's weights and gate, the fold of each clip, provenance."""
    return {
        "folds": [classifier.state() for classifier in out_of_fold.classifiers],
        "fold_of": out_of_fold.fold_of,
        "trained_on_clips": out_of_fold.trained_on,
        **shared_fields(out_of_fold.classifiers[0], train, manifest),
    }


def shared_fields(classifier: SoundClassifier, train: TrainParams, manifest: pd.DataFrame) -> dict[str, Any]:
    """What every checkpoint holds besides weights: classes, features, architecture, provenance."""
    return {
        "classes": classifier.classes,
        "features": classifier.features.as_dict(),
        "architecture": {"channels": list(train.channels), "dropout": train.dropout},
        "train_params": model_params(train),
        "manifest_hash": manifest_hash(manifest),
    }


def model_params(train: TrainParams) -> dict[str, Any]:
    """The `train` parameters a checkpoint records: all but `workers`, which changes no weight (a
    checkpoint's bytes do not depend on how many processes trained it)."""
    return {name: value for name, value in as_plain(train).items() if name != "workers"}


def run_training(
    dataset_dir: Path, model_path: Path, folds_path: Path, metrics_path: Path, plot_dir: Path, params: Params
) -> TrainingRun:
    """The whole stage: cross-validate, train the out-of-fold models and the final model, write both
    checkpoints, metrics and plots."""
    manifest = read_manifest(dataset_dir / MANIFEST_FILE)
    clips = trained_on(manifest)
    train = params.train
    torch.set_num_threads(train.threads)
    classes = class_order(clips, list(params.audio.materials))
    features = FeatureConfig.from_params(params.audio.sample_rate, train)
    started = time.perf_counter()
    data = load_clip_set(clips, dataset_dir, classes, features, use_augmented=True)
    shifted = ShiftedClips.of(
        data.clips,
        list(data.manifest["material"]),
        list(data.manifest["clip_id"]),
        features.sample_rate,
        params.shift,
        params.seed,
    )
    loaded = time.perf_counter()
    folds, cv_jobs = cross_validation_jobs(data, features, train, params.seed)
    plan = out_of_fold_jobs(data, features, train, params.seed)
    jobs = [*cv_jobs, *plan.jobs, final_job(data, features, train, params.seed)]
    fitted = fit_classifiers(jobs, classes, train.workers, "train: ensembles (CV folds, out-of-fold, final)")
    trained = time.perf_counter()
    cross_validation = score_folds(data, train, folds, fitted[: len(folds)], shifted)
    out_of_fold = collect_out_of_fold(data, plan, fitted[len(folds) : -1])
    final = score_final(data, classes, fitted[-1])
    metrics = stage_metrics(cross_validation, out_of_fold, final, params, classes)
    save_checkpoint(folds_path, build_folds_checkpoint(out_of_fold, train, manifest), FOLDS_FORMAT)
    save_checkpoint(model_path, build_checkpoint(final, train, manifest, metrics))
    write_atomically(metrics_path, json.dumps(metrics, indent=2) + "\n")
    write_plots(plot_dir, final.curves, cross_validation, metrics["cv"]["confusion"])
    write_shift_plots(plot_dir, metrics["cv"], metrics["shift"]["conditions"])
    seconds = {
        "load and shift": loaded - started,
        "training": trained - loaded,
        "scoring": time.perf_counter() - trained,
    }
    return TrainingRun(final, cross_validation, out_of_fold, metrics, seconds)

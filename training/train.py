"""Stage `train`: cross-validate the training recipe on every clip, fit the out-of-fold models over
the non-test clips, then fit the final model on the train split (+ its augmented copies), monitored
on val and scored on test."""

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
from training.crossval import CrossValidation, cross_validate
from training.data import ClipSet, class_order, load_clip_set
from training.evaluation import predicted_names, score
from training.features import FeatureConfig
from training.fitting import member_seed
from training.outoffold import OutOfFold, train_out_of_fold
from training.plots import write_plots
from training.predict import SoundClassifier
from training.recipe import fit_classifier

FINAL_MODEL_KEY = 2**31 - 1  # seed key of the final model's members (fold models use repeat, fold)


@dataclass(frozen=True)
class TrainResult:
    """The final model and how it did on the val and test splits."""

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


def train_final(
    data: ClipSet, classes: list[str], features: FeatureConfig, train: TrainParams, seed: int
) -> TrainResult:
    """Fit the ensemble on the train split, calibrate the gate, score val and test."""
    train_rows, val_rows, test_rows = data.rows("train"), data.rows("val"), data.rows("test")
    seeds = [member_seed(seed, FINAL_MODEL_KEY, member) for member in range(train.ensemble)]
    classifier, history = fit_classifier(
        data,
        train_rows,
        classes,
        features,
        train,
        seeds,
        desc="train: final model epochs",
        monitor=data.real.subset(val_rows),
    )
    scores = {
        name: score(data.materials(rows), predicted_names(classifier, [data.clips[i] for i in rows]), classes)
        for name, rows in (("val", val_rows), ("test", test_rows))
    }
    counts = pd.Series(data.materials(train_rows)).value_counts()
    metrics = {
        **scores,
        "train_clips": {name: int(counts.get(name, 0)) for name in classes},
        "train_examples": len(data.fit_examples(train_rows).labels),
        "gate_db": classifier.gate_db,
    }
    return TrainResult(classifier, metrics, pd.DataFrame(history))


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
    classes = class_order(manifest, materials)
    features = FeatureConfig.from_params(sample_rate, train)
    data = load_clip_set(manifest, dataset_dir, classes, features, use_augmented)
    return train_final(data, classes, features, train, seed)


def stage_metrics(
    cv: dict[str, Any], out_of_fold: dict[str, Any], final: TrainResult, train: TrainParams
) -> dict[str, Any]:
    """`metrics/sound.json`: the cross-validated headline first, then the out-of-fold models' and the
    final model's splits."""
    return {
        "cv_accuracy": cv["accuracy"],
        "cv_ci_low": cv["ci_low"],
        "cv_ci_high": cv["ci_high"],
        "cv": cv,
        "out_of_fold": out_of_fold,
        "val_accuracy": final.metrics["val"]["accuracy"],
        "test_accuracy": final.metrics["test"]["accuracy"],
        "epochs": train.epochs,
        "ensemble": train.ensemble,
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
        "train_params": as_plain(train),
        "manifest_hash": manifest_hash(manifest),
    }


def run_training(
    dataset_dir: Path, model_path: Path, folds_path: Path, metrics_path: Path, plot_dir: Path, params: Params
) -> TrainingRun:
    """The whole stage: cross-validate, train the out-of-fold models and the final model, write both
    checkpoints, metrics and plots."""
    manifest = read_manifest(dataset_dir / MANIFEST_FILE)
    train = params.train
    torch.set_num_threads(train.threads)
    classes = class_order(manifest, list(params.audio.materials))
    features = FeatureConfig.from_params(params.audio.sample_rate, train)
    started = time.perf_counter()
    data = load_clip_set(manifest, dataset_dir, classes, features, use_augmented=True)
    loaded = time.perf_counter()
    cross_validation = cross_validate(data, classes, features, train, params.seed)
    validated = time.perf_counter()
    out_of_fold = train_out_of_fold(data, classes, features, train, params.seed)
    folded = time.perf_counter()
    final = train_final(data, classes, features, train, params.seed)
    finished = time.perf_counter()
    metrics = stage_metrics(cross_validation.summary(classes), out_of_fold.summary(classes), final, train)
    save_checkpoint(folds_path, build_folds_checkpoint(out_of_fold, train, manifest), FOLDS_FORMAT)
    save_checkpoint(model_path, build_checkpoint(final, train, manifest, metrics))
    write_atomically(metrics_path, json.dumps(metrics, indent=2) + "\n")
    write_plots(plot_dir, final.curves, cross_validation, metrics["cv"]["confusion"])
    seconds = {
        "load": loaded - started,
        "cross_validation": validated - loaded,
        "out_of_fold": folded - validated,
        "final": finished - folded,
    }
    return TrainingRun(final, cross_validation, out_of_fold, metrics, seconds)

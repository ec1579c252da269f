"""Stage `train`: cross-validate the training recipe on every clip, then fit the final model on the
train split (+ its augmented copies), monitored on val and scored on test."""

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
from training.checkpoint import save_checkpoint
from training.crossval import CrossValidation, cross_validate
from training.data import ClipSet, class_order, load_clip_set
from training.evaluation import calibrate_gate, predicted_names, score
from training.features import FeatureConfig
from training.fitting import fit_ensemble, member_seed
from training.model import SoundEnsemble
from training.plots import write_plots
from training.predict import SoundClassifier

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
    metrics: dict[str, Any]
    seconds: dict[str, float]


def train_final(
    data: ClipSet, classes: list[str], features: FeatureConfig, train: TrainParams, seed: int
) -> TrainResult:
    """Fit the ensemble on the train split, calibrate the gate, score val and test."""
    train_rows, val_rows, test_rows = data.rows("train"), data.rows("val"), data.rows("test")
    fit = data.fit_examples(train_rows)
    seeds = [member_seed(seed, FINAL_MODEL_KEY, member) for member in range(train.ensemble)]
    networks, history = fit_ensemble(
        fit, len(classes), train, seeds, monitor=data.real.subset(val_rows), desc="train: final model epochs"
    )
    gate = calibrate_gate([data.clips[i] for i in train_rows], features.sample_rate, train.gate_margin_db)
    classifier = SoundClassifier(SoundEnsemble(features, networks), classes, features, gate)
    scores = {
        name: score(data.materials(rows), predicted_names(classifier, [data.clips[i] for i in rows]), classes)
        for name, rows in (("val", val_rows), ("test", test_rows))
    }
    counts = pd.Series(data.materials(train_rows)).value_counts()
    metrics = {
        **scores,
        "train_clips": {name: int(counts.get(name, 0)) for name in classes},
        "train_examples": len(fit.labels),
        "gate_db": gate,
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


def stage_metrics(cv: dict[str, Any], final: TrainResult, train: TrainParams) -> dict[str, Any]:
    """`metrics/sound.json`: the cross-validated headline first, then the final model's splits."""
    return {
        "cv_accuracy": cv["accuracy"],
        "cv_ci_low": cv["ci_low"],
        "cv_ci_high": cv["ci_high"],
        "cv": cv,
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
    classifier = result.classifier
    return {
        "members": [member.state_dict() for member in classifier.model.members],
        "classes": classifier.classes,
        "features": classifier.features.as_dict(),
        "architecture": {"channels": list(train.channels), "dropout": train.dropout},
        "gate_db": classifier.gate_db,
        "train_params": as_plain(train),
        "manifest_hash": manifest_hash(manifest),
        "metrics": json.loads(json.dumps(metrics if metrics is not None else result.metrics)),
    }


def run_training(
    dataset_dir: Path, model_path: Path, metrics_path: Path, plot_dir: Path, params: Params
) -> TrainingRun:
    """The whole stage: cross-validate, train the final model, write checkpoint, metrics and plots."""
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
    final = train_final(data, classes, features, train, params.seed)
    finished = time.perf_counter()
    metrics = stage_metrics(cross_validation.summary(classes), final, train)
    save_checkpoint(model_path, build_checkpoint(final, train, manifest, metrics))
    write_atomically(metrics_path, json.dumps(metrics, indent=2) + "\n")
    write_plots(plot_dir, final.curves, cross_validation, metrics["cv"]["confusion"])
    seconds = {
        "load": loaded - started,
        "cross_validation": validated - loaded,
        "final": finished - validated,
    }
    return TrainingRun(final, cross_validation, metrics, seconds)

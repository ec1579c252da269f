"""Benchmark of the sound part: stage wall times, cross-validated accuracy, predict latency, ablation.

    python -m benchmarks.sound                         # the params.yaml recipe, split seed from params
    python -m benchmarks.sound --split-seeds 1 2 3     # also the cross-validated figure for other seeds
    python -m benchmarks.sound --ablation --repeats 1  # what each training trick buys (CV only)
    python -m benchmarks.sound --latency models/sound.pt   # predict latency of a trained model only

Works in a temporary folder; nothing in the repository is touched. Prints one line per figure.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from pipeline.audio.augment import augment_dataset
from pipeline.audio.manifest import MANIFEST_FILE, load_decoded, read_manifest
from pipeline.audio.prepare import prepare_dataset
from pipeline.params import CrossValidation, Params, TrainParams, load_params
from pipeline.paths import DATASET_DIR
from training.crossval import cross_validate
from training.data import class_order, load_clip_set
from training.features import FeatureConfig
from training.predict import SoundClassifier
from training.train import run_training

# Cumulative steps of the ablation: each row switches on one more part of the params.yaml recipe.
ABLATION: list[tuple[str, dict[str, Any]]] = [
    ("plain CNN (no SpecAugment, no mixup, 1 network)", {"spec_augment": None, "mixup": None, "ensemble": 1}),
    ("+ SpecAugment masking", {"mixup": None, "ensemble": 1}),
    ("+ mixup", {"ensemble": 1}),
    ("+ ensemble (params.yaml: the recipe)", {}),
]


def timed(label: str, action: Callable[[], Any]) -> Any:
    started = time.perf_counter()
    value = action()
    print(f"{label}: {time.perf_counter() - started:.1f} s")
    return value


def predict_latency_ms(model_path: Path, clips: list[np.ndarray], repeats: int) -> tuple[float, float, float]:
    """Mean and 95th-percentile wall milliseconds of one `predict` call after the model is loaded, and
    the mean CPU milliseconds (what the call costs when other processes share the cores)."""
    classifier = SoundClassifier.load(model_path)
    for clip in clips[:3]:
        classifier.predict(clip)
    samples, cpu_started = [], time.process_time()
    for _ in range(repeats):
        for clip in clips:
            started = time.perf_counter()
            classifier.predict(clip)
            samples.append(1000 * (time.perf_counter() - started))
    cpu_ms = 1000 * (time.process_time() - cpu_started) / len(samples)
    return float(np.mean(samples)), float(np.percentile(samples, 95)), cpu_ms


def prepared(params: Params, split_seed: int, root: Path) -> tuple[Path, Any]:
    """Prepare and augment the clips with `split_seed` into `root`; returns the dataset and manifest."""
    dataset = root / f"dataset-{split_seed}"
    manifest = timed(
        "prepare time",
        lambda: (
            prepare_dataset(
                params.audio.source, dataset, params.audio, params.split, split_seed, False
            ).manifest
        ),
    )
    timed(
        "augment time",
        lambda: augment_dataset(manifest, dataset, params.augment, params.audio.sample_rate, split_seed),
    )
    return dataset, manifest


def run_once(params: Params, split_seed: int, root: Path, latency: bool) -> float:
    """The whole train stage with `split_seed`; returns the cross-validated accuracy."""
    params = dataclasses.replace(params, seed=split_seed)
    print(f"== split seed {split_seed}")
    dataset, _ = prepared(params, split_seed, root)
    model = root / f"sound-{split_seed}.pt"
    run = run_training(dataset, model, root / "folds.pt", root / "metrics.json", root / "plots", params)
    seconds = run.seconds
    print(
        f"train time (train.threads={params.train.threads}): {sum(seconds.values()):.1f} s "
        f"(load {seconds['load']:.1f}, cross-validation {seconds['cross_validation']:.1f}, "
        f"final {seconds['final']:.1f})"
    )
    cv = run.metrics["cv"]
    repeats = ", ".join(f"{a:.4f}" for a in cv["repeat_accuracy"])
    print(
        f"cross-validated accuracy: {cv['accuracy']:.4f} [{cv['ci_low']:.4f}, {cv['ci_high']:.4f}] "
        f"({cv['folds']}-fold x {cv['repeats']}, repeats {repeats})"
    )
    print("per-class recall: " + ", ".join(f"{k} {v:.3f}" for k, v in cv["per_class_recall"].items()))
    test = run.metrics["test"]
    print(f"final model test accuracy: {test['accuracy']:.4f} ({test['n_clips']} real test clips)")
    if latency:
        print_latency(model, dataset)
    return cv["accuracy"]


def print_latency(model: Path, dataset: Path) -> None:
    """Time `predict` on the test clips of `dataset`, one thread, one clip per call."""
    torch.set_num_threads(1)
    manifest = read_manifest(dataset / MANIFEST_FILE)
    test_clips = [load_decoded(dataset, c) for c in manifest.loc[manifest["split"] == "test", "clip_id"]]
    mean_ms, p95_ms, cpu_ms = predict_latency_ms(model, test_clips, repeats=20)
    print(
        f"predict: {mean_ms:.2f} ms/clip mean, {p95_ms:.2f} ms p95, {cpu_ms:.2f} ms CPU "
        "(after load, 1 clip per call, 1 thread)"
    )


def run_ablation(params: Params, root: Path) -> None:
    """The cross-validated accuracy of each step of ABLATION (no final model)."""
    torch.set_num_threads(params.train.threads)
    dataset, manifest = prepared(params, params.seed, root)
    classes = class_order(manifest, list(params.audio.materials))
    features = FeatureConfig.from_params(params.audio.sample_rate, params.train)
    data = load_clip_set(manifest, dataset, classes, features, use_augmented=True)
    rows = []
    for label, overrides in ABLATION:
        train: TrainParams = dataclasses.replace(params.train, **overrides)
        started = time.perf_counter()
        cv = cross_validate(data, classes, features, train, params.seed).summary(classes)
        rows.append((label, cv, time.perf_counter() - started))
    print("| step | CV accuracy [95% CI] | metal / glass / ceramic / plastic recall | CV time |")
    print("|---|---|---|---|")
    for label, cv, seconds in rows:
        recall = " / ".join(f"{100 * v:.1f}" for v in cv["per_class_recall"].values())
        print(
            f"| {label} | {100 * cv['accuracy']:.1f}% [{100 * cv['ci_low']:.1f}, {100 * cv['ci_high']:.1f}] "
            f"| {recall} | {seconds:.0f} s |"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument(
        "--split-seeds", type=int, nargs="*", default=[], help="extra split seeds to retrain on"
    )
    parser.add_argument("--ablation", action="store_true", help="only the ablation table (cross-validation)")
    parser.add_argument("--repeats", type=int, help="override train.cv.repeats (fewer: faster, coarser)")
    parser.add_argument(
        "--latency", type=Path, metavar="MODEL", help="only time predict with this checkpoint"
    )
    args = parser.parse_args()
    params = load_params(args.params)
    if args.latency:
        print_latency(args.latency, DATASET_DIR)
        return
    if args.repeats:
        cv = CrossValidation(folds=params.train.cv.folds, repeats=args.repeats)
        params = dataclasses.replace(params, train=dataclasses.replace(params.train, cv=cv))
    with tempfile.TemporaryDirectory(prefix="matcha-sound-bench-") as folder:
        if args.ablation:
            run_ablation(params, Path(folder))
            return
        accuracies = [run_once(params, params.seed, Path(folder), latency=True)]
        accuracies += [run_once(params, seed, Path(folder), latency=False) for seed in args.split_seeds]
    if len(accuracies) > 1:
        print(
            f"cross-validated accuracy over {len(accuracies)} split seeds: "
            f"mean {np.mean(accuracies):.4f}, min {min(accuracies):.4f}"
        )


if __name__ == "__main__":
    main()

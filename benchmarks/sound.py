"""Benchmark of the sound part: prepare/augment/train wall time, accuracy, predict latency.

    python -m benchmarks.sound                   # the params.yaml defaults, split seed from params
    python -m benchmarks.sound --split-seeds 1 2 3   # also retrain on other splits (unseen test clips)

Works in a temporary folder; nothing in the repository is touched. Prints one line per figure.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from pipeline.audio.augment import augment_dataset
from pipeline.audio.manifest import load_decoded
from pipeline.audio.prepare import prepare_dataset
from pipeline.params import load_params
from training.predict import SoundClassifier
from training.train import run_training


def timed(label: str, action):
    started = time.perf_counter()
    value = action()
    print(f"{label}: {time.perf_counter() - started:.1f} s")
    return value


def predict_latency_ms(model_path: Path, clips: list[np.ndarray], repeats: int) -> tuple[float, float]:
    """Mean and 95th-percentile milliseconds of one `predict` call after the model is loaded."""
    classifier = SoundClassifier.load(model_path)
    for clip in clips[:3]:
        classifier.predict(clip)
    samples = []
    for _ in range(repeats):
        for clip in clips:
            started = time.perf_counter()
            classifier.predict(clip)
            samples.append(1000 * (time.perf_counter() - started))
    return float(np.mean(samples)), float(np.percentile(samples, 95))


def run_once(params: dict, split_seed: int, root: Path, latency: bool) -> float:
    """Prepare, augment and train with `split_seed`; returns test accuracy."""
    params = {**params, "seed": split_seed}
    audio, dataset = params["audio"], root / f"dataset-{split_seed}"
    print(f"== split seed {split_seed}")
    manifest = timed(
        "prepare time",
        lambda: (
            prepare_dataset(
                Path(audio["source"]), dataset, audio, params["split"], split_seed, False
            ).manifest
        ),
    )
    timed(
        "augment time",
        lambda: augment_dataset(manifest, dataset, params["augment"], int(audio["sample_rate"]), split_seed),
    )
    model = root / f"sound-{split_seed}.pt"
    result = timed(
        f"train time (train.threads={params['train']['threads']})",
        lambda: run_training(dataset, model, root / "metrics.json", root / "plots", params),
    )
    metrics = result.metrics
    print(
        f"epochs run: {metrics['epochs_run']} (best {metrics['best_epoch']}), "
        f"examples {metrics['train_examples']}"
    )
    print(f"val accuracy: {metrics['val_accuracy']:.4f}")
    print(f"test accuracy: {metrics['test_accuracy']:.4f} ({metrics['test']['n_clips']} real test clips)")
    print(f"test macro-F1: {metrics['test']['macro_f1']:.4f}")
    if latency:
        test_clips = [load_decoded(dataset, c) for c in manifest.loc[manifest["split"] == "test", "clip_id"]]
        mean_ms, p95_ms = predict_latency_ms(model, test_clips, repeats=20)
        print(f"predict: {mean_ms:.2f} ms/clip mean, {p95_ms:.2f} ms p95 (after load, 1 clip per call)")
    return metrics["test_accuracy"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument(
        "--split-seeds", type=int, nargs="*", default=[], help="extra split seeds to retrain on"
    )
    args = parser.parse_args()
    params = load_params(args.params)
    with tempfile.TemporaryDirectory(prefix="matcha-sound-bench-") as folder:
        accuracies = [run_once(params, int(params["seed"]), Path(folder), latency=True)]
        accuracies += [run_once(params, seed, Path(folder), latency=False) for seed in args.split_seeds]
    if len(accuracies) > 1:
        print(
            f"test accuracy over {len(accuracies)} splits: "
            f"mean {np.mean(accuracies):.4f}, min {min(accuracies):.4f}"
        )


if __name__ == "__main__":
    main()

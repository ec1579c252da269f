"""Subcommands `matcha train` (DVC stage train) and `matcha predict`."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

DATASET_DIR = Path("datasets/ycb_impact")
MODEL_PATH = Path("models/sound.pt")
METRICS_PATH = Path("metrics/sound.json")
PLOT_DIR = Path("plots")


def run_train(args: argparse.Namespace) -> int:
    """Train the sound classifier and write checkpoint, metrics and plots."""
    from pipeline.params import load_params, section
    from training.train import run_training

    params = load_params(args.params)
    for name in ("audio", "train"):
        section(params, name)
    result = run_training(Path(args.dataset), Path(args.model), Path(args.metrics), Path(args.plots), params)
    metrics = result.metrics
    print(
        f"val accuracy {metrics['val_accuracy']:.3f}, test accuracy {metrics['test_accuracy']:.3f} "
        f"(best epoch {metrics['best_epoch']} of {metrics['epochs_run']}, {metrics['train_seconds']:.1f} s); "
        f"model written to {args.model}"
    )
    return 0


def run_predict(args: argparse.Namespace) -> int:
    """Classify each file and print the material, the class probabilities and both sentences."""
    import numpy as np
    import torch

    from pipeline.audio.reader import read_clip
    from pipeline.perception.vocabulary import (
        NO_CLEAR_IMPACT,
        distinct_sound_sentence,
        indistinct_sound_sentence,
    )
    from training.predict import SoundClassifier

    torch.set_num_threads(1)  # one small clip at a time: extra threads only contend
    classifier = SoundClassifier.load(args.model)
    rng = np.random.default_rng(args.seed)
    for name in args.files:
        audio = read_clip(Path(name), classifier.sample_rate).audio
        prediction = classifier.predict(audio)
        result = {
            "path": name,
            "material": prediction.material,
            "probabilities": prediction.probabilities,
            "distinct": distinct_sound_sentence(prediction.probabilities),
            "indistinct": indistinct_sound_sentence(prediction.material, rng),
        }
        if args.json:
            print(json.dumps(result))
            continue
        ranked = sorted(prediction.probabilities.items(), key=lambda item: item[1], reverse=True)
        print(f"{name}: {prediction.material or NO_CLEAR_IMPACT}")
        print("  " + ", ".join(f"{label} {p:.1%}" for label, p in ranked))
        print(f"  distinct:   {result['distinct']}")
        print(f"  indistinct: {result['indistinct']}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add `train` and `predict` to the `matcha` parser."""
    train = sub.add_parser("train", help="train the impact-sound material classifier (stage train)")
    train.add_argument("--dataset", default=str(DATASET_DIR), help=f"dataset folder (default: {DATASET_DIR})")
    train.add_argument(
        "--model", default=str(MODEL_PATH), help=f"checkpoint to write (default: {MODEL_PATH})"
    )
    train.add_argument("--metrics", default=str(METRICS_PATH), help=f"metrics file (default: {METRICS_PATH})")
    train.add_argument("--plots", default=str(PLOT_DIR), help=f"folder for plot files (default: {PLOT_DIR})")
    train.set_defaults(handler=run_train)

    predict = sub.add_parser("predict", help="name the material of impact-sound files")
    predict.add_argument("files", nargs="+", metavar="FILE", help="audio files (WAV or OGG, any rate)")
    predict.add_argument("--model", default=str(MODEL_PATH), help=f"checkpoint (default: {MODEL_PATH})")
    predict.add_argument("--json", action="store_true", help="print one JSON object per file")
    predict.add_argument("--seed", type=int, default=0, help="seed for the choice of indistinct adjective")
    predict.set_defaults(handler=run_predict)

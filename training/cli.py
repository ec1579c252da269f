"""Subcommand `matcha train` (DVC stage train)."""

from __future__ import annotations

import argparse
from pathlib import Path

from pipeline.params import Params
from pipeline.paths import DATASET_DIR, PLOTS_DIR, SOUND_METRICS, SOUND_MODEL


def run_train(args: argparse.Namespace, params: Params) -> int:
    """Train the sound classifier and write checkpoint, metrics and plots."""
    from training.train import run_training

    result = run_training(Path(args.dataset), Path(args.model), Path(args.metrics), Path(args.plots), params)
    metrics = result.metrics
    print(
        f"val accuracy {metrics['val_accuracy']:.3f}, test accuracy {metrics['test_accuracy']:.3f} "
        f"(best epoch {metrics['best_epoch']} of {metrics['epochs_run']}, {metrics['train_seconds']:.1f} s); "
        f"model written to {args.model}"
    )
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add `train` to the `matcha` parser."""
    train = sub.add_parser("train", help="train the impact-sound material classifier (stage train)")
    train.add_argument("--dataset", default=str(DATASET_DIR), help=f"dataset folder (default: {DATASET_DIR})")
    train.add_argument(
        "--model", default=str(SOUND_MODEL), help=f"checkpoint to write (default: {SOUND_MODEL})"
    )
    train.add_argument(
        "--metrics", default=str(SOUND_METRICS), help=f"metrics file (default: {SOUND_METRICS})"
    )
    train.add_argument(
        "--plots", default=str(PLOTS_DIR), help=f"folder for plot files (default: {PLOTS_DIR})"
    )
    train.set_defaults(handler=run_train)

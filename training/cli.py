"""Subcommand `matcha train` (DVC stage train)."""

from __future__ import annotations

import argparse
from pathlib import Path

from pipeline.params import Params
from pipeline.paths import DATASET_DIR, PLOTS_DIR, SOUND_FOLDS, SOUND_METRICS, SOUND_MODEL


def run_train(args: argparse.Namespace, params: Params) -> int:
    """Cross-validate, train the sound classifier and write checkpoints, metrics and plots."""
    from training.train import run_training

    run = run_training(
        Path(args.dataset), Path(args.model), Path(args.folds), Path(args.metrics), Path(args.plots), params
    )
    metrics, cv, oof = run.metrics, run.metrics["cv"], run.metrics["out_of_fold"]
    recall = ", ".join(f"{name} {value:.0%}" for name, value in cv["per_class_recall"].items())
    print(
        f"cross-validated accuracy {cv['accuracy']:.1%} (95% CI {cv['ci_low']:.1%}-{cv['ci_high']:.1%}; "
        f"{cv['folds']}-fold x {cv['repeats']} repeats over {cv['n_clips']} clips)"
    )
    print(f"  per-class recall: {recall}")
    print(
        f"session-shift accuracy {metrics['shift_accuracy']:.1%} (95% CI {metrics['shift_ci_low']:.1%}-"
        f"{metrics['shift_ci_high']:.1%}; the held-out clips as a new recording session would deliver them)"
    )
    print(
        f"out-of-fold models (train + val clips, {oof['folds']} folds): {oof['accuracy']:.1%} of "
        f"{oof['n_clips']} held-out clips; written to {args.folds}"
    )
    print(
        f"final model (train split): val {metrics['val_accuracy']:.1%} of {metrics['val']['n_clips']}, "
        f"test {metrics['test_accuracy']:.1%} of {metrics['test']['n_clips']} clips; written to {args.model}"
    )
    times = ", ".join(f"{name} {seconds:.1f} s" for name, seconds in run.seconds.items())
    print(f"  wall time (log only): {times}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add `train` to the `matcha` parser."""
    train = sub.add_parser(
        "train", help="cross-validate and train the impact-sound material classifier (stage train)"
    )
    train.add_argument("--dataset", default=str(DATASET_DIR), help=f"dataset folder (default: {DATASET_DIR})")
    train.add_argument(
        "--model", default=str(SOUND_MODEL), help=f"checkpoint to write (default: {SOUND_MODEL})"
    )
    train.add_argument(
        "--folds",
        default=str(SOUND_FOLDS),
        help=f"out-of-fold checkpoint to write (default: {SOUND_FOLDS})",
    )
    train.add_argument(
        "--metrics", default=str(SOUND_METRICS), help=f"metrics file (default: {SOUND_METRICS})"
    )
    train.add_argument(
        "--plots", default=str(PLOTS_DIR), help=f"folder for plot files (default: {PLOTS_DIR})"
    )
    train.set_defaults(handler=run_train)

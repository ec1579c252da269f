"""Subcommands `matcha train` and `matcha test-sound` (DVC stages train and test-sound)."""

from __future__ import annotations

import argparse
from pathlib import Path

from pipeline.atomic import write_atomically
from pipeline.params import Params
from pipeline.paths import (
    DATASET_DIR,
    PLOTS_DIR,
    SOUND_FOLDS,
    SOUND_METRICS,
    SOUND_MODEL,
    SOUND_TRAIN_METRICS,
)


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
        f"final model (train split): val {metrics['val_accuracy']:.1%} of {metrics['val']['n_clips']} "
        f"clips; written to {args.model} (its test accuracy: `matcha test-sound`)"
    )
    times = ", ".join(f"{name} {seconds:.1f} s" for name, seconds in run.seconds.items())
    print(f"  wall time (log only): {times}")
    return 0


def run_test_sound(args: argparse.Namespace, params: Params) -> int:
    """Score the final model on the test clips; write the sound module's headline."""
    import json

    from training.final_evaluation import evaluate_final_model

    metrics = evaluate_final_model(Path(args.model), Path(args.dataset), params.audio.sample_rate)
    write_atomically(Path(args.metrics), json.dumps(metrics, indent=2) + "\n")
    paper = f"{metrics['paper_test_correct']}/{metrics['paper_test_clips']}"
    print(
        f"test accuracy {metrics['test_correct']}/{metrics['test_clips']} = {metrics['test_accuracy']:.2%} "
        f"(95% CI {metrics['test_ci_low']:.1%}-{metrics['test_ci_high']:.1%}); "
        f"the paper: {paper} = {metrics['paper_test_accuracy']:.2%}"
    )
    for clip in metrics["clips"]:
        mark = "" if clip["predicted"] == clip["material"] else "   <- wrong"
        print(f"  {clip['source_path']}: {clip['material']} heard as {clip['predicted']}{mark}")
    print(f"written to {args.metrics}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add `train` and `test-sound` to the `matcha` parser."""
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
        "--metrics",
        default=str(SOUND_TRAIN_METRICS),
        help=f"metrics file (default: {SOUND_TRAIN_METRICS})",
    )
    train.add_argument(
        "--plots", default=str(PLOTS_DIR), help=f"folder for plot files (default: {PLOTS_DIR})"
    )
    train.set_defaults(handler=run_train)

    test = sub.add_parser(
        "test-sound",
        help="score the final sound model on the test clips, the sound module's headline (stage test-sound)",
    )
    test.add_argument("--dataset", default=str(DATASET_DIR), help=f"dataset folder (default: {DATASET_DIR})")
    test.add_argument(
        "--model", default=str(SOUND_MODEL), help=f"checkpoint to score (default: {SOUND_MODEL})"
    )
    test.add_argument(
        "--metrics", default=str(SOUND_METRICS), help=f"metrics file to write (default: {SOUND_METRICS})"
    )
    test.set_defaults(handler=run_test_sound)

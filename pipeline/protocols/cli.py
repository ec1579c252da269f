"""`matcha calibrate`: the perception calibration, with the sentence counts of every protocol."""

from __future__ import annotations

import argparse
from pathlib import Path

from pipeline.params import Params
from pipeline.paths import DATASET_DIR, PERCEPTION_CALIBRATION, SOUND_FOLDS
from pipeline.types import Protocol


def run_calibrate(args: argparse.Namespace, params: Params) -> int:
    """Measure sampled objects in the world and write models/perception.json (+ plot)."""
    from pipeline.perception.calibrate import run_calibration
    from pipeline.protocols import protocol_rules

    calibration = run_calibration(
        params,
        Path(args.sound_folds),
        Path(args.dataset),
        Path(args.out),
        Path(args.plot) if args.plot else None,
        {str(name): protocol_rules(name, params.protocols).sentences for name in Protocol},
    )
    thresholds = ", ".join(f"{word} {value:.3g}" for word, value in calibration.haptic_thresholds.items())
    bands = ", ".join(
        f"{b['material']} < {b['upper_g']:.1f} g" if b["upper_g"] is not None else b["material"]
        for b in calibration.weight_bands
    )
    print(f"calibrate: {calibration.objects} objects → {args.out}")
    print(f"  haptic thresholds: {thresholds}")
    print(f"  weight bands: {bands}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add `calibrate` to the `matcha` parser."""
    parser = sub.add_parser(
        "calibrate", help="fit perception thresholds and every protocol's sentence frequencies in the world"
    )
    parser.add_argument(
        "--sound-folds",
        default=str(SOUND_FOLDS),
        help="out-of-fold sound models (the held-out clips' classifiers)",
    )
    parser.add_argument("--dataset", default=str(DATASET_DIR), help="folder of clips.parquet and clips/")
    parser.add_argument("--out", default=str(PERCEPTION_CALIBRATION), help="calibration file to write")
    parser.add_argument("--plot", default="plots/perception_readings.png", help="PNG plot ('' for none)")
    parser.set_defaults(handler=run_calibrate)

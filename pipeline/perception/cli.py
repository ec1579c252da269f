"""Subcommands of the perception part: `matcha calibrate`."""

from __future__ import annotations

import argparse
from pathlib import Path


def run_calibrate(args: argparse.Namespace) -> int:
    """Measure sampled objects in the world and write models/perception.json (+ plot)."""
    from pipeline.params import load_params
    from pipeline.perception.calibrate import run_calibration

    params = load_params(args.params)
    calibration = run_calibration(
        params,
        Path(args.sound_model),
        Path(args.dataset),
        Path(args.out),
        Path(args.plot) if args.plot else None,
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
        "calibrate", help="fit perception thresholds and sentence frequencies in the world"
    )
    parser.add_argument("--sound-model", default="models/sound.pt", help="trained sound classifier")
    parser.add_argument("--dataset", default="datasets/ycb_impact", help="folder of clips.parquet and clips/")
    parser.add_argument("--out", default="models/perception.json", help="calibration file to write")
    parser.add_argument("--plot", default="plots/perception_readings.png", help="PNG plot ('' for none)")
    parser.set_defaults(handler=run_calibrate)

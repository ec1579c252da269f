"""Subcommands `matcha prepare` and `matcha augment` (DVC stages of the same names)."""

from __future__ import annotations

import argparse
from pathlib import Path

DATASET_DIR = Path("datasets/ycb_impact")


def run_prepare(args: argparse.Namespace) -> int:
    """Decode, check and split the source clips; write the manifest, decoded clips and rejects."""
    from pipeline.audio.prepare import prepare_dataset
    from pipeline.params import load_params, section

    params = load_params(args.params)
    audio = section(params, "audio")
    source = Path(args.source or audio["source"])
    skip_bad = bool(args.skip_bad or audio.get("skip_bad", False))
    result = prepare_dataset(
        source, Path(args.out), audio, section(params, "split"), int(params["seed"]), skip_bad
    )
    counts = result.manifest.groupby(["material", "split"]).size().unstack(fill_value=0)
    print(counts.to_string())
    print(f"{len(result.manifest)} clips written to {args.out}; {len(result.rejects)} rejected")
    return 0


def run_augment(args: argparse.Namespace) -> int:
    """Write the seeded augmented copies of the train split."""
    from pipeline.audio.augment import augment_dataset
    from pipeline.audio.manifest import MANIFEST_FILE, read_manifest
    from pipeline.params import load_params, section

    params = load_params(args.params)
    dataset = Path(args.dataset)
    manifest = read_manifest(dataset / MANIFEST_FILE)
    rate = int(section(params, "audio")["sample_rate"])
    augmented = augment_dataset(manifest, dataset, section(params, "augment"), rate, int(params["seed"]))
    print(f"{len(augmented)} augmented copies written to {dataset}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add `prepare` and `augment` to the `matcha` parser."""
    prepare = sub.add_parser("prepare", help="decode, check and split the impact-sound clips (stage prepare)")
    prepare.add_argument("--source", help="folder of <material>/ clips (default: audio.source in params)")
    prepare.add_argument("--out", default=str(DATASET_DIR), help=f"dataset folder (default: {DATASET_DIR})")
    prepare.add_argument(
        "--skip-bad",
        action="store_true",
        help="log and record bad clips in rejects.parquet instead of failing",
    )
    prepare.set_defaults(handler=run_prepare)

    augment = sub.add_parser("augment", help="write augmented copies of the train clips (stage augment)")
    augment.add_argument(
        "--dataset", default=str(DATASET_DIR), help=f"dataset folder (default: {DATASET_DIR})"
    )
    augment.set_defaults(handler=run_augment)

"""Subcommands `matcha source`, `matcha prepare` and `matcha augment` (DVC stages of the same names)."""

from __future__ import annotations

import argparse
from pathlib import Path

from pipeline.params import Params
from pipeline.paths import DATASET_DIR, SOURCE_LISTING


def run_source(args: argparse.Namespace, params: Params) -> int:
    """Resolve `audio.source` (fetching the release's clips when it does not exist) and list its files."""
    from pipeline.audio.resolve import resolve_source, write_listing

    folder = resolve_source(params.audio)
    count = write_listing(folder, Path(args.listing))
    print(f"audio source {folder}: {count} files listed in {args.listing}")
    return 0


def run_prepare(args: argparse.Namespace, params: Params) -> int:
    """Decode, check and split the source clips (long recordings cut per impact); write the manifest,
    decoded clips and rejects."""
    from pipeline.audio.prepare import prepare_dataset
    from pipeline.audio.resolve import resolve_source

    source = Path(args.source) if args.source else resolve_source(params.audio)
    skip_bad = args.skip_bad or params.audio.skip_bad
    result = prepare_dataset(
        source, Path(args.out), params.audio, params.split, params.seed, skip_bad, params.train.clip_seconds
    )
    counts = result.manifest.groupby(["material", "split"]).size().unstack(fill_value=0)
    print(counts.to_string())
    manifest = result.manifest
    cut = manifest[manifest["duration_s"] < manifest["source_duration_s"]]
    print(
        f"{len(manifest)} clips written to {args.out} ({len(cut)} cut from "
        f"{cut['source_path'].nunique()} long recording(s)); {len(result.rejects)} rejected"
    )
    return 0


def run_augment(args: argparse.Namespace, params: Params) -> int:
    """Write the seeded augmented copies of every clip."""
    from pipeline.audio.augment import augment_dataset
    from pipeline.audio.manifest import MANIFEST_FILE, read_manifest

    dataset = Path(args.dataset)
    manifest = read_manifest(dataset / MANIFEST_FILE)
    augmented = augment_dataset(manifest, dataset, params.augment, params.audio.sample_rate, params.seed)
    print(f"{len(augmented)} augmented copies written to {dataset}")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add `source`, `prepare` and `augment` to the `matcha` parser."""
    source = sub.add_parser(
        "source",
        help="resolve audio.source, fetching the release's clips when it does not exist; list its files "
        "(stage source)",
    )
    source.add_argument(
        "--listing",
        default=str(SOURCE_LISTING),
        help=f"where to write the listing (default: {SOURCE_LISTING})",
    )
    source.set_defaults(handler=run_source)

    prepare = sub.add_parser("prepare", help="decode, check and split the impact-sound clips (stage prepare)")
    prepare.add_argument(
        "--source",
        help="folder of <material>/ clips (default: audio.source in params, or the release's clips "
        "fetched into the cache when it does not exist)",
    )
    prepare.add_argument("--out", default=str(DATASET_DIR), help=f"dataset folder (default: {DATASET_DIR})")
    prepare.add_argument(
        "--skip-bad",
        action="store_true",
        help="log and record bad clips in rejects.parquet instead of failing",
    )
    prepare.set_defaults(handler=run_prepare)

    augment = sub.add_parser("augment", help="write augmented copies of every clip (stage augment)")
    augment.add_argument(
        "--dataset", default=str(DATASET_DIR), help=f"dataset folder (default: {DATASET_DIR})"
    )
    augment.set_defaults(handler=run_augment)

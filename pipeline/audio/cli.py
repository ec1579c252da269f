"""Subcommands `matcha source`, `matcha prepare` and `matcha augment` (DVC stages of the same names)."""

from __future__ import annotations

import argparse
from pathlib import Path

from pipeline.audio.sources import SourceFolders
from pipeline.params import Params
from pipeline.paths import DATASET_DIR, SOURCE_LISTING


def run_source(args: argparse.Namespace, params: Params) -> int:
    """Resolve `audio.source` and, under `split.test: release`, `audio.test_source` (fetching the
    release's clips of a folder that does not exist) and list their files."""
    from pipeline.audio.resolve import resolve_sources, write_listing

    folders = resolve_sources(params)
    count = write_listing(folders, Path(args.listing))
    shown = ", ".join(f"{key} {folder}" for key, folder in folders.named())
    print(f"audio sources {shown}: {count} files listed in {args.listing}")
    return 0


def prepare_sources(args: argparse.Namespace, params: Params) -> SourceFolders:
    """The folders `matcha prepare` reads: `--source` / `--test-source`, else the resolved params."""
    from pipeline.audio.resolve import resolve_sources

    if args.source is None and args.test_source is None:
        return resolve_sources(params)
    if args.source is None or (args.test_source is None) != (params.split.test == "seeded"):
        raise ValueError(
            "matcha prepare: with --source or --test-source, give --source, and --test-source exactly "
            f"when split.test is release (it is {params.split.test})"
        )
    test_source = None if args.test_source is None else Path(args.test_source)
    return SourceFolders(Path(args.source), test_source)


def run_prepare(args: argparse.Namespace, params: Params) -> int:
    """Decode, check and split the source clips (long recordings cut per impact); write the manifest,
    decoded clips and rejects."""
    from pipeline.audio.prepare import prepare_dataset

    sources = prepare_sources(args, params)
    skip_bad = args.skip_bad or params.audio.skip_bad
    result = prepare_dataset(
        sources, Path(args.out), params.audio, params.split, params.seed, skip_bad, params.train.clip_seconds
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
        help="resolve audio.source and audio.test_source, fetching the release's clips of a folder that "
        "does not exist; list their files (stage source)",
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
        help="folder of <material>/ clips trained and validated on (default: audio.source in params, "
        "or the release's train clips fetched into the cache when it does not exist)",
    )
    prepare.add_argument(
        "--test-source",
        help="folder of <material>/ test clips, with --source under split.test: release (default: "
        "audio.test_source in params, or the release's test clips fetched into the cache)",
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

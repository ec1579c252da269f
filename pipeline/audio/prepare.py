"""Stage `prepare`: source clips -> decoded clips, a seeded split and the clip manifest."""

from __future__ import annotations

import logging
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from pipeline.audio.manifest import (
    CLIPS_FOLDER,
    MANIFEST_COLUMNS,
    MANIFEST_FILE,
    REJECT_COLUMNS,
    REJECTS_FILE,
    file_sha256,
)
from pipeline.audio.reader import AudioReadError, impact_level_db, read_clip, write_clip
from pipeline.audio.sources import SourceClip, discover_clips
from pipeline.audio.split import assign_splits
from pipeline.params import AudioParams, SplitParams

LOG = logging.getLogger(__name__)


@dataclass(frozen=True)
class PrepareResult:
    manifest: pd.DataFrame
    rejects: pd.DataFrame


class Rejects:
    """Clips left out with `skip_bad`: logged as they happen, kept for rejects.parquet."""

    def __init__(self, skip_bad: bool):
        self.skip_bad = skip_bad
        self.rows: list[dict[str, str]] = []

    def add(self, error: Exception, source_path: str, material: str) -> None:
        """Record `error` for the clip, or raise it when bad input must stop the stage."""
        if not self.skip_bad:
            raise error
        LOG.warning("skipped %s", error)
        self.rows.append({"source_path": source_path, "material": material, "reason": str(error)})

    def frame(self) -> pd.DataFrame:
        return pd.DataFrame(self.rows, columns=list(REJECT_COLUMNS), dtype=str)


def decode_source(
    clip: SourceClip, sample_rate: int, silent_below_db: float
) -> tuple[np.ndarray, dict[str, Any]]:
    """Decoded audio and the manifest fields of one source clip; unusable clips raise AudioReadError."""
    decoded = read_clip(clip.path, sample_rate)
    level = impact_level_db(decoded.audio, sample_rate)
    if level < silent_below_db:
        raise AudioReadError(
            clip.path,
            f"all-silent clip (loudest 10 ms at {level:.1f} dBFS, "
            f"below audio.silent_below_db={silent_below_db})",
        )
    return decoded.audio, {
        "clip_id": clip.clip_id,
        "material": clip.material,
        "source_path": clip.relative,
        "sha256": file_sha256(clip.path),
        "sample_rate": decoded.source_rate,
        "channels": decoded.source_channels,
        "n_frames": decoded.source_frames,
        "duration_s": decoded.source_seconds,
        "group": clip.recording,
    }


def merge_duplicate_groups(rows: list[dict[str, Any]]) -> None:
    """Give byte-identical files the group of their first copy, so duplicates never straddle a split."""
    first_group: dict[str, str] = {}
    for row in rows:
        row["group"] = first_group.setdefault(row["sha256"], row["group"])


def check_unique_ids(rows: list[dict[str, Any]]) -> None:
    """Two files that map to one clip id (e.g. Clip_1.wav and Clip_1.ogg) are an error naming both."""
    seen: dict[str, str] = {}
    for row in rows:
        other = seen.setdefault(row["clip_id"], row["source_path"])
        if other != row["source_path"]:
            raise ValueError(
                f"{other} and {row['source_path']} both map to clip id {row['clip_id']!r}; rename one"
            )


def prepare_dataset(
    source: Path, out_dir: Path, audio: AudioParams, split: SplitParams, seed: int, skip_bad: bool
) -> PrepareResult:
    """Read every clip under `source`, split them; write manifest, decoded clips and rejects to `out_dir`."""
    sample_rate = audio.sample_rate
    rejects = Rejects(skip_bad)
    clips, unknown = discover_clips(source, list(audio.materials))
    for folder in unknown:
        rejects.add(ValueError(f"{folder.path}: {folder.reason}"), folder.path.name, "")
    rows: list[dict[str, Any]] = []
    decoded: dict[str, np.ndarray] = {}
    for clip in tqdm(clips, desc="prepare: decoding clips", unit="clip"):
        try:
            samples, row = decode_source(clip, sample_rate, audio.silent_below_db)
        except AudioReadError as error:
            rejects.add(error, clip.relative, clip.material)
            continue
        rows.append(row)
        decoded[row["clip_id"]] = samples
    if not rows:
        raise ValueError(f"no usable clips under {source}")
    check_unique_ids(rows)
    merge_duplicate_groups(rows)
    manifest = pd.DataFrame(rows)
    manifest["split"] = assign_splits(manifest, split.val_fraction, split.test_fraction, seed)
    manifest = manifest[list(MANIFEST_COLUMNS)]

    out_dir.mkdir(parents=True, exist_ok=True)
    clips_dir = out_dir / CLIPS_FOLDER
    shutil.rmtree(clips_dir, ignore_errors=True)
    for clip_id, samples in decoded.items():
        write_clip(clips_dir / f"{clip_id}.wav", samples, sample_rate)
    rejected = rejects.frame()
    rejected.to_parquet(out_dir / REJECTS_FILE, index=False)
    manifest.to_parquet(out_dir / MANIFEST_FILE, index=False)
    return PrepareResult(manifest=manifest, rejects=rejected)

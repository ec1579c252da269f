"""The clip manifest (`clips.parquet`) and the decoded clips stored beside it."""

from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import pandas as pd
import soundfile as sf

MANIFEST_COLUMNS = (
    "clip_id",
    "material",
    "source",  # the parameter naming the clip's folder: audio.source or audio.test_source
    "source_path",  # below that folder
    "sha256",
    "sample_rate",
    "channels",
    "n_frames",
    "duration_s",
    "source_offset_s",
    "source_duration_s",
    "split",
    "group",
)
MANIFEST_FILE = "clips.parquet"
CLIPS_FOLDER = "clips"
REJECTS_FILE = "rejects.parquet"
REJECT_COLUMNS = ("source_path", "material", "reason")


def read_manifest(path: Path) -> pd.DataFrame:
    """Load a clip manifest; a missing file or missing columns are errors naming the file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"clip manifest {path} not found (run `matcha prepare` or `dvc repro prepare`)"
        )
    manifest = pd.read_parquet(path)
    missing = [column for column in MANIFEST_COLUMNS if column not in manifest.columns]
    if missing:
        raise ValueError(f"clip manifest {path} lacks column(s) {', '.join(missing)}")
    return manifest


def load_decoded(dataset_dir: Path, clip_id: str) -> np.ndarray:
    """The decoded clip `clip_id` of `dataset_dir` (mono float32 at the project sample rate)."""
    return read_decoded(Path(dataset_dir) / CLIPS_FOLDER / f"{clip_id}.wav")


def read_decoded(path: Path) -> np.ndarray:
    """A stored decoded (or augmented) clip as mono float32; a missing file names the stage to run."""
    if not path.is_file():
        raise FileNotFoundError(
            f"decoded clip {path} not found (run `dvc repro` for the stage that writes it)"
        )
    audio, _ = sf.read(path, dtype="float32")
    return audio


def manifest_hash(manifest: pd.DataFrame) -> str:
    """Digest of which source clips the manifest holds and their splits (stable across pyarrow versions)."""
    rows = manifest.sort_values("clip_id")[["clip_id", "sha256", "material", "split"]].itertuples(index=False)
    digest = hashlib.sha256()
    for row in rows:
        digest.update(("\t".join(map(str, row)) + "\n").encode())
    return digest.hexdigest()

"""Stage `prepare`: source files -> decoded clips (one per impact in long recordings), the split and
the clip manifest.

Under `split.test: release` the clips of `audio.test_source` are the test split and val is drawn
(seeded, stratified, grouped) from `audio.source`; under `split.test: seeded` val and test are both
drawn from `audio.source`."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from pipeline.atomic import folder_written_atomically, write_atomically
from pipeline.audio.manifest import (
    CLIPS_FOLDER,
    MANIFEST_COLUMNS,
    MANIFEST_FILE,
    REJECT_COLUMNS,
    REJECTS_FILE,
)
from pipeline.audio.reader import (
    AudioReadError,
    SourceInfo,
    impact_level_db,
    probe,
    read_mono,
    resample,
    write_clip,
)
from pipeline.audio.segment import find_impacts
from pipeline.audio.sources import SOURCE_KEY, TEST_SOURCE_KEY, SourceClip, SourceFolders, discover_clips
from pipeline.audio.split import assign_splits
from pipeline.digests import file_sha256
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


@dataclass(frozen=True)
class ClipWindow:
    """The part of a source file that becomes one clip, in source frames."""

    clip_id: str
    start: int
    frames: int


def seconds_beside(seconds: float, limit: float, decimals: int) -> str:
    """`seconds` printed with `decimals` decimals, or as many more as keep it on its side of `limit`:
    a clip of 0.39998 s is not "0.400 s long, shorter than 0.4 s"."""
    side = (seconds > limit) - (seconds < limit)
    for places in range(decimals, 17):
        text = f"{seconds:.{places}f}"
        if (float(text) > limit) - (float(text) < limit) == side:
            return text
    return repr(seconds)


def clip_windows(clip: SourceClip, info: SourceInfo, audio: AudioParams) -> list[ClipWindow]:
    """The whole file as one clip, or one clip per impact when it is longer than `max_clip_seconds`."""
    if info.seconds <= audio.max_clip_seconds:
        return [ClipWindow(clip.clip_id, 0, info.frames)]
    impacts = find_impacts(clip.path, info, audio.onsets, audio.silent_below_db)
    if not impacts:
        raise AudioReadError(
            clip.path,
            f"{seconds_beside(info.seconds, audio.max_clip_seconds, 1)} s long (more than "
            f"audio.max_clip_seconds={audio.max_clip_seconds}) and "
            f"no impact found in it (no 10 ms frame {audio.onsets.rise_db} dB above the ones before it "
            f"and louder than audio.silent_below_db={audio.silent_below_db})",
        )
    return [
        ClipWindow(
            f"{clip.clip_id}-onset_{round(1000 * impact.onset / info.rate)}ms", impact.start, impact.frames
        )
        for impact in impacts
    ]


def decode_window(
    clip: SourceClip, info: SourceInfo, window: ClipWindow, audio: AudioParams, sha256: str
) -> tuple[np.ndarray, dict[str, Any]]:
    """Decoded audio and the manifest fields of one clip; an all-silent clip raises AudioReadError."""
    mono = read_mono(clip.path, info, window.start, window.frames)
    decoded = resample(mono, info.rate, audio.sample_rate)
    level = impact_level_db(decoded, audio.sample_rate)
    if level < audio.silent_below_db:
        where = f" at {window.start / info.rate:.3f} s" if window.frames < info.frames else ""
        raise AudioReadError(
            clip.path,
            f"all-silent clip{where} (loudest 10 ms at {level:.1f} dBFS, "
            f"below audio.silent_below_db={audio.silent_below_db})",
        )
    return decoded, {
        "clip_id": window.clip_id,
        "material": clip.material,
        "source": clip.origin,
        "source_path": clip.relative,
        "sha256": sha256,
        "sample_rate": info.rate,
        "channels": info.channels,
        "n_frames": window.frames,
        "duration_s": window.frames / info.rate,
        "source_offset_s": window.start / info.rate,
        "source_duration_s": info.seconds,
        "group": clip.recording,
    }


def check_length(clip: SourceClip, info: SourceInfo, min_seconds: float) -> None:
    """A clip file shorter than the classifier's window (`min_seconds`) raises AudioReadError."""
    if info.seconds < min_seconds:
        raise AudioReadError(
            clip.path,
            f"{info.frames} frame(s) ({seconds_beside(info.seconds, min_seconds, 3)} s) long, shorter than "
            f"the classifier's window (train.clip_seconds={min_seconds} s)",
        )


def decode_sources(
    clips: list[SourceClip], audio: AudioParams, rejects: Rejects, clips_dir: Path, min_clip_seconds: float
) -> list[dict[str, Any]]:
    """Decode every clip of every source file into `clips_dir`; the manifest rows of those written."""
    rows: list[dict[str, Any]] = []
    for clip in tqdm(clips, desc="prepare: decoding clips", unit="file"):
        try:
            info = probe(clip.path)
            check_length(clip, info, min_clip_seconds)
            windows = clip_windows(clip, info, audio)
            sha256 = file_sha256(clip.path)
        except AudioReadError as error:
            rejects.add(error, clip.relative, clip.material)
            continue
        for window in tqdm(
            windows, desc=f"prepare: cutting {clip.relative}", leave=False, disable=len(windows) == 1
        ):
            try:
                samples, row = decode_window(clip, info, window, audio, sha256)
            except AudioReadError as error:
                rejects.add(error, clip.relative, clip.material)
                continue
            write_clip(clips_dir / f"{row['clip_id']}.wav", samples, audio.sample_rate)
            rows.append(row)
    return rows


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


def check_test_source(sources: SourceFolders, split: SplitParams) -> None:
    """The test clips' folder is given exactly when the test split is the release's."""
    if split.test == "release" and sources.test_source is None:
        raise ValueError(
            f"split.test is release: prepare needs the folder of the test clips ({TEST_SOURCE_KEY})"
        )
    if split.test == "seeded" and sources.test_source is not None:
        raise ValueError(
            f"split.test is seeded (the test split is drawn from {SOURCE_KEY}): "
            f"{TEST_SOURCE_KEY} {sources.test_source} would not be read"
        )


def check_no_shared_recording(rows: list[dict[str, Any]]) -> None:
    """A test clip byte-identical to a clip trained on is an error naming both files."""
    trained = {row["sha256"]: row["source_path"] for row in rows if row["source"] == SOURCE_KEY}
    for row in rows:
        if row["source"] == TEST_SOURCE_KEY and row["sha256"] in trained:
            raise ValueError(
                f"{TEST_SOURCE_KEY} {row['source_path']} holds the same bytes as {SOURCE_KEY} "
                f"{trained[row['sha256']]}: a test clip must be one the classifier never trained on"
            )


def split_of(manifest: pd.DataFrame, split: SplitParams, seed: int) -> pd.Series:
    """The split of each clip: the test source's clips are test (release), or val and test are both
    drawn from the source (seeded)."""
    if split.test == "seeded":
        return assign_splits(manifest, split.val_fraction, split.test_fraction, seed)
    assigned = pd.Series("test", index=manifest.index, dtype=object)
    trained = manifest["source"] == SOURCE_KEY
    if trained.all():
        raise ValueError(f"split.test is release but no clip of {TEST_SOURCE_KEY} could be used")
    assigned[trained] = assign_splits(manifest[trained], split.val_fraction, 0.0, seed)
    return assigned


def prepare_dataset(
    sources: SourceFolders,
    out_dir: Path,
    audio: AudioParams,
    split: SplitParams,
    seed: int,
    skip_bad: bool,
    min_clip_seconds: float = 0.0,
) -> PrepareResult:
    """Read every clip under the source folders, split them; write manifest, decoded clips and
    rejects to `out_dir`.

    A clip file shorter than `min_clip_seconds` (the classifier's window: `matcha prepare` passes
    train.clip_seconds) is bad input. Clips cut from a long recording are not checked: the last one
    may be cut short by the recording's end.

    The decoded clips are written as they are decoded, into a temporary folder that replaces
    `out_dir/clips` only once everything succeeded; a failure leaves the previous output untouched.
    """
    check_test_source(sources, split)
    rejects = Rejects(skip_bad)
    clips: list[SourceClip] = []
    for key, folder in sources.named():
        found, unknown = discover_clips(folder, list(audio.materials), key)
        clips.extend(found)
        for stranger in unknown:
            rejects.add(ValueError(f"{stranger.path}: {stranger.reason}"), stranger.path.name, "")
    with folder_written_atomically(out_dir / CLIPS_FOLDER) as partial:
        rows = decode_sources(clips, audio, rejects, partial, min_clip_seconds)
        if not rows:
            folders = " or ".join(str(folder) for _, folder in sources.named())
            raise ValueError(f"no usable clips under {folders}")
        check_unique_ids(rows)
        check_no_shared_recording(rows)
        merge_duplicate_groups(rows)
        manifest = pd.DataFrame(rows)
        manifest["split"] = split_of(manifest, split, seed)
        manifest = manifest[list(MANIFEST_COLUMNS)]
    rejected = rejects.frame()
    write_atomically(out_dir / REJECTS_FILE, rejected.to_parquet(index=False))
    write_atomically(out_dir / MANIFEST_FILE, manifest.to_parquet(index=False))
    return PrepareResult(manifest=manifest, rejects=rejected)

"""Cutting a long recording into one fixed-length clip per impact (energy-rise onset detection).

The detector is deterministic and works on the recording's level in 10 ms frames (the RMS of the
channel average, in dBFS), streamed block by block so that only the levels are held in memory:

1. frame i is a candidate impact when its level is at least `silent_below_db` and at least
   `rise_db` above the quietest of the `rise_frames` frames before it (a sharp rise in energy);
2. candidates are taken from the start of the recording on, each at least `min_gap_s` after the
   last one taken (the ringing and bounces of one impact do not start new clips);
3. each impact's clip starts `pre_onset_s` before the impact's frame (not before the file's start)
   and lasts `clip_seconds` (shorter only where the file ends).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from pipeline.audio.reader import BLOCK_FRAMES, FRAME_SECONDS, SourceInfo, frame_rms, stream_mono
from pipeline.params import OnsetParams

LEVEL_FLOOR_DB = -200.0  # the level given to digital silence, so that level differences stay finite


@dataclass(frozen=True)
class Segment:
    """One impact's clip within a recording, in source frames."""

    start: int  # first source frame of the clip
    frames: int  # source frames in the clip
    onset: int  # source frame where the impact's 10 ms frame begins


def frame_length(rate: int) -> int:
    """Source frames in one 10 ms level frame."""
    return max(1, round(FRAME_SECONDS * rate))


def frame_levels_db(path: Path, info: SourceInfo) -> np.ndarray:
    """The level (dBFS) of every 10 ms frame of `path`, read in blocks of whole frames."""
    frame = frame_length(info.rate)
    block = frame * max(1, BLOCK_FRAMES // frame)
    levels = [frame_rms(mono, frame) for mono in stream_mono(path, info, block)]
    rms = np.concatenate(levels)
    return 20.0 * np.log10(np.maximum(rms, 10 ** (LEVEL_FLOOR_DB / 20)))


def detect_onsets(levels_db: np.ndarray, onsets: OnsetParams, silent_below_db: float) -> list[int]:
    """Indices of the frames where impacts begin (steps 1 and 2 of the module's rule)."""
    if levels_db.size == 0:
        return []
    before = np.concatenate([np.full(onsets.rise_frames, levels_db[0]), levels_db[:-1]])
    quietest_before = sliding_window_view(before, onsets.rise_frames).min(axis=1)
    rises = levels_db - quietest_before
    candidates = np.flatnonzero((rises >= onsets.rise_db) & (levels_db >= silent_below_db))
    gap_frames = round(onsets.min_gap_s / FRAME_SECONDS)
    taken: list[int] = []
    for index in candidates.tolist():
        if not taken or index - taken[-1] >= gap_frames:
            taken.append(index)
    return taken


def plan_segments(onset_frames: list[int], info: SourceInfo, onsets: OnsetParams) -> list[Segment]:
    """The clip window of each impact (step 3 of the module's rule)."""
    frame = frame_length(info.rate)
    pre, length = round(onsets.pre_onset_s * info.rate), round(onsets.clip_seconds * info.rate)
    segments = []
    for index in onset_frames:
        onset = index * frame
        start = max(0, onset - pre)
        segments.append(Segment(start=start, frames=min(length, info.frames - start), onset=onset))
    return segments


def find_impacts(path: Path, info: SourceInfo, onsets: OnsetParams, silent_below_db: float) -> list[Segment]:
    """One segment per impact in the recording `path` (empty when none is found)."""
    levels = frame_levels_db(path, info)
    return plan_segments(detect_onsets(levels, onsets, silent_below_db), info, onsets)

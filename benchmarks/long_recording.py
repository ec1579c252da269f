"""Benchmark of `prepare` on one long recording: peak memory, wall time, impacts found.

    python -m benchmarks.long_recording                 # a 20-minute stereo 48 kHz PCM 16-bit WAV
    python -m benchmarks.long_recording --minutes 5

Writes a synthetic recording (room noise at -50 dBFS and a knock every 2.0-2.4 s, written block by
block) into a temporary folder, runs `prepare_dataset` on it, and prints the process's peak resident
memory before and after, next to the peak of decoding the same file whole (as one clip) in a child
process for comparison. torch (used by the resampler) is imported before the first figure: it alone
takes several hundred MiB, in both cases. Nothing in the repository is touched.
"""

from __future__ import annotations

import argparse
import dataclasses
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import soundfile as sf
import torchaudio.functional  # noqa: F401  (imported before measuring: see the docstring)

from pipeline.audio.prepare import prepare_dataset
from pipeline.audio.sources import SourceFolders
from pipeline.params import load_params

RATE = 48000
WHOLE_FILE_DECODE = """
import resource, sys
import torchaudio.functional
from pipeline.audio.reader import read_clip
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
read_clip(sys.argv[1], 16000)
print(before, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def peak_rss_mb() -> float:
    """This process's peak resident memory so far (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def write_recording(path: Path, minutes: float, seed: int = 0) -> int:
    """A stereo recording of noise and knocks, written 10 s at a time; returns the number of knocks."""
    rng = np.random.default_rng(seed)
    total = round(minutes * 60 * RATE)
    onsets = np.cumsum(rng.uniform(2.0, 2.4, size=int(minutes * 30) + 1) * RATE).astype(int)
    onsets = onsets[onsets < total - RATE]
    t = np.arange(round(0.4 * RATE)) / RATE
    knock = 0.4 * np.exp(-12 * t) * np.sin(2 * np.pi * 3000 * t)
    block_frames = 10 * RATE
    with sf.SoundFile(path, "w", RATE, 2, subtype="PCM_16") as out:
        for start in range(0, total, block_frames):
            block = 10 ** (-50 / 20) * rng.standard_normal((min(block_frames, total - start), 2))
            for onset in onsets[(onsets < start + len(block)) & (onsets + knock.size > start)]:
                first, last = max(onset, start), min(onset + knock.size, start + len(block))
                block[first - start : last - start] += knock[first - onset : last - onset, None]
            out.write(block.astype(np.float32))
    return len(onsets)


def write_short_clips(folder: Path, count: int) -> None:
    """`count` single-knock clips, so that the material has enough groups to split."""
    t = np.arange(round(0.5 * RATE)) / RATE
    for index in range(1, count + 1):
        wave = 0.4 * np.exp(-12 * t) * np.sin(2 * np.pi * 3000 * (1 + 0.01 * index) * t)
        sf.write(folder / f"Clip_{index}.wav", np.stack([wave, wave], axis=1), RATE, subtype="PCM_16")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default="params.yaml")
    parser.add_argument("--minutes", type=float, default=20.0)
    args = parser.parse_args()
    params = load_params(args.params)
    with tempfile.TemporaryDirectory(prefix="matcha-long-bench-") as folder:
        source = Path(folder) / "source"
        (source / "glass").mkdir(parents=True)
        recording = source / "glass" / "recording.wav"
        knocks = write_recording(recording, args.minutes)
        write_short_clips(source / "glass", 4)
        print(f"recording: {args.minutes:g} min, {recording.stat().st_size / 2**20:.0f} MiB, {knocks} knocks")
        print(f"peak RSS before prepare: {peak_rss_mb():.0f} MiB")
        audio = dataclasses.replace(params.audio, source=source)
        started = time.perf_counter()
        seeded = dataclasses.replace(params.split, test="seeded")  # one folder: the seeded split
        manifest = prepare_dataset(
            SourceFolders(source), Path(folder) / "out", audio, seeded, params.seed, False
        ).manifest
        print(f"prepare time: {time.perf_counter() - started:.1f} s")
        print(f"peak RSS after prepare: {peak_rss_mb():.0f} MiB")
        cut = manifest[manifest["source_path"] == "glass/recording.wav"]
        print(
            f"clips cut from the recording: {len(cut)} (knocks written: {knocks}); split: {set(cut['split'])}"
        )
        child = subprocess.run(
            [sys.executable, "-c", WHOLE_FILE_DECODE, str(recording)],
            capture_output=True,
            text=True,
            check=True,
        )
        before, after = (int(value) / 1024 for value in child.stdout.split())
        print(f"peak RSS decoding it whole as one clip (read_clip): {before:.0f} -> {after:.0f} MiB")


if __name__ == "__main__":
    main()

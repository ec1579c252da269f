"""Reading any WAV/OGG clip by its content and decoding it to mono float32 at one sample rate.

libsndfile (through soundfile) recognises the container from the file's header, not its name, so
PCM 16/24/32-bit, float32, WAVE_FORMAT_EXTENSIBLE and Ogg/Vorbis files all read the same way.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import soundfile as sf

FRAME_SECONDS = 0.010  # frame length of the impact level measure


class AudioReadError(ValueError):
    """A clip that cannot be used; the message names the file and the reason."""

    def __init__(self, path: Path, reason: str):
        super().__init__(f"{path}: {reason}")
        self.path = Path(path)
        self.reason = reason


@dataclass(frozen=True)
class DecodedClip:
    """A decoded clip plus a description of its source file."""

    audio: np.ndarray  # mono float32 at `sample_rate`
    sample_rate: int
    source_rate: int
    source_channels: int
    source_frames: int

    @property
    def source_seconds(self) -> float:
        return self.source_frames / self.source_rate


def resample(audio: np.ndarray, source_rate: int, target_rate: int) -> np.ndarray:
    """Resample mono float32 audio with torchaudio's band-limited sinc interpolation."""
    if source_rate == target_rate:
        return audio.astype(np.float32, copy=False)
    import torch
    import torchaudio.functional as audio_functional

    resampled = audio_functional.resample(torch.from_numpy(audio), source_rate, target_rate)
    return resampled.numpy().astype(np.float32, copy=False)


def read_clip(path: Path, sample_rate: int) -> DecodedClip:
    """Decode `path` to mono float32 at `sample_rate`; unreadable or empty files raise AudioReadError."""
    path = Path(path)
    if not path.is_file():
        raise AudioReadError(path, "file not found")
    if path.stat().st_size == 0:
        raise AudioReadError(path, "zero-length file")
    try:
        frames, source_rate = sf.read(path, dtype="float32", always_2d=True)
    except (sf.SoundFileError, RuntimeError) as error:
        raise AudioReadError(path, f"corrupt or unsupported audio ({error})") from None
    if frames.shape[0] == 0:
        raise AudioReadError(path, "zero-length audio (no frames)")
    if not np.all(np.isfinite(frames)):
        raise AudioReadError(path, "audio contains NaN or infinite samples")
    mono = frames.mean(axis=1, dtype=np.float32)
    return DecodedClip(
        audio=resample(mono, int(source_rate), sample_rate),
        sample_rate=sample_rate,
        source_rate=int(source_rate),
        source_channels=int(frames.shape[1]),
        source_frames=int(frames.shape[0]),
    )


def impact_level_db(audio: np.ndarray, sample_rate: int) -> float:
    """Loudness of the strongest moment: the largest 10 ms frame RMS, in dB relative to full scale."""
    frame = max(1, round(FRAME_SECONDS * sample_rate))
    if audio.size == 0:
        return -np.inf
    padded = np.pad(audio.astype(np.float64), (0, (-audio.size) % frame))
    rms = np.sqrt(np.mean(padded.reshape(-1, frame) ** 2, axis=1))
    peak = float(rms.max())
    return 20.0 * np.log10(peak) if peak > 0 else -np.inf


def write_clip(path: Path, audio: np.ndarray, sample_rate: int) -> None:
    """Store decoded audio as a float32 WAV, the same bytes for the same samples.

    scipy writes plain RIFF chunks; libsndfile would add a PEAK chunk holding the time of writing.
    """
    from scipy.io import wavfile

    path.parent.mkdir(parents=True, exist_ok=True)
    wavfile.write(path, sample_rate, audio.astype(np.float32, copy=False))

"""Reading any WAV/OGG file by its content and decoding it to mono float32 at one sample rate.

libsndfile (through soundfile) recognises the container from the file's header, not its name, so
PCM 16/24/32-bit, float32, WAVE_FORMAT_EXTENSIBLE, RF64 and Ogg/Vorbis files all read the same way.
Files are read in ranges of frames (`read_mono`) or in blocks (`stream_mono`), never more than
asked for, so a long recording does not have to fit in memory: `read_impact_window` gives a
classifier the part of a file of any length it looks at, found in one streaming pass.
"""

from __future__ import annotations

import stat
import struct
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import soundfile as sf

from pipeline.files import special_kind

FRAME_SECONDS = 0.010  # frame length of the impact level measure
BLOCK_FRAMES = 1 << 16  # source frames per block when streaming a file
LENGTH_UNKNOWN = (0, 0xFFFFFFFF)  # data chunk sizes that streaming writers leave in a RIFF header
PLAIN_WAVE_FORMATS = (0x0001, 0x0003, 0xFFFE)  # PCM, IEEE float, extensible: block_align bytes per frame
WHOLE_FILE_SECONDS = 10.0  # `read_impact_window` reads files up to this long whole, as `read_clip` does
WINDOW_MARGIN_S = 0.05  # audio kept on each side of an impact window, so that resampling it is exact inside


class AudioReadError(ValueError):
    """A clip that cannot be used; the message names the file and the reason."""

    def __init__(self, path: Path, reason: str):
        super().__init__(f"{path}: {reason}")
        self.path = Path(path)
        self.reason = reason


@dataclass(frozen=True)
class SourceInfo:
    """What a source file's header says: its rate, channels and length in frames."""

    rate: int
    channels: int
    frames: int

    @property
    def seconds(self) -> float:
        return self.frames / self.rate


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


def truncated(promised: int, held: int, unit: str = "frames") -> str:
    """The reason given for a file that holds less audio than its header promises."""
    return f"truncated: header promises {promised} {unit}, file holds {held}"


def riff_truncation(path: Path) -> str | None:
    """Why a RIFF/RF64 WAVE file is shorter than its `data` chunk says, or None when it is not.

    libsndfile silently reads what is there, which made a cut file look like a short (or silent) clip.
    Other containers are left to `read_mono`, which checks the frames it got against the header.
    """
    size = path.stat().st_size
    with path.open("rb") as handle:
        head = handle.read(12)
        if len(head) < 12 or head[:4] not in (b"RIFF", b"RF64") or head[8:12] != b"WAVE":
            return None
        wide_data_size, format_tag, block_align, position = None, None, 0, 12
        while position + 8 <= size:
            handle.seek(position)
            chunk_id, chunk_size = struct.unpack("<4sI", handle.read(8))
            fields = handle.read(16)
            if chunk_id == b"ds64" and len(fields) == 16:
                wide_data_size = struct.unpack("<QQ", fields)[1]
            elif chunk_id == b"fmt " and len(fields) >= 14:
                format_tag, _, _, _, block_align = struct.unpack("<HHIIH", fields[:14])
            elif chunk_id == b"data":
                if chunk_size == 0xFFFFFFFF and wide_data_size is not None:
                    chunk_size = wide_data_size
                elif chunk_size in LENGTH_UNKNOWN:
                    return None
                held = size - (position + 8)
                if held >= chunk_size:
                    return None
                if format_tag in PLAIN_WAVE_FORMATS and block_align > 0:
                    return truncated(chunk_size // block_align, held // block_align)
                return truncated(chunk_size, held, "bytes of audio")
            position += 8 + chunk_size + (chunk_size & 1)
    return None


def not_a_file(path: Path) -> str | None:
    """Why `path` is not an audio file to open (missing, a folder, a FIFO...), or None when it is a file.

    A FIFO or a device is never opened: reading one could wait for ever.
    """
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        return "file not found"
    except OSError as error:
        return f"cannot be read ({error.strerror})"
    if stat.S_ISDIR(mode):
        return "a folder, not an audio file"
    kind = special_kind(mode)
    return None if kind is None else f"not a regular file ({kind}), so not an audio file"


def probe(path: Path) -> SourceInfo:
    """The header of `path`; a missing, empty, truncated or unreadable file, or one that is not a
    regular file, raises AudioReadError saying which."""
    path = Path(path)
    reason = not_a_file(path)
    if reason is not None:
        raise AudioReadError(path, reason)
    if path.stat().st_size == 0:
        raise AudioReadError(path, "zero-length file")
    reason = riff_truncation(path)
    if reason is not None:
        raise AudioReadError(path, reason)
    try:
        info = sf.info(str(path))
    except (sf.SoundFileError, RuntimeError) as error:
        raise AudioReadError(path, f"corrupt or unsupported audio ({error})") from None
    if info.frames == 0:
        raise AudioReadError(path, "zero-length audio (no frames)")
    return SourceInfo(rate=int(info.samplerate), channels=int(info.channels), frames=int(info.frames))


def to_mono(frames: np.ndarray, path: Path) -> np.ndarray:
    """The channel average of float32 `frames` (frames x channels); NaN or infinite samples are errors."""
    if not np.all(np.isfinite(frames)):
        raise AudioReadError(path, "audio contains NaN or infinite samples")
    return frames.mean(axis=1, dtype=np.float32)


def read_mono(path: Path, info: SourceInfo, start: int, count: int) -> np.ndarray:
    """Source frames [start, start + count) of `path` as mono float32 at the source rate."""
    try:
        with sf.SoundFile(str(path)) as audio_file:
            audio_file.seek(start)
            frames = audio_file.read(count, dtype="float32", always_2d=True)
    except (sf.SoundFileError, RuntimeError) as error:
        raise AudioReadError(path, f"corrupt or unsupported audio ({error})") from None
    if frames.shape[0] < count:
        raise AudioReadError(path, truncated(info.frames, start + frames.shape[0]))
    return to_mono(frames, path)


def stream_mono(path: Path, info: SourceInfo, block_frames: int = BLOCK_FRAMES) -> Iterator[np.ndarray]:
    """The whole of `path` as consecutive mono float32 blocks of `block_frames` (the last may be shorter)."""
    delivered = 0
    try:
        with sf.SoundFile(str(path)) as audio_file:
            for block in audio_file.blocks(blocksize=block_frames, dtype="float32", always_2d=True):
                delivered += block.shape[0]
                yield to_mono(block, path)
    except (sf.SoundFileError, RuntimeError) as error:
        raise AudioReadError(path, f"corrupt or unsupported audio ({error})") from None
    if delivered < info.frames:
        raise AudioReadError(path, truncated(info.frames, delivered))


def resample(audio: np.ndarray, source_rate: int, target_rate: int) -> np.ndarray:
    """Resample mono float32 audio with torchaudio's band-limited sinc interpolation."""
    if source_rate == target_rate:
        return audio.astype(np.float32, copy=False)
    import torch
    import torchaudio.functional as audio_functional

    resampled = audio_functional.resample(torch.from_numpy(audio), source_rate, target_rate)
    return resampled.numpy().astype(np.float32, copy=False)


def read_clip(path: Path, sample_rate: int) -> DecodedClip:
    """Decode all of `path` to mono float32 at `sample_rate` (one clip; `prepare` cuts long recordings).

    Unreadable, empty or truncated files raise AudioReadError before their audio is read.
    """
    path = Path(path)
    info = probe(path)
    mono = read_mono(path, info, 0, info.frames)
    return DecodedClip(
        audio=resample(mono, info.rate, sample_rate),
        sample_rate=sample_rate,
        source_rate=info.rate,
        source_channels=info.channels,
        source_frames=info.frames,
    )


def loudest_frame(path: Path, info: SourceInfo) -> int:
    """The first source frame of the loudest 10 ms of `path`, found block by block."""
    frame = max(1, round(FRAME_SECONDS * info.rate))
    best, best_rms, offset = 0, -1.0, 0
    for block in stream_mono(path, info, frame * max(1, BLOCK_FRAMES // frame)):
        levels = frame_rms(block, frame)
        index = int(np.argmax(levels))
        if levels[index] > best_rms:
            best, best_rms = offset + index * frame, float(levels[index])
        offset += block.size
    return best


def read_impact_window(path: Path, sample_rate: int, seconds: float, pre_onset_s: float) -> DecodedClip:
    """What a classifier of `seconds`-long windows starting `pre_onset_s` before the impact hears of
    `path`, decoded to mono float32 at `sample_rate`.

    A file up to WHOLE_FILE_SECONDS long is read whole (`read_clip`). A longer one is streamed once
    to find its loudest 10 ms, and only the window around it (plus WINDOW_MARGIN_S on each side) is
    read and resampled: memory stays that of one block and one window, whatever the file's length.
    The result describes the whole source file.
    """
    path = Path(path)
    info = probe(path)
    if info.seconds <= WHOLE_FILE_SECONDS:
        return read_clip(path, sample_rate)
    margin = round(WINDOW_MARGIN_S * info.rate)
    start = max(0, loudest_frame(path, info) - round(pre_onset_s * info.rate) - margin)
    count = min(info.frames - start, round(seconds * info.rate) + 2 * margin)
    return DecodedClip(
        audio=resample(read_mono(path, info, start, count), info.rate, sample_rate),
        sample_rate=sample_rate,
        source_rate=info.rate,
        source_channels=info.channels,
        source_frames=info.frames,
    )


def frame_rms(audio: np.ndarray, frame: int) -> np.ndarray:
    """RMS of consecutive `frame`-sample frames of `audio`; the last frame is zero-padded."""
    padded = np.pad(audio.astype(np.float64), (0, (-audio.size) % frame))
    return np.sqrt(np.mean(padded.reshape(-1, frame) ** 2, axis=1))


def impact_level_db(audio: np.ndarray, sample_rate: int) -> float:
    """Loudness of the strongest moment: the largest 10 ms frame RMS, in dB relative to full scale."""
    if audio.size == 0:
        return -np.inf
    peak = float(frame_rms(audio, max(1, round(FRAME_SECONDS * sample_rate))).max())
    return 20.0 * np.log10(peak) if peak > 0 else -np.inf


def write_clip(path: Path, audio: np.ndarray, sample_rate: int) -> None:
    """Store decoded audio as a float32 WAV, the same bytes for the same samples.

    scipy writes plain RIFF chunks; libsndfile would add a PEAK chunk holding the time of writing.
    """
    from scipy.io import wavfile

    path.parent.mkdir(parents=True, exist_ok=True)
    wavfile.write(path, sample_rate, audio.astype(np.float32, copy=False))

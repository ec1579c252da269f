"""Foxglove protobuf messages of the episode record: chat lines, camera frames, impact audio.

Each builder has its inverse here when a reader needs one (`turn_from_log` for the chat), so the
writer and the reader share one description of every encoding. Message timestamps are
simulation time (see pipeline.record.writer on the clocks of a recording).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.RawAudio_pb2 import RawAudio
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from google.protobuf.timestamp_pb2 import Timestamp
from numpy.lib.stride_tricks import sliding_window_view

from pipeline.types import CameraFrame, Turn

_LOG_LEVELS = {"system": Log.WARNING}
SPECTROGRAM_DYNAMIC_RANGE_DB = 80.0
PCM_SCALE = 32767  # float [-1, 1] ↔ 16-bit PCM


def _timestamp(seconds: float) -> Timestamp:
    stamp = Timestamp()
    stamp.FromNanoseconds(round(seconds * 1e9))
    return stamp


def log_message(turn: Turn) -> Log:
    """A chat turn as foxglove.Log: '<speaker>: <text>' (Rerun shows it), speaker in name, round in line."""
    return Log(
        timestamp=_timestamp(turn.sim_time),
        level=_LOG_LEVELS.get(turn.speaker, Log.INFO),
        message=f"{turn.speaker}: {turn.text}",
        name=turn.speaker,
        file="chat",
        line=turn.round,
    )


def turn_from_log(log: Any, sim_time_ns: int) -> Turn:
    """The chat turn of a decoded foxglove.Log written by `log_message`."""
    prefix = f"{log.name}: "
    text = log.message[len(prefix) :] if log.message.startswith(prefix) else log.message
    return Turn(round=int(log.line), speaker=log.name, text=text, sim_time=sim_time_ns / 1e9)


def raw_image(frame: CameraFrame) -> RawImage:
    """An RGB camera frame as foxglove.RawImage (rgb8)."""
    rgb = np.ascontiguousarray(frame.rgb, dtype=np.uint8)
    height, width = rgb.shape[:2]
    return RawImage(
        timestamp=_timestamp(frame.time),
        frame_id=frame.camera,
        width=width,
        height=height,
        encoding="rgb8",
        step=width * 3,
        data=rgb.tobytes(),
    )


def raw_audio(audio: np.ndarray, sample_rate: int, t: float) -> RawAudio:
    """Mono float audio in [-1, 1] as 16-bit PCM foxglove.RawAudio."""
    samples = np.clip(np.asarray(audio, dtype=np.float64).ravel(), -1.0, 1.0)
    pcm = np.round(samples * PCM_SCALE).astype("<i2")
    return RawAudio(
        timestamp=_timestamp(t),
        data=pcm.tobytes(),
        format="pcm-s16",
        sample_rate=sample_rate,
        number_of_channels=1,
    )


def audio_samples(audio: Any) -> np.ndarray:
    """The float samples of a decoded foxglove.RawAudio written by `raw_audio`."""
    return np.frombuffer(audio.data, dtype="<i2").astype(np.float64) / PCM_SCALE


def _spectrogram_db(audio: np.ndarray) -> np.ndarray:
    """Power spectrogram (frequencies × frames) in dB: Hann-windowed 256-sample frames (fewer for
    a shorter clip), each less its mean, with 75% overlap."""
    samples = np.asarray(audio, dtype=np.float64).ravel()
    size = min(256, max(16, samples.size))
    if samples.size < size:
        samples = np.pad(samples, (0, size - samples.size))
    frames = sliding_window_view(samples, size)[:: size - size * 3 // 4]
    frames = (frames - frames.mean(axis=1, keepdims=True)) * np.hanning(size)
    power = np.abs(np.fft.rfft(frames, axis=1).T) ** 2
    return 10.0 * np.log10(power + 1e-12)


def spectrogram_image(audio: np.ndarray, t: float) -> RawImage:
    """The spectrogram as a mono8 image, low frequencies at the bottom, 80 dB of range."""
    power_db = _spectrogram_db(audio)
    top = float(power_db.max())
    scaled = np.clip(
        (power_db - (top - SPECTROGRAM_DYNAMIC_RANGE_DB)) / SPECTROGRAM_DYNAMIC_RANGE_DB, 0.0, 1.0
    )
    image = np.ascontiguousarray(np.flipud(scaled * 255).astype(np.uint8))
    height, width = image.shape
    return RawImage(
        timestamp=_timestamp(t),
        frame_id="spectrogram",
        width=width,
        height=height,
        encoding="mono8",
        step=width,
        data=image.tobytes(),
    )

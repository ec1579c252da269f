"""What the classifier sees: a fixed-length, level-normalised window of the impact, as a log-mel image."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
import torchaudio

from pipeline.audio.reader import FRAME_SECONDS, impact_level_db
from pipeline.params import TrainParams


@dataclass(frozen=True)
class FeatureConfig:
    """Everything that turns audio into the model's input; stored in the checkpoint."""

    sample_rate: int
    clip_seconds: float
    pre_onset_s: float
    n_mels: int
    n_fft: int
    hop_length: int
    f_min_hz: float = 0.0  # checkpoints of format /2 written before these four fields used these values
    window: str = "inside"
    top_db: float = 80.0
    floor: str = "batch"

    @classmethod
    def from_params(cls, sample_rate: int, train: TrainParams) -> FeatureConfig:
        return cls(
            sample_rate=int(sample_rate),
            clip_seconds=train.clip_seconds,
            pre_onset_s=train.pre_onset_s,
            n_mels=train.n_mels,
            n_fft=train.n_fft,
            hop_length=train.hop_length,
            f_min_hz=train.f_min_hz,
            window=train.window,
            top_db=train.top_db,
            floor=train.floor,
        )

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def window_frames(self) -> int:
        return round(self.clip_seconds * self.sample_rate)


def loudest_sample(audio: np.ndarray, sample_rate: int) -> int:
    """Index of the start of the loudest 10 ms frame (the impact)."""
    frame = max(1, round(FRAME_SECONDS * sample_rate))
    padded = np.pad(audio.astype(np.float64), (0, (-audio.size) % frame))
    return int(np.argmax(np.mean(padded.reshape(-1, frame) ** 2, axis=1))) * frame


def fit_window(audio: np.ndarray, config: FeatureConfig) -> np.ndarray:
    """`clip_seconds` of audio starting `pre_onset_s` before the impact, level-normalised.

    With `window` "inside", a window that would run past the clip's end is moved back into it (the
    impact then sits later in it, after more of the clip's lead); with "at_impact" it stays at the
    impact, so where a recording was cut changes nothing but how much of the decay is heard. What
    the clip does not cover is silence; the loudest 10 ms frame is scaled to RMS 1 so that the
    classifier hears timbre, not how hard the object was hit.
    """
    length = config.window_frames
    start = loudest_sample(audio, config.sample_rate) - round(config.pre_onset_s * config.sample_rate)
    if config.window == "at_impact":
        audio = audio[max(start, 0) : max(start, 0) + length]
    elif audio.size > length:
        start = min(max(start, 0), audio.size - length)
        audio = audio[start : start + length]
    window = np.zeros(length, dtype=np.float32)
    window[: audio.size] = audio
    level = impact_level_db(window, config.sample_rate)
    if np.isfinite(level):
        window /= np.float32(10 ** (level / 20))
    return window


class LogMel(torch.nn.Module):
    """Waveform batch (B, T) -> log-mel batch (B, 1, n_mels, frames) in dB, `top_db` dynamic range.

    With `floor` "clip" the range is counted from each clip's own maximum, so a clip's input does
    not depend on the clips batched with it; "batch" counts it from the whole batch's maximum (how
    models before it were trained: an input then depended on its batch).
    """

    def __init__(self, config: FeatureConfig):
        super().__init__()
        self.mel = torchaudio.transforms.MelSpectrogram(
            sample_rate=config.sample_rate,
            n_fft=config.n_fft,
            hop_length=config.hop_length,
            n_mels=config.n_mels,
            f_min=config.f_min_hz,
        )
        self.to_db = torchaudio.transforms.AmplitudeToDB(stype="power", top_db=config.top_db)
        self.per_clip = config.floor == "clip"

    def forward(self, waveforms: torch.Tensor) -> torch.Tensor:
        power = self.mel(waveforms)
        if self.per_clip:  # a 4-D input gets one cut-off per clip
            return self.to_db(power.unsqueeze(1))
        return self.to_db(power).unsqueeze(1)

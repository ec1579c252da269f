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

    @classmethod
    def from_params(cls, sample_rate: int, train: TrainParams) -> FeatureConfig:
        return cls(
            sample_rate=int(sample_rate),
            clip_seconds=train.clip_seconds,
            pre_onset_s=train.pre_onset_s,
            n_mels=train.n_mels,
            n_fft=train.n_fft,
            hop_length=train.hop_length,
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

    Shorter clips are padded with silence at the end; the loudest 10 ms frame is scaled to RMS 1 so
    that the classifier hears timbre, not how hard the object was hit.
    """
    length = config.window_frames
    if audio.size > length:
        start = loudest_sample(audio, config.sample_rate) - round(config.pre_onset_s * config.sample_rate)
        start = min(max(start, 0), audio.size - length)
        audio = audio[start : start + length]
    window = np.zeros(length, dtype=np.float32)
    window[: audio.size] = audio
    level = impact_level_db(window, config.sample_rate)
    if np.isfinite(level):
        window /= np.float32(10 ** (level / 20))
    return window


class LogMel(torch.nn.Module):
    """Waveform batch (B, T) -> log-mel batch (B, 1, n_mels, frames) in dB, 80 dB dynamic range."""

    def __init__(self, config: FeatureConfig):
        super().__init__()
        self.mel = torchaudio.transforms.MelSpectrogram(
            sample_rate=config.sample_rate,
            n_fft=config.n_fft,
            hop_length=config.hop_length,
            n_mels=config.n_mels,
        )
        self.to_db = torchaudio.transforms.AmplitudeToDB(stype="power", top_db=80.0)

    def forward(self, waveforms: torch.Tensor) -> torch.Tensor:
        return self.to_db(self.mel(waveforms)).unsqueeze(1)

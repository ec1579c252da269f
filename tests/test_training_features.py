"""The classifier's input window: where it sits on the impact, and its level."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pipeline.params import TrainParams
from training.features import FeatureConfig, fit_window

RATE = 16000


def clip_with_impact_at(seconds: float, length: float) -> np.ndarray:
    t = np.arange(round(length * RATE)) / RATE
    decay = np.where(t >= seconds, np.exp(-20 * (t - seconds)), 0.0)
    return (0.2 * decay * np.sin(2 * np.pi * 1500 * t) + 1e-4 * np.sin(2 * np.pi * 90 * t)).astype(np.float32)


@pytest.mark.parametrize("window", ["inside", "at_impact"])
def test_the_window_starts_before_the_impact_when_the_clip_is_long_enough(window):
    config = FeatureConfig.from_params(RATE, dataclasses.replace(TrainParams(), window=window))
    audio = clip_with_impact_at(0.1, 0.8)
    fitted = fit_window(audio, config)
    assert fitted.size == round(0.4 * RATE)
    onset = np.flatnonzero(np.abs(fitted) > 0.05 * np.abs(fitted).max())[0] / RATE
    assert onset == pytest.approx(config.pre_onset_s, abs=0.011)


def test_a_clip_cut_soon_after_its_impact_keeps_the_impact_in_place_only_at_impact():
    audio = clip_with_impact_at(0.35, 0.5)  # 0.15 s after the impact, in a clip longer than the window
    for window, onset_s in (("inside", 0.35 - 0.1), ("at_impact", 0.02)):
        config = FeatureConfig.from_params(RATE, dataclasses.replace(TrainParams(), window=window))
        fitted = fit_window(audio, config)
        onset = np.flatnonzero(np.abs(fitted) > 0.05 * np.abs(fitted).max())[0] / RATE
        assert onset == pytest.approx(onset_s, abs=0.011), window
    assert not fitted[round(0.18 * RATE) :].any()  # at_impact: silence where the clip had ended

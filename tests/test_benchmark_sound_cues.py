"""`python -m benchmarks.sound_cues`: the recording properties of clips, measured as the network
hears them, and a classifier that sees only those properties."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import soundfile as sf

from benchmarks.sound_cues import VISIBLE, clip_cues, cue_only_accuracy, read_cues
from pipeline.params import load_params
from training.features import FeatureConfig

RATE = 48_000


def write_clip(path: Path, seconds: float, impact_s: float, floor_db: float, seed: int) -> None:
    """A stereo clip: white background `floor_db` below a decaying 2 kHz impact at `impact_s`."""
    rng = np.random.default_rng(seed)
    t = np.arange(round(seconds * RATE)) / RATE
    after = np.clip(t - impact_s, 0, None)
    impact = np.where(t >= impact_s, np.sin(2 * np.pi * 2000 * after) * np.exp(-after / 0.03), 0.0)
    audio = 0.5 * impact + 0.5 * 10 ** (floor_db / 20) * rng.standard_normal(t.size)
    path.parent.mkdir(parents=True, exist_ok=True)
    sf.write(path, np.stack([audio, audio], axis=1), RATE, subtype="PCM_16")


@pytest.fixture
def features() -> FeatureConfig:
    params = load_params(Path("params.yaml"))
    return FeatureConfig.from_params(params.audio.sample_rate, params.train)


def test_a_clips_floor_impact_and_padding_are_measured_as_written(tmp_path: Path, features: FeatureConfig):
    quiet = tmp_path / "a" / "quiet.wav"
    noisy = tmp_path / "a" / "noisy.wav"
    write_clip(quiet, seconds=0.6, impact_s=0.1, floor_db=-50, seed=1)
    write_clip(noisy, seconds=0.3, impact_s=0.2, floor_db=-15, seed=2)
    quiet_cues, noisy_cues = (clip_cues(path, "a", features) for path in (quiet, noisy))

    assert quiet_cues.rate == RATE and quiet_cues.seconds == pytest.approx(0.6)
    assert quiet_cues.lr_correlation == pytest.approx(1.0)
    assert quiet_cues.impact_s == pytest.approx(0.1, abs=0.011)
    assert noisy_cues.impact_s == pytest.approx(0.2, abs=0.011)
    assert quiet_cues.floor_db < noisy_cues.floor_db - 25  # 35 dB apart as written
    assert quiet_cues.padded == 0.0  # 0.4 s from 20 ms before 0.1 s fits in 0.6 s
    # the window runs from 0.18 s to 0.58 s of a 0.3 s clip: 0.28 s of 0.4 s lies beyond its end
    assert noisy_cues.padded == pytest.approx(0.7, abs=0.03)


def test_a_material_told_by_its_floor_alone_is_found_by_the_cue_only_classifier(
    tmp_path: Path, features: FeatureConfig
):
    for index in range(6):
        write_clip(tmp_path / "glass" / f"Clip_{index}.wav", 0.6, 0.1, floor_db=-15 - index, seed=index)
        write_clip(tmp_path / "metal" / f"Clip_{index}.wav", 0.6, 0.1, floor_db=-60 - index, seed=10 + index)
    cues = read_cues(tmp_path, ["glass", "metal"], features)

    accuracy, predicted = cue_only_accuracy(cues, ("floor_db",))
    assert accuracy == 1.0 and list(predicted) == [c.material for c in cues]
    shuffled = [c.__class__(**{**c.__dict__, "floor_db": -30.0}) for c in cues]
    assert cue_only_accuracy(shuffled, ("floor_db",))[0] <= 0.5  # a constant cue tells nothing
    assert set(VISIBLE) <= set(cues[0].__dict__)


def test_a_source_without_clips_is_an_error_naming_it(tmp_path: Path, features: FeatureConfig):
    with pytest.raises(FileNotFoundError, match=str(tmp_path)):
        read_cues(tmp_path, ["glass"], features)

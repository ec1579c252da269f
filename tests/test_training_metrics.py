"""How the report reads the sound accuracy: the cross-validated p and its interval from metrics/sound.json."""

from __future__ import annotations

import json

import pytest

from eval.source import read_sound_accuracy
from eval.stats import SoundAccuracy, sound_only_success
from training.evaluation import accuracy_interval


def test_the_cross_validated_accuracy_and_interval_are_read(tmp_path):
    path = tmp_path / "sound.json"
    low, high = accuracy_interval(62 / 64, 64)
    path.write_text(
        json.dumps({"cv_accuracy": 62 / 64, "cv_ci_low": low, "cv_ci_high": high, "test_accuracy": 1.0})
    )
    accuracy = read_sound_accuracy(path)
    assert accuracy == SoundAccuracy(p=62 / 64, ci_low=low, ci_high=high)
    assert 0.89 < low < 62 / 64 < high < 0.995  # Wilson 95% on 64 clips
    rate, rate_low, rate_high = accuracy.sound_only()
    assert rate == pytest.approx(sound_only_success(62 / 64))
    assert rate_low == pytest.approx(sound_only_success(low)) and rate_low < rate < rate_high
    assert read_sound_accuracy(tmp_path / "absent.json") is None


def test_metrics_without_cross_validation_are_an_error_naming_the_file_and_keys(tmp_path):
    path = tmp_path / "sound.json"
    path.write_text(json.dumps({"test_accuracy": 1.0, "val_accuracy": 1.0}))
    with pytest.raises(
        ValueError, match=r"sound\.json: needs numeric top-level cv_accuracy, cv_ci_low, cv_ci_high"
    ):
        read_sound_accuracy(path)
    path.write_text(json.dumps({"cv_accuracy": 0.9, "cv_ci_low": 0.95, "cv_ci_high": 0.99}))
    with pytest.raises(ValueError, match=r"sound\.json: sound accuracy needs 0 <= ci_low <= p"):
        read_sound_accuracy(path)


def test_repeats_do_not_narrow_the_interval():
    assert accuracy_interval(1.0, 16) == pytest.approx((0.806, 1.0), abs=1e-3)  # the old 16-clip test split
    assert accuracy_interval(1.0, 64)[0] > accuracy_interval(1.0, 16)[0]


def test_a_perfect_or_null_accuracy_lies_inside_its_interval():
    for n_clips in (10, 13, 25, 64):  # sizes where the Wilson formula rounds an end past p
        for accuracy in (0.0, 1.0):
            low, high = accuracy_interval(accuracy, n_clips)
            assert SoundAccuracy(accuracy, low, high).p == accuracy

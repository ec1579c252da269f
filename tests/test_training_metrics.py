"""How the report reads the sound accuracy: the test p, its interval and its counts from
metrics/sound.json (`matcha test-sound`)."""

from __future__ import annotations

import json

import pytest

from eval.source import read_sound_accuracy
from eval.stats import SoundAccuracy, sound_only_success
from pipeline.stats import wilson_interval
from training.evaluation import accuracy_interval


def test_the_test_accuracy_its_interval_and_counts_are_read(tmp_path):
    path = tmp_path / "sound.json"
    low, high = wilson_interval(13, 15)
    headline = {"test_accuracy": 13 / 15, "test_ci_low": low, "test_ci_high": high}
    path.write_text(json.dumps({**headline, "test_correct": 13, "test_clips": 15, "cv_accuracy": 1.0}))
    accuracy = read_sound_accuracy(path)
    assert accuracy == SoundAccuracy(p=13 / 15, ci_low=low, ci_high=high, correct=13, clips=15)
    assert 0.6 < low < 13 / 15 < high < 0.97  # Wilson 95% on 15 clips
    rate, rate_low, rate_high = accuracy.sound_only()
    assert rate == pytest.approx(sound_only_success(13 / 15))  # at the test p, not the cross-validated one
    assert rate_low == pytest.approx(sound_only_success(low)) and rate_low < rate < rate_high
    assert read_sound_accuracy(tmp_path / "absent.json") is None


def test_metrics_without_the_test_score_are_an_error_naming_the_file_and_keys(tmp_path):
    path = tmp_path / "sound.json"
    path.write_text(json.dumps({"cv_accuracy": 1.0, "cv_ci_low": 0.9, "cv_ci_high": 1.0}))
    with pytest.raises(
        ValueError,
        match=r"sound\.json: needs numeric top-level test_accuracy, test_ci_low, test_ci_high, test_correct, "
        r"test_clips .*re-run `dvc repro test-sound`",
    ):
        read_sound_accuracy(path)
    headline = {"test_accuracy": 0.9, "test_ci_low": 0.95, "test_ci_high": 0.99, "test_correct": 9}
    path.write_text(json.dumps({**headline, "test_clips": 10}))
    with pytest.raises(ValueError, match=r"sound\.json: sound accuracy needs 0 <= ci_low <= p"):
        read_sound_accuracy(path)
    path.write_text(json.dumps({**headline, "test_ci_low": 0.5, "test_clips": 15}))
    with pytest.raises(ValueError, match=r"sound\.json: sound accuracy p = 0.9 is not 9 correct of 15 clips"):
        read_sound_accuracy(path)


def test_repeats_do_not_narrow_the_interval():
    assert accuracy_interval(1.0, 16) == pytest.approx((0.806, 1.0), abs=1e-3)  # the old 16-clip test split
    assert accuracy_interval(1.0, 64)[0] > accuracy_interval(1.0, 16)[0]


def test_a_perfect_or_null_accuracy_lies_inside_its_interval():
    for n_clips in (10, 13, 25, 64):  # sizes where the Wilson formula rounds an end past p
        for accuracy in (0.0, 1.0):
            low, high = accuracy_interval(accuracy, n_clips)
            assert SoundAccuracy(accuracy, low, high, round(accuracy * n_clips), n_clips).p == accuracy

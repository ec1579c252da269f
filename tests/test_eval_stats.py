"""Wilson intervals and the paper's baselines against hand-computed values."""

from __future__ import annotations

import math

import pytest

from eval.stats import CHANCE_SUCCESS, sound_only_success
from pipeline.stats import wilson_interval


@pytest.mark.parametrize(
    ("successes", "trials", "low", "high"),
    [
        # Wilson 95% bounds, z = 1.96, from (p + z²/2n ± z·sqrt(p(1-p)/n + z²/4n²)) / (1 + z²/n)
        (0, 10, 0.0, 0.2775),
        (10, 10, 0.7225, 1.0),
        (5, 10, 0.2366, 0.7634),
        (45, 50, 0.7864, 0.9565),
        (1, 3, 0.0615, 0.7923),
    ],
)
def test_wilson_interval_matches_hand_computed_bounds(successes, trials, low, high):
    got_low, got_high = wilson_interval(successes, trials)
    assert got_low == pytest.approx(low, abs=5e-5)
    assert got_high == pytest.approx(high, abs=5e-5)


def test_wilson_interval_without_trials_is_undefined():
    assert all(math.isnan(bound) for bound in wilson_interval(0, 0))


@pytest.mark.parametrize(("successes", "trials"), [(3, 2), (-1, 4), (1, -1)])
def test_wilson_interval_rejects_impossible_counts(successes, trials):
    with pytest.raises(ValueError, match="successes <= trials"):
        wilson_interval(successes, trials)


def test_sound_only_baseline_reproduces_the_papers_figure():
    # the paper: 1/3·p + 2/3·p² = 89.18% at p = 93.33%
    assert sound_only_success(0.9333) == pytest.approx(0.8918, abs=5e-5)


@pytest.mark.parametrize(("accuracy", "expected"), [(0.0, 0.0), (1.0, 1.0), (0.5, 1 / 3), (0.9, 0.84)])
def test_sound_only_baseline_formula(accuracy, expected):
    assert sound_only_success(accuracy) == pytest.approx(expected)


def test_sound_only_baseline_rejects_a_percentage():
    with pytest.raises(ValueError, match="fraction"):
        sound_only_success(93.33)


def test_chance_is_one_in_three():
    assert abs(CHANCE_SUCCESS - 0.3333) < 1e-4

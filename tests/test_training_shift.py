"""The session-shift evaluation and the acoustics under it: each shift does what it says, the same
seed gives the same shifted clips, and the background really comes from another material."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import signal

from pipeline.audio.acoustics import (
    background_level_db,
    background_spectrum,
    biquad,
    coloured_noise,
    impact_start,
    room_impulse,
    spectral_gate,
)
from pipeline.audio.reader import impact_level_db
from pipeline.params import ShiftParams
from training.shift import (
    CONDITIONS,
    SESSION,
    SHIFTS,
    Background,
    ShiftContext,
    ShiftedClips,
    shift_rng,
    shifted,
)

RATE = 16000


def knock(hz: float, noise_db: float, seconds: float = 0.6, onset: float = 0.1, seed: int = 0) -> np.ndarray:
    """A decaying tone over white noise `noise_db` below the tone's peak."""
    t = np.arange(round(seconds * RATE)) / RATE
    tone = 0.5 * np.where(t >= onset, np.exp(-10 * (t - onset)), 0.0) * np.sin(2 * np.pi * hz * t)
    noise = np.random.default_rng(seed).normal(0, 0.5 * 10 ** (noise_db / 20) / np.sqrt(2), t.size)
    return (tone + noise).astype(np.float32)


def context(**ranges) -> ShiftContext:
    quiet, noisy = knock(2000, -90), knock(5000, -25, seed=1)
    backgrounds = {"metal": [Background.of(quiet, RATE)], "glass": [Background.of(noisy, RATE)]}
    return ShiftContext(RATE, ShiftParams(**ranges), backgrounds)


def test_coloured_noise_follows_the_spectrum_it_is_given():
    rng = np.random.default_rng(0)
    bins = np.linspace(0, 1, 257)
    noise = coloured_noise(np.where(bins < 0.25, 1.0, 1e-4), 4 * RATE, rng)  # power below 2 kHz only
    assert noise.std() == pytest.approx(1.0, rel=1e-3)
    freqs, power = signal.welch(noise, RATE, nperseg=512)
    assert power[freqs < 1500].mean() > 1000 * power[freqs > 3000].mean()


def test_background_level_and_spectral_gate():
    noisy = knock(1000, -30)
    assert background_level_db(noisy, RATE) == pytest.approx(-30, abs=2)  # noise RMS vs the tone's
    cleaner = spectral_gate(noisy, -20)
    assert background_level_db(cleaner, RATE) < background_level_db(noisy, RATE) - 6
    assert impact_level_db(cleaner, RATE) == pytest.approx(impact_level_db(noisy, RATE), abs=0.5)
    assert background_spectrum(noisy).shape == (257,)


def test_room_impulse_has_the_drawn_direct_to_reverberant_ratio():
    response = room_impulse(RATE, 0.3, 6.0, np.random.default_rng(2))
    assert response[0] == 1.0
    assert 10 * np.log10(1.0 / np.sum(response[1:] ** 2)) == pytest.approx(6.0, abs=1e-6)
    assert response.size == pytest.approx(0.45 * RATE, abs=0.006 * RATE)


def test_biquads_boost_where_they_should():
    for kind, hz, where in (("low_shelf", 300, 50), ("high_shelf", 3000, 7000), ("peak", 1000, 1000)):
        _, response = signal.sosfreqz(
            biquad(kind, RATE, hz, 6.0, 1.0), worN=[where, 4000 if kind != "high_shelf" else 100], fs=RATE
        )
        boost, elsewhere = 20 * np.log10(np.abs(response))
        assert boost == pytest.approx(6.0, abs=0.5) and abs(elsewhere) < 1.5


def test_background_shift_brings_another_materials_noise_floor():
    ctx = context(background_db=(0.0, 0.0))
    quiet = knock(2000, -90)
    swapped = SHIFTS["background"](quiet, "metal", np.random.default_rng(3), ctx)  # the only donor: glass
    donor = ctx.backgrounds["glass"][0].relative_db
    assert background_level_db(swapped, RATE) == pytest.approx(donor, abs=3)
    assert background_level_db(quiet, RATE) < donor - 30


def test_position_and_length_move_and_cut_the_clip():
    audio = knock(2000, -60, onset=0.1)
    ctx = context(lead_s=(0.25, 0.25), clip_s=(0.3, 0.3))
    moved = SHIFTS["position"](audio, "metal", np.random.default_rng(4), ctx)
    assert impact_start(moved, RATE) == pytest.approx(
        0.25 * RATE + impact_start(audio, RATE) - round(0.1 * RATE), abs=0.011 * RATE
    )
    assert SHIFTS["length"](audio, "metal", np.random.default_rng(5), ctx).size == round(0.3 * RATE)
    ctx = context(clip_s=(0.9, 0.9))
    longer = SHIFTS["length"](audio, "metal", np.random.default_rng(5), ctx)
    assert longer.size == round(0.9 * RATE) and np.array_equal(longer[: audio.size], audio)


def test_gain_clips_at_full_scale():
    loud = SHIFTS["gain"](
        knock(2000, -60) * 1.5, "metal", np.random.default_rng(6), context(gain_db=(6.0, 6.0))
    )
    assert np.abs(loud).max() == 1.0


def test_shifted_clips_are_the_same_for_every_model_and_differ_by_version():
    clips = [knock(2000, -80), knock(5000, -25, seed=1), knock(3000, -40, seed=2)]
    made = [
        ShiftedClips.of(
            clips, ["metal", "glass", "metal"], ["a", "b", "c"], RATE, ShiftParams(versions=2), seed=7
        )
        for _ in range(2)
    ]
    assert set(made[0].versions) == set(CONDITIONS) and CONDITIONS[0] == SESSION
    for condition in CONDITIONS:
        for first, second in zip(made[0].versions[condition], made[1].versions[condition], strict=True):
            assert all(np.array_equal(x, y) for x, y in zip(first, second, strict=True))
            assert first[0].size != first[1].size or not np.array_equal(first[0], first[1])
    one = shifted(clips[0], "metal", "eq+gain", shift_rng(7, "a", 0, "eq+gain"), context())
    assert one.size == clips[0].size and one.dtype == np.float32

"""Stage `augment`: seeded copies of every train and val clip with the paper's tricks and a few more.

Every train and val clip is copied so that each cross-validation fold can train on the copies of its
own training clips; a model only ever sees copies of clips it trains on (the final model: the train
split's). A test clip is neither read nor copied.

Each transform has a probability `p` and ranges in params.yaml (`augment`); they run in the order of
`TRANSFORMS`, noise last so that its SNR refers to the finished signal. A copy's generator is seeded
from (seed, clip id, copy number), so re-running gives the same bytes and adding a clip leaves the
other copies unchanged.
"""

from __future__ import annotations

import json
import shutil
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from scipy import signal
from tqdm import tqdm

from pipeline.audio.acoustics import (
    NOISE_FFT,
    at_level,
    biquad,
    coloured_noise,
    equalise,
    reverberate,
    room_impulse,
    spectral_gate,
)
from pipeline.audio.manifest import load_decoded, read_decoded
from pipeline.audio.reader import resample, write_clip
from pipeline.params import (
    AugmentParams,
    BackgroundNoise,
    BandFilter,
    Equaliser,
    Gain,
    Noise,
    Polarity,
    RandomCrop,
    Reverb,
    Speed,
    TimeShift,
)

AUGMENTED_FILE = "augmented.parquet"
AUGMENTED_FOLDER = "augmented"
AUGMENTED_COLUMNS = ("aug_id", "source_clip_id", "material", "group", "copy", "n_frames", "augmentations")
SPEED_STEP_HZ = 100  # speed factors are rounded so that resampling works with a short filter

Applied = tuple[np.ndarray, dict[str, Any]]  # the new audio and the values drawn
Transform = Callable[[np.ndarray, int, Any, np.random.Generator], Applied]


def uniform(rng: np.random.Generator, bounds: tuple[float, float] | list[float]) -> float:
    low, high = bounds
    return float(rng.uniform(low, high))


def speed(audio: np.ndarray, rate: int, cfg: Speed, rng: np.random.Generator) -> Applied:
    """Play faster or slower (speed and pitch change together), like a small change of impact."""
    played_rate = round(rate * uniform(rng, cfg.factor) / SPEED_STEP_HZ) * SPEED_STEP_HZ
    return resample(audio, played_rate, rate), {"factor": played_rate / rate}


def time_shift(audio: np.ndarray, rate: int, cfg: TimeShift, rng: np.random.Generator) -> Applied:
    """Delay (positive) or advance (negative) the clip, filling with silence; length unchanged."""
    shift = round(uniform(rng, [-cfg.max_s, cfg.max_s]) * rate)
    shift = max(1 - audio.size, min(audio.size - 1, shift))
    shifted = np.zeros_like(audio)
    if shift >= 0:
        shifted[shift:] = audio[: audio.size - shift]
    else:
        shifted[:shift] = audio[-shift:]
    return shifted, {"shift_s": shift / rate}


def random_crop(audio: np.ndarray, rate: int, cfg: RandomCrop, rng: np.random.Generator) -> Applied:
    """Keep a random contiguous part holding `min_fraction` to all of the clip."""
    length = max(1, round(audio.size * uniform(rng, [cfg.min_fraction, 1.0])))
    start = int(rng.integers(0, audio.size - length + 1))
    return audio[start : start + length].copy(), {"start_s": start / rate, "length_s": length / rate}


def band_filter(audio: np.ndarray, rate: int, cfg: BandFilter, rng: np.random.Generator) -> Applied:
    """Second-order Butterworth band-pass between `low_hz` and `high_hz`."""
    low_hz, high_hz = uniform(rng, cfg.low_hz), uniform(rng, cfg.high_hz)
    if not 0 < low_hz < high_hz < rate / 2:
        raise ValueError(
            f"augment.band_filter needs 0 < low_hz < high_hz < {rate / 2} Hz; drew {low_hz}, {high_hz}"
        )
    sections = signal.butter(2, [low_hz, high_hz], btype="bandpass", fs=rate, output="sos")
    return signal.sosfilt(sections, audio).astype(np.float32), {"low_hz": low_hz, "high_hz": high_hz}


def reverb(audio: np.ndarray, rate: int, cfg: Reverb, rng: np.random.Generator) -> Applied:
    """Play the clip in a synthetic room (cut to its own length)."""
    rt60_s, drr_db = uniform(rng, cfg.rt60_s), uniform(rng, cfg.drr_db)
    return reverberate(audio, room_impulse(rate, rt60_s, drr_db, rng)), {"rt60_s": rt60_s, "drr_db": drr_db}


def equaliser(audio: np.ndarray, rate: int, cfg: Equaliser, rng: np.random.Generator) -> Applied:
    """Another microphone: a low shelf, a high shelf and a peak, each within ± `db`."""
    values = {
        "low_hz": uniform(rng, [80, 400]),
        "low_db": uniform(rng, [-cfg.db, cfg.db]),
        "high_hz": uniform(rng, [2000, 6000]),
        "high_db": uniform(rng, [-cfg.db, cfg.db]),
        "peak_hz": uniform(rng, [300, 5000]),
        "peak_db": uniform(rng, [-cfg.db, cfg.db]),
        "peak_q": uniform(rng, [0.7, 2.0]),
    }
    sections = [
        biquad("low_shelf", rate, values["low_hz"], values["low_db"]),
        biquad("high_shelf", rate, values["high_hz"], values["high_db"]),
        biquad("peak", rate, values["peak_hz"], values["peak_db"], values["peak_q"]),
    ]
    return equalise(audio, sections), values


def background(audio: np.ndarray, rate: int, cfg: BackgroundNoise, rng: np.random.Generator) -> Applied:
    """Swap the noise floor: the clip's own background attenuated, then coloured noise added."""
    slope, relative_db = uniform(rng, cfg.slope_db), uniform(rng, cfg.relative_db)
    hz = np.maximum(np.linspace(0.0, rate / 2, NOISE_FFT // 2 + 1), 50.0)
    noise = coloured_noise((hz / 1000.0) ** (slope / (10 * np.log10(2))), audio.size, rng)
    quieter = spectral_gate(audio, cfg.denoise_db) if cfg.denoise_db < 0 else audio
    return quieter + at_level(noise, audio, rate, relative_db), {
        "slope_db": slope,
        "relative_db": relative_db,
    }


def gain(audio: np.ndarray, rate: int, cfg: Gain, rng: np.random.Generator) -> Applied:
    """Scale the level by a number of decibels."""
    db = uniform(rng, cfg.db)
    return audio * np.float32(10 ** (db / 20)), {"db": db}


def polarity(audio: np.ndarray, rate: int, cfg: Polarity, rng: np.random.Generator) -> Applied:
    """Invert the waveform."""
    return -audio, {}


def noise(audio: np.ndarray, rate: int, cfg: Noise, rng: np.random.Generator) -> Applied:
    """Add white Gaussian noise at a signal-to-noise ratio drawn in `snr_db`."""
    snr_db = uniform(rng, cfg.snr_db)
    signal_power = float(np.mean(audio.astype(np.float64) ** 2))
    sigma = np.sqrt(signal_power / 10 ** (snr_db / 10))
    return audio + rng.normal(0.0, sigma, audio.size).astype(np.float32), {"snr_db": snr_db}


TRANSFORMS: dict[str, Transform] = {
    "speed": speed,
    "time_shift": time_shift,
    "random_crop": random_crop,
    "reverb": reverb,
    "band_filter": band_filter,
    "equaliser": equaliser,
    "background": background,
    "gain": gain,
    "polarity": polarity,
    "noise": noise,
}


def copy_rng(seed: int, clip_id: str, copy: int) -> np.random.Generator:
    """The generator of one augmented copy."""
    return np.random.default_rng([seed, zlib.crc32(clip_id.encode()), copy])


def augment_clip(
    audio: np.ndarray, rate: int, config: AugmentParams, rng: np.random.Generator
) -> tuple[np.ndarray, list[dict[str, Any]]]:
    """One augmented copy of `audio` and the transforms applied, in order, with their drawn values."""
    applied: list[dict[str, Any]] = []
    for name, transform in TRANSFORMS.items():
        cfg = getattr(config, name)
        if cfg is None or rng.random() >= cfg.p:
            continue
        audio, values = transform(audio, rate, cfg, rng)
        applied.append({"transform": name, **values})
    return np.clip(audio, -1.0, 1.0).astype(np.float32), applied


def augment_dataset(
    manifest: pd.DataFrame, dataset_dir: Path, config: AugmentParams, rate: int, seed: int
) -> pd.DataFrame:
    """Write `augment.copies` copies of every train and val clip of the manifest (a test clip is
    never read: nothing trains on it) and return the augmented manifest."""
    copies = config.copies
    out_dir = dataset_dir / AUGMENTED_FOLDER
    shutil.rmtree(out_dir, ignore_errors=True)
    out_dir.mkdir(parents=True)
    rows = []
    trained = manifest[manifest["split"] != "test"]
    for clip in tqdm(trained.itertuples(index=False), total=len(trained), desc="augment: clips", unit="clip"):
        source = load_decoded(dataset_dir, clip.clip_id)
        for copy in range(copies):
            audio, applied = augment_clip(source, rate, config, copy_rng(seed, clip.clip_id, copy))
            aug_id = f"{clip.clip_id}-aug{copy:02d}"
            write_clip(out_dir / f"{aug_id}.wav", audio, rate)
            rows.append(
                {
                    "aug_id": aug_id,
                    "source_clip_id": clip.clip_id,
                    "material": clip.material,
                    "group": clip.group,
                    "copy": copy,
                    "n_frames": int(audio.size),
                    "augmentations": json.dumps(applied),
                }
            )
    augmented = pd.DataFrame(rows, columns=list(AUGMENTED_COLUMNS))
    augmented.to_parquet(dataset_dir / AUGMENTED_FILE, index=False)
    return augmented


def load_augmented(dataset_dir: Path, aug_id: str) -> np.ndarray:
    """One augmented copy (mono float32 at the project rate)."""
    return read_decoded(dataset_dir / AUGMENTED_FOLDER / f"{aug_id}.wav")

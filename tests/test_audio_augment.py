"""Stage augment: every train and val clip, N copies, the same bytes on re-run, parameters recorded
faithfully; a test clip is never read."""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pandas as pd
import pytest
from helpers_audio import project_params, seeded_split, write_source

from pipeline.audio.acoustics import background_level_db
from pipeline.audio.augment import augment_clip, augment_dataset, load_augmented
from pipeline.audio.prepare import prepare_dataset
from pipeline.audio.sources import SourceFolders
from pipeline.params import (
    AugmentParams,
    BackgroundNoise,
    BandFilter,
    Equaliser,
    Gain,
    Noise,
    ParamsError,
    Polarity,
    RandomCrop,
    Reverb,
    Speed,
    TimeShift,
    params_from_mapping,
)

RATE = 16000
TRANSFORM_TYPES = {
    "time_shift": TimeShift,
    "random_crop": RandomCrop,
    "noise": Noise,
    "gain": Gain,
    "polarity": Polarity,
    "band_filter": BandFilter,
    "speed": Speed,
    "reverb": Reverb,
    "equaliser": Equaliser,
    "background": BackgroundNoise,
}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    params = seeded_split(project_params())
    out = tmp_path_factory.mktemp("augment") / "dataset"
    source = write_source(out.parent / "src")
    manifest = prepare_dataset(
        SourceFolders(source), out, params.audio, params.split, 3, skip_bad=False
    ).manifest
    return out, manifest


def only(name: str, **cfg) -> AugmentParams:
    """One copy with one transform, always applied."""
    return AugmentParams(copies=1, **{name: TRANSFORM_TYPES[name](p=1.0, **cfg)})


def test_copies_of_every_train_and_val_clip_recorded_with_their_source_and_no_test_clip_read(
    dataset, tmp_path
):
    source, manifest = dataset
    out = tmp_path / "dataset"
    shutil.copytree(source, out)
    tested = manifest.loc[manifest["split"] == "test", "clip_id"]
    for clip_id in tested:
        (out / "clips" / f"{clip_id}.wav").unlink()  # a test clip read would be a FileNotFoundError
    config = dataclasses.replace(project_params().augment, copies=3)
    augmented = augment_dataset(manifest, out, config, RATE, seed=11)
    trained = manifest[manifest["split"] != "test"]
    assert set(augmented["source_clip_id"]) == set(trained["clip_id"])
    assert set(manifest["split"]) == {"train", "val", "test"} and len(tested) > 0
    assert len(augmented) == 3 * len(trained)
    assert augmented.groupby("source_clip_id")["copy"].apply(lambda copies: sorted(copies) == [0, 1, 2]).all()
    stored = pd.read_parquet(out / "augmented.parquet")
    pd.testing.assert_frame_equal(stored, augmented)
    sources = manifest.set_index("clip_id")
    for row in augmented.itertuples():
        assert row.material == sources.loc[row.source_clip_id, "material"]
        assert row.group == sources.loc[row.source_clip_id, "group"]
        assert load_augmented(out, row.aug_id).size == row.n_frames
        for step in json.loads(row.augmentations):
            assert step["transform"] in TRANSFORM_TYPES


def test_rerun_gives_the_same_bytes_and_another_seed_does_not(dataset):
    out, manifest = dataset
    config = project_params().augment
    augment_dataset(manifest, out, config, RATE, seed=5)
    files = sorted((out / "augmented").iterdir())
    first = {path.name: path.read_bytes() for path in files}
    table = (out / "augmented.parquet").read_bytes()
    augment_dataset(manifest, out, config, RATE, seed=5)
    assert {path.name: path.read_bytes() for path in sorted((out / "augmented").iterdir())} == first
    assert (out / "augmented.parquet").read_bytes() == table
    augment_dataset(manifest, out, config, RATE, seed=6)
    assert (out / "augmented.parquet").read_bytes() != table


def impulse_clip() -> np.ndarray:
    t = np.arange(8000) / RATE
    return (0.3 * np.sin(2 * np.pi * 1000 * t) * np.exp(-8 * t)).astype(np.float32)


def test_gain_and_polarity_apply_exactly_what_is_recorded():
    audio = impulse_clip()
    out, steps = augment_clip(audio, RATE, only("gain", db=(-6, 6)), np.random.default_rng(0))
    np.testing.assert_allclose(out, audio * 10 ** (steps[0]["db"] / 20), rtol=1e-5)
    out, steps = augment_clip(audio, RATE, only("polarity"), np.random.default_rng(0))
    assert steps == [{"transform": "polarity"}]
    np.testing.assert_array_equal(out, -audio)


def test_time_shift_crop_and_speed_change_the_clip_as_recorded():
    audio = impulse_clip()
    out, (step,) = augment_clip(audio, RATE, only("time_shift", max_s=0.05), np.random.default_rng(1))
    shift = round(step["shift_s"] * RATE)
    assert out.size == audio.size and shift != 0
    np.testing.assert_array_equal(
        out[max(shift, 0) : audio.size + min(shift, 0)],
        np.roll(audio, shift)[max(shift, 0) : audio.size + min(shift, 0)],
    )

    out, (step,) = augment_clip(audio, RATE, only("random_crop", min_fraction=0.7), np.random.default_rng(2))
    start = round(step["start_s"] * RATE)
    assert out.size == round(step["length_s"] * RATE) >= 0.7 * audio.size
    np.testing.assert_array_equal(out, audio[start : start + out.size])

    out, (step,) = augment_clip(audio, RATE, only("speed", factor=(0.9, 1.1)), np.random.default_rng(3))
    assert out.size == pytest.approx(audio.size / step["factor"], abs=2)


def test_noise_is_added_at_the_recorded_snr_and_band_filter_keeps_the_band():
    audio = impulse_clip()
    out, (step,) = augment_clip(audio, RATE, only("noise", snr_db=(10, 20)), np.random.default_rng(4))
    measured = 10 * np.log10(
        np.mean(audio.astype(np.float64) ** 2) / np.mean((out - audio).astype(np.float64) ** 2)
    )
    assert measured == pytest.approx(step["snr_db"], abs=0.5)

    noise = np.random.default_rng(5).normal(0, 0.1, RATE).astype(np.float32)
    out, (step,) = augment_clip(
        noise, RATE, only("band_filter", low_hz=(300, 300), high_hz=(3000, 3000)), np.random.default_rng(6)
    )
    spectrum, freqs = np.abs(np.fft.rfft(out)), np.fft.rfftfreq(out.size, 1 / RATE)
    assert (step["low_hz"], step["high_hz"]) == (300, 3000)
    assert spectrum[(freqs > 500) & (freqs < 2500)].mean() > 5 * spectrum[freqs > 6000].mean()


def test_session_transforms_change_room_microphone_and_noise_floor_as_recorded():
    audio = impulse_clip()
    dry = audio * np.exp(-40 * np.arange(audio.size) / RATE).astype(np.float32)  # dies away in 0.2 s
    out, (step,) = augment_clip(
        dry, RATE, only("reverb", rt60_s=(0.3, 0.3), drr_db=(0, 0)), np.random.default_rng(7)
    )
    assert step["rt60_s"] == 0.3 and out.size == dry.size
    late = slice(round(0.25 * RATE), dry.size)  # the dry clip has died away there, the room has not
    assert np.mean(out[late].astype(float) ** 2) > 100 * np.mean(dry[late].astype(float) ** 2)

    out, (step,) = augment_clip(audio, RATE, only("equaliser", db=6.0), np.random.default_rng(8))
    assert set(step) == {
        "transform",
        "low_hz",
        "low_db",
        "high_hz",
        "high_db",
        "peak_hz",
        "peak_db",
        "peak_q",
    }
    assert all(abs(step[k]) <= 6.0 for k in ("low_db", "high_db", "peak_db")) and not np.allclose(out, audio)

    config = only("background", relative_db=(-30, -30), slope_db=(-3, -3), denoise_db=-20)
    out, (step,) = augment_clip(audio, RATE, config, np.random.default_rng(9))
    assert step == {"transform": "background", "slope_db": -3.0, "relative_db": -30.0}
    assert background_level_db(out, RATE) == pytest.approx(-30, abs=3)  # the dry clip's floor is silence


def test_unknown_transform_is_an_error_naming_it():
    with pytest.raises(ParamsError, match=r"augment\.echo is not a parameter"):
        params_from_mapping({"seed": 1, "audio": {"source": "clips"}, "augment": {"echo": {"p": 0.5}}})

"""Stage prepare: layouts, manifest, decoded clips, and bad input (errors or recorded skips)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import soundfile as sf
from helpers_audio import REPO_PARAMS, TONE_HZ, knock, project_params, seeded_split, write_source

from pipeline.audio.manifest import MANIFEST_COLUMNS, load_decoded, manifest_hash, read_manifest
from pipeline.audio.prepare import prepare_dataset
from pipeline.audio.sources import SourceFolders
from pipeline.cli import main


def write_test_source(root, per_material=2):
    """A test folder of `<material>/Clip_N.wav` knocks other than those of `write_source`."""
    for material in TONE_HZ:
        (root / material).mkdir(parents=True)
        for index in range(1, per_material + 1):
            sf.write(
                root / material / f"Clip_{index}.wav", knock(material, 10 + index), 48000, subtype="PCM_16"
            )
    return root


def prepare(source, out, skip_bad=False, seed=7, test_source=None):
    """prepare_dataset on `source`: the seeded split, or with `test_source` the release split."""
    params = project_params() if test_source is not None else seeded_split(project_params())
    sources = SourceFolders(source, test_source)
    return prepare_dataset(sources, out, params.audio, params.split, seed, skip_bad)


def test_flat_layout_gives_manifest_and_decoded_clips(tmp_path):
    source = write_source(tmp_path / "src")
    result = prepare(source, tmp_path / "out")
    manifest = read_manifest(tmp_path / "out" / "clips.parquet")
    assert list(manifest.columns) == list(MANIFEST_COLUMNS)
    assert len(manifest) == 4 * len(TONE_HZ)
    row = manifest[manifest["clip_id"] == "glass-clip_2"].iloc[0]
    assert (row.material, row.source_path, row.sample_rate, row.channels, row.n_frames) == (
        "glass",
        "glass/Clip_2.wav",
        48000,
        2,
        24000,
    )
    assert row.duration_s == pytest.approx(0.5)
    audio = load_decoded(tmp_path / "out", "glass-clip_2")
    assert audio.dtype == np.float32 and audio.ndim == 1 and audio.size == 8000
    assert len(pd.read_parquet(tmp_path / "out" / "rejects.parquet")) == 0
    assert result.rejects.empty


def test_release_layout_with_train_test_folders_is_read(tmp_path):
    source = write_source(tmp_path / "src", per_material=6, split_folders=True)
    manifest = prepare(source, tmp_path / "out").manifest
    assert len(manifest) == 6 * len(TONE_HZ)
    assert {"glass-train-clip_1", "glass-test-clip_2"} <= set(manifest["clip_id"])
    assert (
        manifest.loc[manifest["clip_id"] == "glass-test-clip_2", "source_path"].item()
        == "glass/test/Clip_2.wav"
    )


def test_recording_subfolder_is_one_group_and_duplicates_share_a_group(tmp_path):
    source = write_source(tmp_path / "src")
    recording = source / "glass" / "session_a"
    recording.mkdir()
    for index in (7, 8):
        sf.write(recording / f"Clip_{index}.wav", knock("glass", index), 48000)
    (source / "glass" / "Copy_of_1.wav").write_bytes((source / "glass" / "Clip_1.wav").read_bytes())
    manifest = prepare(source, tmp_path / "out").manifest.set_index("clip_id")
    assert manifest.loc["glass-session_a-clip_7", "group"] == manifest.loc["glass-session_a-clip_8", "group"]
    assert manifest.loc["glass-copy_of_1", "group"] == manifest.loc["glass-clip_1", "group"]
    for _, rows in manifest.groupby("group"):
        assert rows["split"].nunique() == 1


def test_prepare_is_deterministic(tmp_path):
    source = write_source(tmp_path / "src")
    first = prepare(source, tmp_path / "a").manifest
    second = prepare(source, tmp_path / "b").manifest
    pd.testing.assert_frame_equal(first, second)
    assert manifest_hash(first) == manifest_hash(second)
    assert (tmp_path / "a" / "clips" / "metal-clip_1.wav").read_bytes() == (
        tmp_path / "b" / "clips" / "metal-clip_1.wav"
    ).read_bytes()


def test_corrupt_clip_stops_prepare_naming_the_file(tmp_path):
    source = write_source(tmp_path / "src")
    (source / "plastic" / "Clip_9.wav").write_bytes(b"not audio at all")
    with pytest.raises(ValueError, match=r"plastic/Clip_9\.wav: corrupt or unsupported audio"):
        prepare(source, tmp_path / "out")


def test_skip_bad_records_every_bad_clip_in_rejects(tmp_path):
    source = write_source(tmp_path / "src")
    (source / "plastic" / "Clip_9.wav").write_bytes(b"not audio at all")
    (source / "glass" / "Clip_10.wav").write_bytes(b"")
    sf.write(source / "ceramic" / "Clip_11.wav", np.zeros((4800, 2), np.float32), 48000)
    (source / "wood").mkdir()
    sf.write(source / "wood" / "Clip_1.wav", knock("glass", 1), 48000)
    result = prepare(source, tmp_path / "out", skip_bad=True)
    rejects = pd.read_parquet(tmp_path / "out" / "rejects.parquet").set_index("source_path")
    assert set(rejects.index) == {"plastic/Clip_9.wav", "glass/Clip_10.wav", "ceramic/Clip_11.wav", "wood"}
    assert "corrupt" in rejects.loc["plastic/Clip_9.wav", "reason"]
    assert "zero-length" in rejects.loc["glass/Clip_10.wav", "reason"]
    assert "all-silent" in rejects.loc["ceramic/Clip_11.wav", "reason"]
    assert "unknown material folder 'wood'" in rejects.loc["wood", "reason"]
    assert len(result.manifest) == 4 * len(TONE_HZ)


@pytest.mark.parametrize(
    ("damage", "message"),
    [
        ("silent", r"ceramic/Clip_11\.wav: all-silent clip"),
        ("unknown", r"unknown material folder 'wood'"),
        ("empty_material", r"material folder .*metal holds no audio files"),
    ],
)
def test_bad_source_content_is_an_error_without_skip_bad(tmp_path, damage, message):
    source = write_source(tmp_path / "src")
    if damage == "silent":
        sf.write(source / "ceramic" / "Clip_11.wav", np.zeros((4800, 2), np.float32), 48000)
    elif damage == "unknown":
        (source / "wood").mkdir()
        sf.write(source / "wood" / "Clip_1.wav", knock("glass", 1), 48000)
    else:
        for path in (source / "metal").iterdir():
            path.unlink()
    with pytest.raises(ValueError, match=message):
        prepare(source, tmp_path / "out")


def test_missing_or_empty_source_folder_is_an_error(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"audio source folder .*nowhere does not exist"):
        prepare(tmp_path / "nowhere", tmp_path / "out")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match=r"audio source folder .*empty is empty"):
        prepare(tmp_path / "empty", tmp_path / "out", skip_bad=True)


def test_cli_fails_naming_the_file_and_skip_bad_records_it(tmp_path, capsys):
    source = write_source(tmp_path / "src")
    test_source = write_test_source(tmp_path / "test", per_material=1)
    (source / "metal" / "Clip_9.wav").write_bytes(b"RIFF....WAVEjunk")
    out = tmp_path / "out"
    command = ["--params", str(REPO_PARAMS), "prepare", "--source", str(source), "--out", str(out)]
    assert main([*command, "--test-source", str(test_source)]) == 2
    assert "metal/Clip_9.wav: corrupt or unsupported audio" in capsys.readouterr().err
    assert not (out / "clips.parquet").exists()
    assert main([*command, "--test-source", str(test_source), "--skip-bad"]) == 0
    assert "20 clips written" in capsys.readouterr().out
    assert pd.read_parquet(out / "rejects.parquet")["source_path"].tolist() == ["metal/Clip_9.wav"]


def test_cli_under_the_release_split_needs_the_test_source_beside_the_source(tmp_path, capsys):
    source = write_source(tmp_path / "src")
    out = tmp_path / "out"
    assert main(["--params", str(REPO_PARAMS), "prepare", "--source", str(source), "--out", str(out)]) == 2
    assert "--test-source exactly when split.test is release" in capsys.readouterr().err
    assert not (out / "clips.parquet").exists()


# ---- the release split: the test source is the test split ---------------------------------------------
def test_release_split_tests_the_test_source_and_draws_val_from_the_source_alone(tmp_path):
    source, test_source = write_source(tmp_path / "src"), write_test_source(tmp_path / "test")
    manifest = prepare(source, tmp_path / "out", test_source=test_source).manifest
    tested = manifest[manifest["split"] == "test"]
    assert set(tested["source"]) == {"audio.test_source"} and len(tested) == 2 * len(TONE_HZ)
    assert set(manifest.loc[manifest["split"] != "test", "source"]) == {"audio.source"}
    assert (manifest["source"] == "audio.source").sum() == 4 * len(TONE_HZ)
    row = tested.set_index("clip_id").loc["test-glass-clip_1"]
    assert (row.source_path, row.group) == ("glass/Clip_1.wav", "test-glass/Clip_1")
    assert manifest.set_index("clip_id").loc["glass-clip_1", "source_path"] == "glass/Clip_1.wav"
    for _, rows in manifest[manifest["source"] == "audio.source"].groupby("material"):
        assert set(rows["split"]) == {"train", "val"}  # val from the source, test none of it
    assert (tmp_path / "out" / "clips" / "test-glass-clip_1.wav").is_file()


def test_release_split_refuses_a_test_clip_with_the_bytes_of_a_source_clip(tmp_path):
    source, test_source = write_source(tmp_path / "src"), write_test_source(tmp_path / "test")
    (test_source / "glass" / "Clip_9.wav").write_bytes((source / "glass" / "Clip_3.wav").read_bytes())
    with pytest.raises(
        ValueError,
        match=r"audio.test_source glass/Clip_9.wav holds the same bytes as audio.source glass/Clip_3",
    ):
        prepare(source, tmp_path / "out", test_source=test_source)
    assert not (tmp_path / "out" / "clips.parquet").exists()


def test_the_test_source_is_given_exactly_under_the_release_split(tmp_path):
    source, test_source = write_source(tmp_path / "src"), write_source(tmp_path / "test", per_material=1)
    params = project_params()
    with pytest.raises(ValueError, match=r"split.test is release: prepare needs .*audio.test_source"):
        prepare_dataset(SourceFolders(source), tmp_path / "out", params.audio, params.split, 7, False)
    seeded = seeded_split(params)
    with pytest.raises(ValueError, match=r"split.test is seeded .* audio.test_source .* would not be read"):
        prepare_dataset(
            SourceFolders(source, test_source), tmp_path / "out", seeded.audio, seeded.split, 7, False
        )

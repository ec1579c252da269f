"""Audio input faults: long recordings cut into one clip per impact, truncated files, the duration limit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import soundfile as sf
from helpers_audio import knock, project_params, seeded_params_file, seeded_split, write_source

from pipeline.audio.manifest import MANIFEST_COLUMNS, load_decoded
from pipeline.audio.prepare import prepare_dataset
from pipeline.audio.reader import AudioReadError, SourceInfo, probe, read_clip, read_mono, stream_mono
from pipeline.audio.segment import detect_onsets, frame_levels_db
from pipeline.audio.sources import SourceFolders
from pipeline.cli import main
from pipeline.params import OnsetParams, ParamsError, params_from_mapping

RATE = 48000
IMPACTS_S = (3.0, 41.273, 77.5, 120.013, 151.8, 179.7)  # the last one's clip is cut short by the end
RECORDING_S = 180.0


def add_impact(block: np.ndarray, block_start: int, onset: int, rate: int, hz: float = 5000.0) -> None:
    """Add a 0.4 s decaying tone starting at source frame `onset` to the part of it inside `block`."""
    first, last = max(onset, block_start), min(onset + round(0.4 * rate), block_start + len(block))
    if first >= last:
        return
    t = (np.arange(first, last) - onset) / rate
    wave = 0.4 * np.exp(-12 * t) * np.sin(2 * np.pi * hz * t)
    block[first - block_start : last - block_start] += wave[:, None]


def write_recording(path, seconds: float, impacts_s, noise_db: float = -50.0, rate: int = RATE, **kwargs):
    """A stereo recording of background noise and impacts, written block by block."""
    rng = np.random.default_rng(3)
    total, block_frames = round(seconds * rate), 10 * rate
    with sf.SoundFile(path, "w", rate, 2, **{"subtype": "PCM_16", **kwargs}) as out:
        for start in range(0, total, block_frames):
            block = 10 ** (noise_db / 20) * rng.standard_normal((min(block_frames, total - start), 2))
            for impact in impacts_s:
                add_impact(block, start, round(impact * rate), rate)
            out.write(block.astype(np.float32))
    return path


def prepare(source, out, audio=None, skip_bad=False):
    params = seeded_split(project_params())
    return prepare_dataset(SourceFolders(source), out, audio or params.audio, params.split, 7, skip_bad)


def data_offset(path) -> int:
    """Where the samples of a WAV file begin (after the `data` chunk header)."""
    return path.read_bytes().index(b"data") + 8


# ---- long recordings ------------------------------------------------------------------------------------
def test_three_minute_recording_gives_one_clip_per_impact_at_its_offset(tmp_path):
    source = write_source(tmp_path / "src")
    write_recording(source / "glass" / "session.wav", RECORDING_S, IMPACTS_S)
    result = prepare(source, tmp_path / "out")
    manifest = result.manifest
    assert list(manifest.columns) == list(MANIFEST_COLUMNS)
    cut = manifest[manifest["source_path"] == "glass/session.wav"].reset_index(drop=True)
    assert len(cut) == len(IMPACTS_S)
    onsets = OnsetParams()
    for row, impact in zip(cut.itertuples(), IMPACTS_S, strict=True):
        # the impact's 10 ms frame is found: the clip starts pre_onset_s before it (to one frame)
        assert row.source_offset_s == pytest.approx(impact - onsets.pre_onset_s, abs=0.0101)
        assert row.clip_id.startswith("glass-session-onset_")
        assert abs(int(row.clip_id.split("_")[-1].removesuffix("ms")) / 1000 - impact) <= 0.0101
        assert row.source_duration_s == pytest.approx(RECORDING_S)
        assert (row.sample_rate, row.channels, row.group) == (RATE, 2, "glass/session")
        decoded = load_decoded(tmp_path / "out", row.clip_id)
        assert decoded.size == round(row.duration_s * 16000)
        loudest_s = np.argmax(np.abs(decoded)) / 16000
        assert onsets.pre_onset_s - 0.011 <= loudest_s <= onsets.pre_onset_s + 0.03
    assert cut["duration_s"].iloc[:-1].tolist() == pytest.approx([onsets.clip_seconds] * 5)
    assert cut["duration_s"].iloc[-1] == pytest.approx(RECORDING_S - cut["source_offset_s"].iloc[-1])
    assert cut["split"].nunique() == 1  # one recording, one group: never divided by the split
    whole = manifest[manifest["source_path"] == "glass/Clip_1.wav"].iloc[0]
    assert (whole.source_offset_s, whole.source_duration_s) == (0.0, pytest.approx(whole.duration_s))


def test_ogg_vorbis_recording_is_cut_like_its_wav(tmp_path):
    """The full download's long runs of pokes are Ogg/Vorbis files; seeking in them must land right."""
    impacts = (2.0, 7.31, 15.5)
    peaks_s = {}
    for name, kwargs in (("run.wav", {}), ("run.ogx", {"format": "OGG", "subtype": "VORBIS"})):
        source = write_source(tmp_path / name / "src")
        write_recording(source / "metal" / name, 20.0, impacts, **kwargs)
        cut = prepare(source, tmp_path / name / "out").manifest.set_index("source_path").loc[f"metal/{name}"]
        assert cut["source_offset_s"].tolist() == pytest.approx([i - 0.05 for i in impacts], abs=0.0101)
        decoded = [load_decoded(tmp_path / name / "out", clip_id) for clip_id in cut["clip_id"]]
        # where each clip's loudest sample lies in the recording
        peaks_s[name] = [
            o + np.argmax(np.abs(a)) / 16000 for o, a in zip(cut["source_offset_s"], decoded, strict=True)
        ]
    assert peaks_s["run.ogx"] == pytest.approx(peaks_s["run.wav"], abs=0.001)
    assert peaks_s["run.wav"] == pytest.approx(impacts, abs=0.001)


def test_long_recording_without_impact_is_rejected_naming_the_file(tmp_path):
    source = write_source(tmp_path / "src")
    write_recording(source / "metal" / "hum.wav", 12.0, impacts_s=())
    with pytest.raises(AudioReadError, match=r"metal/hum\.wav: 12\.0 s long .* no impact found"):
        prepare(source, tmp_path / "out")
    assert not (tmp_path / "out" / "clips").exists()
    rejects = prepare(source, tmp_path / "out", skip_bad=True).rejects
    assert rejects["source_path"].tolist() == ["metal/hum.wav"]


def test_duration_limit_decides_between_one_clip_and_segmentation(tmp_path):
    source = write_source(tmp_path / "src")
    write_recording(source / "ceramic" / "run.wav", 8.0, impacts_s=(1.0, 4.5))
    audio = project_params().audio
    segmented = prepare(source, tmp_path / "a", audio).manifest
    assert (segmented["source_path"] == "ceramic/run.wav").sum() == 2
    whole = prepare(source, tmp_path / "b", dataclasses.replace(audio, max_clip_seconds=10.0)).manifest
    row = whole[whole["source_path"] == "ceramic/run.wav"]
    assert row["clip_id"].tolist() == ["ceramic-run"] and row["duration_s"].item() == pytest.approx(8.0)


def test_onsets_keep_the_minimum_gap_and_ignore_quiet_or_slow_rises():
    params = OnsetParams(rise_db=12.0, rise_frames=3, min_gap_s=0.5)
    levels = np.full(400, -80.0)
    levels[100:110] = -20.0  # an impact: a sharp rise ...
    levels[120] = 0.0  # ... and a bounce 0.2 s later, inside the minimum gap
    levels[200:260] = np.linspace(-80, -10, 60)  # a slow swell: never 12 dB above 30 ms before
    levels[300] = -65.0  # a sharp rise that stays below silent_below_db
    levels[350] = -40.0  # a second impact, 2.5 s after the first
    assert detect_onsets(levels, params, silent_below_db=-60.0) == [100, 350]
    assert detect_onsets(levels, params, silent_below_db=-60.0) == [100, 350]  # deterministic
    assert detect_onsets(levels, dataclasses.replace(params, min_gap_s=0.1), -60.0) == [100, 120, 350]
    assert detect_onsets(levels, params, silent_below_db=-70.0) == [100, 300, 350]
    assert detect_onsets(levels, dataclasses.replace(params, rise_db=50.0), -60.0) == [100]
    # 1.2 dB per frame counts as a rise of 1 dB: the swell starts where it passes -60 dBFS (frame 217)
    assert detect_onsets(levels, dataclasses.replace(params, rise_frames=1, rise_db=1.0), -60.0)[1] == 217


def test_real_knocks_joined_into_one_recording_are_found_one_each(tmp_path, shared_clips):
    """The detector on real impacts: clips of every material joined with 0.8 s of room noise between them."""
    rng = np.random.default_rng(5)
    paths = sorted(shared_clips.glob("*/Clip_*.wav"))[::4]
    pieces, starts, position = [], [], 0
    for path in paths:
        audio, rate = sf.read(path, dtype="float32")
        if rate != RATE:
            continue
        gap = 1e-3 * rng.standard_normal((round(0.8 * RATE), audio.shape[1])).astype(np.float32)
        pieces += [gap, audio]
        starts.append((position + len(gap), position + len(gap) + len(audio)))
        position += len(gap) + len(audio)
    recording = tmp_path / "joined.wav"
    sf.write(recording, np.concatenate(pieces), RATE, subtype="FLOAT")
    info = probe(recording)
    found = detect_onsets(frame_levels_db(recording, info), OnsetParams(), silent_below_db=-60.0)
    assert len(starts) >= 10 and len(found) == len(starts)
    for index, (first, last) in zip(found, starts, strict=True):
        assert first - 480 <= index * 480 < last


# ---- truncated and corrupt files ------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("file_format", "subtype", "frame_bytes"),
    [("WAV", "PCM_16", 4), ("WAV", "FLOAT", 8), ("WAVEX", "PCM_24", 6), ("RF64", "PCM_16", 4)],
)
def test_truncated_file_is_an_error_saying_so(tmp_path, file_format, subtype, frame_bytes):
    path = tmp_path / "glass" / "Clip_9.wav"
    path.parent.mkdir()
    audio = np.zeros((RATE, 2), np.float32)
    add_impact(audio, 0, RATE // 2, RATE)  # the impact is in the part that will be cut away
    sf.write(path, audio, RATE, format=file_format, subtype=subtype)
    kept = data_offset(path) + 12000 * frame_bytes + 3  # 12000 whole frames and part of one more
    path.write_bytes(path.read_bytes()[:kept])
    message = r"glass/Clip_9\.wav: truncated: header promises 48000 frames, file holds 12000$"
    with pytest.raises(AudioReadError, match=message):
        read_clip(path, 16000)


def test_truncated_compressed_wav_is_measured_in_bytes(tmp_path):
    path = tmp_path / "adpcm.wav"
    sf.write(path, np.zeros((RATE, 1), np.float32), RATE, subtype="IMA_ADPCM")
    data = path.read_bytes()
    promised = int.from_bytes(data[data_offset(path) - 4 : data_offset(path)], "little")
    path.write_bytes(data[: data_offset(path) + 1000])
    with pytest.raises(
        AudioReadError, match=rf"truncated: header promises {promised} bytes of audio, file holds 1000$"
    ):
        read_clip(path, 16000)


def test_a_streaming_writer_placeholder_length_is_not_truncation(tmp_path):
    path = tmp_path / "streamed.wav"
    sf.write(path, 0.1 * np.ones((4800, 1), np.float32), RATE, subtype="PCM_16")
    data = bytearray(path.read_bytes())
    data[data_offset(path) - 4 : data_offset(path)] = (0xFFFFFFFF).to_bytes(4, "little")
    path.write_bytes(bytes(data))
    assert read_clip(path, RATE).source_frames == 4800


def test_prepare_names_a_truncated_clip_or_recording_instead_of_calling_it_silent(tmp_path):
    source = write_source(tmp_path / "src")
    silent_start = np.zeros((RATE, 2), np.float32)
    add_impact(silent_start, 0, RATE // 2, RATE)
    sf.write(source / "plastic" / "Clip_9.wav", silent_start, RATE, subtype="PCM_16")
    clip = source / "plastic" / "Clip_9.wav"
    clip.write_bytes(clip.read_bytes()[: data_offset(clip) + 4 * 12000])
    with pytest.raises(AudioReadError, match=r"plastic/Clip_9\.wav: truncated: header promises 48000 frames"):
        prepare(source, tmp_path / "out")
    recording = write_recording(source / "glass" / "run.wav", 10.0, impacts_s=(1.0, 6.0))
    recording.write_bytes(recording.read_bytes()[: data_offset(recording) + 4 * 3 * RATE])
    rejects = prepare(source, tmp_path / "out", skip_bad=True).rejects.set_index("source_path")
    assert rejects.loc["plastic/Clip_9.wav", "reason"].endswith(
        "plastic/Clip_9.wav: truncated: header promises 48000 frames, file holds 12000"
    )
    assert rejects.loc["glass/run.wav", "reason"].endswith(
        f"glass/run.wav: truncated: header promises {10 * RATE} frames, file holds {3 * RATE}"
    )


def test_reading_past_the_frames_a_decoder_delivers_is_a_truncation_error(tmp_path):
    path = tmp_path / "short.wav"
    sf.write(path, np.ones((1000, 1), np.float32) * 0.1, RATE)
    claimed = SourceInfo(rate=RATE, channels=1, frames=1500)
    with pytest.raises(
        AudioReadError, match=r"short\.wav: truncated: header promises 1500 frames, file holds 1000"
    ):
        read_mono(path, claimed, 0, 1500)
    with pytest.raises(AudioReadError, match=r"truncated: header promises 1500 frames, file holds 1000"):
        list(stream_mono(path, claimed, block_frames=256))


def test_long_files_are_streamed_in_blocks(tmp_path):
    path = write_recording(tmp_path / "run.wav", 6.0, impacts_s=(1.0,))
    info = probe(path)
    blocks = list(stream_mono(path, info, block_frames=4800))
    assert max(len(block) for block in blocks) == 4800 and sum(map(len, blocks)) == info.frames
    assert np.array_equal(np.concatenate(blocks), read_mono(path, info, 0, info.frames))


def test_a_file_cut_inside_its_header_stays_a_corrupt_file_error(tmp_path):
    path = tmp_path / "Clip_1.wav"
    sf.write(path, np.zeros((100, 2), np.float32), RATE, subtype="PCM_16")
    path.write_bytes(path.read_bytes()[:30])
    with pytest.raises(AudioReadError, match=r"Clip_1\.wav: corrupt or unsupported audio"):
        read_clip(path, 16000)


# ---- parameters ------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("audio", "message"),
    [
        ({"onsets": {"pre_onset_s": 0.7}}, r"audio\.onsets\.clip_seconds must be longer than pre_onset_s"),
        ({"onsets": {"min_gap_s": 0.0}}, r"audio\.onsets\.min_gap_s must be at least 0\.01"),
        ({"onsets": {"rise_frame": 2}}, r"audio\.onsets\.rise_frame is not a parameter"),
        ({"max_clip_seconds": 0.5}, r"audio\.max_clip_seconds must be at least onsets\.clip_seconds"),
    ],
)
def test_bad_audio_parameters_name_the_key(audio, message):
    with pytest.raises(ParamsError, match=message):
        params_from_mapping({"seed": 1, "audio": {"source": "clips", **audio}})


def test_cli_reports_the_clips_cut_from_long_recordings(tmp_path, capsys):
    source = write_source(tmp_path / "src")
    write_recording(source / "plastic" / "run.wav", 8.0, impacts_s=(1.0, 4.5))
    out = tmp_path / "out"
    params = seeded_params_file(tmp_path)
    assert main(["--params", str(params), "prepare", "--source", str(source), "--out", str(out)]) == 0
    assert (
        f"18 clips written to {out} (2 cut from 1 long recording(s)); 0 rejected" in capsys.readouterr().out
    )


# ---- clips shorter than the classifier's window ----------------------------------------
def test_a_clip_shorter_than_the_classifiers_window_is_rejected_naming_it(tmp_path, capsys):
    source = write_source(tmp_path / "src")
    sf.write(source / "glass" / "Clip_9.wav", np.full((1, 2), 0.5, np.float32), RATE, subtype="PCM_16")
    sf.write(source / "metal" / "Clip_9.wav", knock("metal", 9, seconds=0.3), RATE, subtype="PCM_16")
    out = tmp_path / "out"
    params_file = seeded_params_file(tmp_path)
    assert main(["--params", str(params_file), "prepare", "--source", str(source), "--out", str(out)]) == 2
    window = project_params().train.clip_seconds
    assert (
        f"glass/Clip_9.wav: 1 frame(s) (0.000 s) long, shorter than the classifier's window "
        f"(train.clip_seconds={window} s)" in capsys.readouterr().err
    )
    assert not (out / "clips.parquet").exists() and not (out / "clips").exists()
    params = seeded_split(project_params())
    result = prepare_dataset(
        SourceFolders(source), out, params.audio, params.split, 7, skip_bad=True, min_clip_seconds=window
    )
    rejected = result.rejects.set_index("source_path")
    assert sorted(rejected.index) == ["glass/Clip_9.wav", "metal/Clip_9.wav"]
    assert "14400 frame(s) (0.300 s) long" in rejected.loc["metal/Clip_9.wav", "reason"]
    assert not result.manifest["source_path"].isin(rejected.index).any()
    assert len(result.manifest) == 16


def test_a_length_beside_a_limit_is_printed_on_its_side_of_it(tmp_path):
    source = write_source(tmp_path / "src")
    sf.write(source / "glass" / "Clip_8.wav", knock("glass", 8, seconds=0.4)[:-1], RATE)  # 0.39998 s
    sf.write(source / "metal" / "Clip_8.wav", np.zeros((5 * RATE + 1, 1), np.float32), RATE)  # 5.00002 s
    params = seeded_split(project_params())
    audio = dataclasses.replace(params.audio, max_clip_seconds=5.0)
    result = prepare_dataset(
        SourceFolders(source), tmp_path / "out", audio, params.split, 7, True, min_clip_seconds=0.4
    )
    reasons = result.rejects.set_index("source_path")["reason"]
    # were "(0.400 s) long, shorter than ... 0.4 s" and "5.0 s long (more than ...=5.0)"
    assert "19199 frame(s) (0.39998 s) long, shorter than the classifier's" in reasons["glass/Clip_8.wav"]
    assert "Clip_8.wav: 5.00002 s long (more than audio.max_clip_seconds=5.0)" in reasons["metal/Clip_8.wav"]

"""`matcha predict` with bad input: one bad file does not stop the others; a bad --model is named; a
folder or FIFO is named for what it is; a huge recording is not read whole."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
import torch

from pipeline.audio.reader import probe, read_clip
from pipeline.cli import main
from pipeline.params import TrainParams
from training.checkpoint import save_checkpoint
from training.features import FeatureConfig
from training.model import SoundCNN, SoundEnsemble
from training.predict import SoundClassifier
from training.train import TrainResult, build_checkpoint

CLASSES = ["metal", "glass", "ceramic", "plastic"]


@pytest.fixture(scope="module")
def model(tmp_path_factory) -> Path:
    """A real checkpoint of an untrained two-member ensemble (what it answers does not matter here)."""
    import pandas as pd

    train = TrainParams(channels=(4, 8), ensemble=2)
    features = FeatureConfig.from_params(16000, train)
    torch.manual_seed(0)
    members = [SoundCNN(len(CLASSES), list(train.channels), train.dropout) for _ in range(2)]
    classifier = SoundClassifier(SoundEnsemble(features, members), CLASSES, features, gate_db=-80.0)
    manifest = pd.DataFrame({"clip_id": ["a"], "sha256": ["0"], "material": ["metal"], "split": ["train"]})
    path = tmp_path_factory.mktemp("model") / "sound.pt"
    save_checkpoint(path, build_checkpoint(TrainResult(classifier, {}, pd.DataFrame()), train, manifest))
    return path


def bad_files(folder: Path) -> dict[str, Path]:
    junk = folder / "junk.wav"
    junk.write_bytes(b"RIFF\x00\x00not really a wave file")
    empty = folder / "empty.wav"
    empty.write_bytes(b"")
    return {"junk": junk, "empty": empty, "missing": folder / "nowhere.wav"}


def test_bad_files_get_their_own_json_line_and_the_rest_go_on(model, shared_clips, tmp_path, capsys):
    bad = bad_files(tmp_path)
    good = [shared_clips / "glass" / "Clip_1.wav", shared_clips / "metal" / "Clip_2.wav"]
    files = [good[0], bad["junk"], bad["missing"], good[1], bad["empty"]]
    assert main(["predict", *map(str, files), "--model", str(model), "--json"]) == 1
    captured = capsys.readouterr()
    records = [json.loads(line) for line in captured.out.strip().splitlines()]
    assert [r["path"] for r in records] == list(map(str, files))
    assert [("error" in r) for r in records] == [False, True, True, False, True]
    assert "corrupt or unsupported audio" in records[1]["error"]
    assert records[2]["error"] == "file not found" and records[4]["error"] == "zero-length file"
    assert records[3]["material"] in CLASSES
    assert "3 of 5 file(s) could not be classified" in captured.err


def test_text_output_names_the_bad_file_on_its_own_line(model, shared_clips, tmp_path, capsys):
    bad = bad_files(tmp_path)
    files = [bad["junk"], shared_clips / "plastic" / "Clip_1.wav"]
    assert main(["predict", *map(str, files), "--model", str(model)]) == 1
    captured = capsys.readouterr()
    assert f"{bad['junk']}: error: corrupt or unsupported audio" in captured.err
    assert captured.out.startswith(f"{files[1]}: ") and "distinct:" in captured.out


def test_all_good_files_exit_zero(model, shared_clips, capsys):
    assert main(["predict", str(shared_clips / "ceramic" / "Clip_3.wav"), "--model", str(model)]) == 0
    assert "indistinct:" in capsys.readouterr().out


def refused(path: Path, capsys) -> str:
    clip = Path(__file__).resolve().parent.parent / "pyproject.toml"  # never read: the model fails first
    assert main(["predict", str(clip), "--model", str(path)]) == 2
    return capsys.readouterr().err


def test_a_junk_model_file_is_not_a_checkpoint(tmp_path, capsys):
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"\x80\x02" + bytes(range(256)) * 4)
    error = refused(junk, capsys)
    assert f"{junk} is not a sound-classifier checkpoint (not a file written by torch.save)" in error
    assert "weights_only" not in error and "174812789" not in error


class Foreign:
    """A Python object that a weights-only load must refuse."""


def test_a_torch_file_with_foreign_objects_is_refused_without_unsafe_advice(tmp_path, capsys):
    foreign = tmp_path / "foreign.pt"
    torch.save({"format": "matcha-sound-classifier/2", "thing": Foreign()}, foreign)
    error = refused(foreign, capsys)
    assert "is not a sound-classifier checkpoint (it holds Python objects other than tensors" in error
    assert "weights_only" not in error and "Unpickl" not in error


def test_other_torch_files_and_damaged_checkpoints_are_named(model, tmp_path, capsys):
    other = tmp_path / "weights.pt"
    torch.save({"layer.weight": torch.zeros(2)}, other)
    assert "(format None, expected 'matcha-sound-classifier/2')" in refused(other, capsys)
    old = tmp_path / "old.pt"
    torch.save({"format": "matcha-sound-classifier/1", "state_dict": {}}, old)
    assert "(format 'matcha-sound-classifier/1', expected" in refused(old, capsys)
    damaged = tmp_path / "damaged.pt"
    with zipfile.ZipFile(model) as source, zipfile.ZipFile(damaged, "w") as target:
        for item in source.infolist():
            if not item.filename.endswith("data.pkl"):
                target.writestr(item, source.read(item))
    error = refused(damaged, capsys)
    assert f"{damaged} is not a sound-classifier checkpoint (a damaged or truncated torch file)" in error


# ---- a folder or a FIFO is not "file not found" -------------------------------
def test_a_folder_or_a_fifo_is_named_for_what_it_is(model, shared_clips, tmp_path, capsys):
    fifo = tmp_path / "knock.wav"
    os.mkfifo(fifo)  # opening it would wait for a writer for ever
    folder = tmp_path / "clips.wav"
    folder.mkdir()
    files = [folder, fifo, shared_clips / "glass" / "Clip_1.wav"]
    assert main(["predict", *map(str, files), "--model", str(model), "--json"]) == 1
    records = [json.loads(line) for line in capsys.readouterr().out.strip().splitlines()]
    assert records[0]["error"] == "a folder, not an audio file"
    assert records[1]["error"] == "not a regular file (a FIFO), so not an audio file"
    assert "material" in records[2]


# ---- a huge WAV is not read whole ----------------------------------------------
def long_recording_around(clip: Path, path: Path, seconds: float, at_s: float) -> Path:
    """A 16-bit stereo recording of `seconds` of quiet noise with the real `clip` at `at_s`, written in
    blocks (the file is larger than anything predict should hold in memory)."""
    audio, rate = sf.read(clip, dtype="float32", always_2d=True)
    rng = np.random.default_rng(0)
    start, total, block = round(at_s * rate), round(seconds * rate), 10 * rate
    with sf.SoundFile(path, "w", rate, 2, subtype="PCM_16") as out:
        for first in range(0, total, block):
            frames = 1e-4 * rng.standard_normal((min(block, total - first), 2)).astype(np.float32)
            lo, hi = max(start, first), min(start + len(audio), first + len(frames))
            if lo < hi:
                frames[lo - first : hi - first] += audio[lo - start : hi - start].mean(axis=1, keepdims=True)
            out.write(frames)
    return path


def predict_peak_memory(model: Path, clip: Path) -> tuple[dict, float]:
    """`matcha predict --json` on one file in a fresh process: its record and peak resident MB."""
    probe = (
        "import json, resource, sys; from pipeline.cli import main; status = main(sys.argv[1:]); "
        "print(json.dumps({'peak_mb': resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))"
    )
    done = subprocess.run(
        [sys.executable, "-c", probe, "predict", str(clip), "--model", str(model), "--json"],
        capture_output=True, text=True, timeout=600, check=True,
    )  # fmt: skip
    record, peak = (json.loads(line) for line in done.stdout.strip().splitlines())
    return record, peak["peak_mb"]


def test_predict_reads_only_the_impact_window_of_a_huge_recording(model, shared_clips, tmp_path):
    clip = shared_clips / "glass" / "Clip_1.wav"
    huge = long_recording_around(clip, tmp_path / "session.wav", seconds=400.0, at_s=317.0)
    assert huge.stat().st_size > 64 * 2**20
    _, small_peak = predict_peak_memory(model, clip)
    large, large_peak = predict_peak_memory(model, huge)
    assert "error" not in large and large["material"] in CLASSES
    assert large_peak - small_peak < 40, f"{small_peak:.0f} MB for the clip, {large_peak:.0f} MB for the file"


def test_the_impact_window_is_found_in_a_streaming_pass(shared_clips, tmp_path):
    from pipeline.audio.reader import read_impact_window

    clip = shared_clips / "metal" / "Clip_2.wav"
    huge = long_recording_around(clip, tmp_path / "session.wav", seconds=30.0, at_s=21.5)
    alone = read_clip(clip, 16000).audio
    window = read_impact_window(huge, 16000, seconds=0.4, pre_onset_s=0.02)
    assert window.source_frames == probe(huge).frames  # it describes the whole file ...
    assert window.audio.size < 16000  # ... but holds well under a second of it
    loudest = np.argmax(np.abs(window.audio))
    assert abs(window.audio[loudest]) == pytest.approx(np.abs(alone).max(), rel=0.05)
    short = read_impact_window(clip, 16000, seconds=0.4, pre_onset_s=0.02)
    assert np.array_equal(short.audio, alone)  # a clip is read whole, as before

"""A short real training run on the real clips, the checkpoint round trip and `matcha predict`."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
import soundfile as sf
import torch
from helpers_audio import project_params

from pipeline.audio.augment import augment_dataset
from pipeline.audio.manifest import load_decoded
from pipeline.audio.prepare import prepare_dataset
from pipeline.cli import main
from pipeline.perception.vocabulary import NO_CLEAR_IMPACT
from training.predict import SoundClassifier
from training.train import run_training

SHORT_TRAINING = {"epochs": 6, "patience": 6, "channels": [8, 16, 32], "batch_size": 16}


@pytest.fixture(scope="module")
def trained(tmp_path_factory, shared_clips):
    """Real clips prepared, augmented once and trained for a few epochs with a small network."""
    root = tmp_path_factory.mktemp("training")
    params = project_params()
    params["train"] = {**params["train"], **SHORT_TRAINING}
    params["augment"] = {**params["augment"], "copies": 1}
    dataset = root / "dataset"
    manifest = prepare_dataset(
        shared_clips, dataset, params["audio"], params["split"], params["seed"], False
    ).manifest
    augment_dataset(manifest, dataset, params["augment"], params["audio"]["sample_rate"], params["seed"])
    result = run_training(dataset, root / "sound.pt", root / "metrics.json", root / "plots", params)
    return {"root": root, "dataset": dataset, "manifest": manifest, "result": result, "params": params}


def test_short_training_on_real_clips_beats_chance(trained):
    metrics = json.loads((trained["root"] / "metrics.json").read_text())
    classes = ["metal", "glass", "ceramic", "plastic"]
    majority = trained["manifest"].query("split == 'test'")["material"].value_counts(normalize=True).max()
    assert metrics["test_accuracy"] > max(majority, 1 / len(classes)) + 0.1
    assert metrics["val_accuracy"] == metrics["val"]["accuracy"]
    assert set(metrics["test"]["per_class"]) == set(classes)
    assert {"precision", "recall", "f1", "support"} <= set(metrics["test"]["per_class"]["metal"])
    assert np.sum(metrics["test"]["confusion"]["matrix"]) == metrics["test"]["n_clips"] == 16
    assert 0 <= metrics["test"]["macro_f1"] <= 1


def test_plot_files_have_the_declared_columns(trained):
    curves = pd.read_csv(trained["root"] / "plots" / "sound_curves.csv")
    assert list(curves.columns) == ["epoch", "train_loss", "val_loss", "val_accuracy"]
    assert curves["epoch"].tolist() == list(range(1, len(curves) + 1))
    assert curves["train_loss"].iloc[-1] < curves["train_loss"].iloc[0]
    confusion = pd.read_csv(trained["root"] / "plots" / "sound_confusion.csv")
    assert list(confusion.columns) == ["actual", "predicted"] and len(confusion) == 16
    for name in ("sound_curves.png", "sound_confusion.png"):
        assert (trained["root"] / "plots" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_checkpoint_round_trip_predicts_the_same(trained):
    in_memory = trained["result"].classifier
    loaded = SoundClassifier.load(trained["root"] / "sound.pt", expect={"sample_rate": 16000, "n_mels": 64})
    assert loaded.classes == in_memory.classes and loaded.gate_db == in_memory.gate_db
    assert (loaded.sample_rate, loaded.clip_seconds) == (16000, 0.4)
    clips = [load_decoded(trained["dataset"], c) for c in trained["manifest"]["clip_id"][:6]]
    np.testing.assert_allclose(
        loaded.class_probabilities(clips), in_memory.class_probabilities(clips), atol=1e-6
    )
    content = torch.load(trained["root"] / "sound.pt", weights_only=True)
    assert content["train_params"]["epochs"] == 6 and content["metrics"]["test_accuracy"] >= 0
    assert len(content["manifest_hash"]) == 64


def test_checkpoint_with_other_parameters_is_refused_naming_them(trained):
    path = trained["root"] / "sound.pt"
    with pytest.raises(
        ValueError, match=r"sample_rate=16000 \(expected 22050\); clip_seconds=0.4 \(expected 0.5\)"
    ):
        SoundClassifier.load(path, expect={"sample_rate": 22050, "clip_seconds": 0.5})
    with pytest.raises(ValueError, match=r"classes=\['metal', 'glass', 'ceramic', 'plastic'\]"):
        SoundClassifier.load(path, expect={"classes": ["glass", "metal"]})
    with pytest.raises(KeyError, match="cannot check checkpoint field"):
        SoundClassifier.load(path, expect={"colour": "red"})
    broken = trained["root"] / "broken.pt"
    broken.write_bytes(b"no checkpoint")
    with pytest.raises(ValueError, match=r"broken\.pt cannot be read"):
        SoundClassifier.load(broken)


def test_near_silent_knock_is_no_clear_impact(trained):
    classifier = trained["result"].classifier
    quiet_train = min(
        (
            load_decoded(trained["dataset"], c)
            for c in trained["manifest"].query("split == 'train'")["clip_id"]
        ),
        key=lambda clip: np.abs(clip).max(),
    )
    faint = quiet_train * np.float32(10 ** (-30 / 20))  # 30 dB below the quietest real knock
    prediction = classifier.predict(faint)
    assert prediction.material is None
    assert prediction.probabilities[NO_CLEAR_IMPACT] == 1.0
    assert sum(prediction.probabilities.values()) == 1.0
    audible = classifier.predict(quiet_train)
    assert audible.material in classifier.classes and audible.probabilities[NO_CLEAR_IMPACT] == 0.0
    assert sum(audible.probabilities.values()) == pytest.approx(1.0, abs=1e-5)


def test_predict_json_prints_one_object_per_file(trained, shared_clips, tmp_path, capsys):
    ogg = tmp_path / "knock.wav"  # Ogg/Vorbis content behind a .wav name
    audio, rate = sf.read(shared_clips / "metal" / "Clip_1.wav")
    sf.write(ogg, audio, rate, format="OGG", subtype="VORBIS")
    files = [str(shared_clips / "glass" / "Clip_1.wav"), str(ogg)]
    assert main(["predict", *files, "--model", str(trained["root"] / "sound.pt"), "--json"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 2
    for line, path in zip(lines, files, strict=True):
        record = json.loads(line)
        assert set(record) == {"path", "material", "probabilities", "distinct", "indistinct"}
        assert record["path"] == path
        assert set(record["probabilities"]) == {"metal", "glass", "ceramic", "plastic", NO_CLEAR_IMPACT}
        assert record["material"] == max(record["probabilities"], key=record["probabilities"].get)
        assert record["distinct"].startswith(("It is probably made of", "It could be"))
        assert record["indistinct"].startswith("It sounds ")


def test_predict_text_output_and_missing_model(trained, shared_clips, capsys):
    model = str(trained["root"] / "sound.pt")
    assert main(["predict", str(shared_clips / "plastic" / "Clip_1.wav"), "--model", model]) == 0
    out = capsys.readouterr().out
    assert "distinct:" in out and "indistinct:" in out and "%" in out
    assert main(["predict", str(shared_clips / "plastic" / "Clip_1.wav"), "--model", "nowhere.pt"]) == 2
    assert "nowhere.pt not found" in capsys.readouterr().err

"""A short real training run (cross-validation + final model) on the real clips, reproducible bytes,
the checkpoint round trip, `matcha predict`, and the final model's score on the release's 15 test
clips (`matcha test-sound`); the training never opens a test clip."""

from __future__ import annotations

import dataclasses
import json
import re

import numpy as np
import pandas as pd
import pytest
import soundfile as sf
import torch
from helpers_audio import REPO_PARAMS, project_params

from pipeline.audio.augment import augment_dataset
from pipeline.audio.manifest import load_decoded
from pipeline.audio.prepare import prepare_dataset
from pipeline.audio.sources import SourceFolders
from pipeline.cli import main
from pipeline.params import CrossValidation
from pipeline.perception.vocabulary import NO_CLEAR_IMPACT
from pipeline.stats import wilson_interval
from training.crossval import cross_validate
from training.data import load_clip_set
from training.evaluation import calibrate_gate
from training.features import FeatureConfig
from training.final_evaluation import evaluate_final_model
from training.fitting import log_mel_inputs
from training.nested import Candidate, Selection, nested_cross_validate
from training.predict import OutOfFoldClassifier, SoundClassifier
from training.shift import CONDITIONS, SESSION, ShiftedClips
from training.train import run_training, trained_on

SHORT_TRAINING = {
    "epochs": 6,
    "channels": (8, 16, 32),
    "batch_size": 16,
    "ensemble": 2,
    "cv": CrossValidation(folds=3, repeats=2),
    "workers": 1,
}
CLASSES = ["metal", "glass", "ceramic", "plastic"]
OUTPUTS = (
    "sound.pt",
    "sound_folds.pt",
    "metrics.json",
    "plots/sound_curves.csv",
    "plots/sound_confusion.csv",
)


def train_into(folder, dataset, params):
    return run_training(
        dataset,
        folder / "sound.pt",
        folder / "sound_folds.pt",
        folder / "metrics.json",
        folder / "plots",
        params,
    )


@pytest.fixture(scope="module")
def trained(tmp_path_factory, shared_clips, shared_test_clips):
    """Real clips prepared (the release split: the 15 test clips), augmented once and
    cross-validated + trained with a small ensemble while the decoded test clips were away."""
    root = tmp_path_factory.mktemp("training")
    params = project_params()
    params = dataclasses.replace(
        params,
        train=dataclasses.replace(params.train, **SHORT_TRAINING),
        augment=dataclasses.replace(params.augment, copies=1),
    )
    dataset = root / "dataset"
    sources = SourceFolders(shared_clips, shared_test_clips)
    manifest = prepare_dataset(sources, dataset, params.audio, params.split, params.seed, False).manifest
    tested = [
        dataset / "clips" / f"{clip_id}.wav" for clip_id in manifest.query("split == 'test'")["clip_id"]
    ]
    away = root / "away"
    away.mkdir()
    for path in tested:  # a test clip opened by augment or train would be a FileNotFoundError
        path.rename(away / path.name)
    augment_dataset(manifest, dataset, params.augment, params.audio.sample_rate, params.seed)
    run = train_into(root, dataset, params)
    for path in tested:
        (away / path.name).rename(path)
    return {"root": root, "dataset": dataset, "manifest": manifest, "run": run, "params": params}


def test_the_release_split_tests_the_15_clips_and_trains_and_validates_on_the_64(trained):
    manifest = trained["manifest"]
    tested = manifest.query("split == 'test'")
    assert len(tested) == 15 and set(tested["source"]) == {"audio.test_source"}
    assert tested.groupby("material").size().to_dict() == {"ceramic": 5, "glass": 5, "metal": 2, "plastic": 3}
    rest = manifest.query("split != 'test'")
    assert (
        len(rest) == 64 and set(rest["source"]) == {"audio.source"} and set(rest["split"]) == {"train", "val"}
    )


def test_cross_validated_accuracy_covers_every_clip_with_its_interval(trained):
    metrics = json.loads((trained["root"] / "metrics.json").read_text())
    cv = metrics["cv"]
    assert (cv["folds"], cv["repeats"], cv["n_clips"]) == (3, 2, 64)
    assert np.sum(cv["confusion"]["matrix"]) == 2 * 64 and len(cv["fold_accuracy"]) == 3 * 2
    assert metrics["cv_accuracy"] == cv["accuracy"] == pytest.approx(np.mean(cv["repeat_accuracy"]))
    low, high = wilson_interval(cv["accuracy"] * 64, 64)  # one count per clip, not per repeat
    assert (metrics["cv_ci_low"], metrics["cv_ci_high"]) == pytest.approx((low, high))
    assert metrics["cv_ci_low"] <= metrics["cv_accuracy"] <= metrics["cv_ci_high"]
    assert set(cv["per_class_recall"]) == set(CLASSES)
    majority = trained_on(trained["manifest"])["material"].value_counts(normalize=True).max()
    assert metrics["cv_accuracy"] > majority + 0.1


def test_session_shift_figures_score_every_held_out_clip_under_every_condition(trained):
    metrics = json.loads((trained["root"] / "metrics.json").read_text())
    conditions = metrics["shift"]["conditions"]
    assert (
        list(conditions) == list(CONDITIONS)
        and metrics["shift"]["versions"] == trained["params"].shift.versions
    )
    session = conditions[SESSION]
    assert (metrics["shift_accuracy"], metrics["shift_ci_low"], metrics["shift_ci_high"]) == (
        session["accuracy"],
        session["ci_low"],
        session["ci_high"],
    )
    assert session["ci_low"] <= session["accuracy"] <= session["ci_high"]
    low, high = wilson_interval(session["accuracy"] * 64, 64)  # one count per clip, not per version
    assert (session["ci_low"], session["ci_high"]) == pytest.approx((low, high))
    assert set(session["per_class_recall"]) == set(CLASSES)
    table = pd.read_csv(trained["root"] / "plots" / "sound_shift.csv")
    assert table["condition"].tolist() == ["none (plain CV)", *CONDITIONS]
    assert table["accuracy"].iloc[0] == metrics["cv_accuracy"]


def test_final_model_is_trained_on_the_train_split_and_watched_on_val_never_on_test(trained):
    metrics = json.loads((trained["root"] / "metrics.json").read_text())
    train_split = trained["manifest"].query("split == 'train'")
    assert metrics["train_clips"] == train_split["material"].value_counts().reindex(CLASSES).to_dict()
    assert metrics["train_examples"] == 2 * len(train_split)  # each train clip and its one copy
    assert metrics["val_accuracy"] == metrics["val"]["accuracy"]
    assert metrics["val"]["n_clips"] == len(trained["manifest"].query("split == 'val'"))
    assert not [key for key in metrics if key.startswith("test")]  # the test split is test-sound's
    assert "seconds" not in json.dumps(metrics)  # wall time would change the bytes on every run


def test_test_sound_scores_the_final_model_on_the_15_test_clips_beside_the_papers_14(
    trained, tmp_path, capsys
):
    dataset, model = trained["dataset"], trained["root"] / "sound.pt"
    out = tmp_path / "sound.json"
    command = ["--params", str(REPO_PARAMS), "test-sound", "--dataset", str(dataset), "--model", str(model)]
    assert main([*command, "--metrics", str(out)]) == 0
    metrics = json.loads(out.read_text())
    tested = trained["manifest"].query("split == 'test'")
    classifier = trained["run"].final.classifier
    answers = [classifier.predict(load_decoded(dataset, clip_id)).material for clip_id in tested["clip_id"]]
    correct = sum(answer == truth for answer, truth in zip(answers, tested["material"], strict=True))
    assert (metrics["test_correct"], metrics["test_clips"]) == (correct, 15)
    assert metrics["test_accuracy"] == correct / 15
    assert (metrics["test_ci_low"], metrics["test_ci_high"]) == pytest.approx(wilson_interval(correct, 15))
    assert (metrics["paper_test_correct"], metrics["paper_test_clips"]) == (14, 15)
    assert list(metrics)[:5] == ["test_accuracy", "test_ci_low", "test_ci_high", "test_correct", "test_clips"]
    assert [clip["source_path"] for clip in metrics["clips"]] == list(tested["source_path"])
    assert [clip["predicted"] for clip in metrics["clips"]] == answers
    assert {clip["source"] for clip in metrics["clips"]} == {"audio.test_source"}
    assert f"test accuracy {correct}/15" in capsys.readouterr().out
    assert evaluate_final_model(model, dataset, 16000) == metrics


def test_test_sound_refuses_a_model_trained_on_another_manifest(trained, tmp_path):
    dataset = tmp_path / "dataset"
    dataset.mkdir()
    (dataset / "clips").symlink_to(trained["dataset"] / "clips")
    other = trained["manifest"].copy()
    other.loc[other["split"] == "val", "split"] = "train"
    other.to_parquet(dataset / "clips.parquet", index=False)
    with pytest.raises(ValueError, match=r"sound\.pt was trained with other parameters: manifest_hash="):
        evaluate_final_model(trained["root"] / "sound.pt", dataset, 16000)


def test_plot_files_hold_the_curves_and_the_pooled_confusion(trained):
    curves = pd.read_csv(trained["root"] / "plots" / "sound_curves.csv")
    assert list(curves.columns) == ["epoch", "train_loss", "val_loss", "val_accuracy"]
    assert curves["epoch"].tolist() == list(range(1, 7))
    assert curves["train_loss"].iloc[-1] < curves["train_loss"].iloc[0]
    confusion = pd.read_csv(trained["root"] / "plots" / "sound_confusion.csv")
    assert list(confusion.columns) == ["actual", "predicted"] and len(confusion) == 2 * 64
    expected = trained_on(trained["manifest"])["material"].value_counts() * 2
    assert confusion["actual"].value_counts().sort_index().equals(expected.sort_index())
    for name in ("sound_curves.png", "sound_confusion.png", "sound_shift.png"):
        assert (trained["root"] / "plots" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_training_again_in_two_processes_writes_the_same_bytes(trained, tmp_path):
    params = trained["params"]
    again = train_into(
        tmp_path,
        trained["dataset"],
        dataclasses.replace(params, train=dataclasses.replace(params.train, workers=2)),
    )
    assert again.seconds["training"] > 0  # wall time is reported, but stored nowhere
    for name in OUTPUTS:
        assert (tmp_path / name).read_bytes() == (trained["root"] / name).read_bytes(), name


def test_checkpoint_round_trip_predicts_the_same(trained):
    in_memory = trained["run"].final.classifier
    n_mels = trained["params"].train.n_mels
    loaded = SoundClassifier.load(
        trained["root"] / "sound.pt", expect={"sample_rate": 16000, "n_mels": n_mels}
    )
    assert loaded.classes == in_memory.classes == CLASSES and loaded.gate_db == in_memory.gate_db
    assert (loaded.sample_rate, loaded.clip_seconds) == (16000, 0.4)
    assert len(loaded.model.members) == 2
    clips = [load_decoded(trained["dataset"], c) for c in trained["manifest"]["clip_id"][:6]]
    np.testing.assert_allclose(
        loaded.class_probabilities(clips), in_memory.class_probabilities(clips), atol=1e-6
    )
    content = torch.load(trained["root"] / "sound.pt", weights_only=True)
    assert content["train_params"]["epochs"] == 6 and content["metrics"]["cv"]["n_clips"] == 64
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


def test_near_silent_knock_is_no_clear_impact(trained):
    classifier = trained["run"].final.classifier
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


def test_out_of_fold_models_hold_out_every_non_test_clip_once_and_never_see_a_test_clip(trained):
    manifest, dataset = trained["manifest"], trained["dataset"]
    path = trained["root"] / "sound_folds.pt"
    folds = OutOfFoldClassifier.load(path, expect={"sample_rate": 16000, "classes": CLASSES})
    non_test = manifest.query("split != 'test'")
    assert folds.clip_ids == frozenset(non_test["clip_id"]) and len(folds.folds) == 3
    assert (folds.classes, folds.sample_rate, folds.clip_seconds) == (CLASSES, 16000, 0.4)
    held_by = pd.Series({clip_id: folds.fold(clip_id) for clip_id in non_test["clip_id"]})
    assert sorted(held_by.unique()) == [0, 1, 2]
    assert (held_by.groupby(non_test.set_index("clip_id")["material"]).nunique() > 1).all()  # stratified
    content = torch.load(path, weights_only=True)
    # each fold's gate is calibrated on exactly the non-test clips it did not hold out
    for fold, classifier in enumerate(folds.folds):
        kept = [c for c in non_test["clip_id"] if held_by[c] != fold]
        assert content["trained_on_clips"][fold] == len(kept)
        assert classifier.gate_db == calibrate_gate(
            [load_decoded(dataset, c) for c in kept], 16000, trained["params"].train.gate_margin_db
        )
    clip_ids = list(non_test["clip_id"][:8])
    clips = [load_decoded(dataset, c) for c in clip_ids]
    batch = folds.predict_many(clips, clip_ids)
    for clip_id, clip, prediction in zip(clip_ids, clips, batch, strict=True):
        alone = folds.predict(clip, clip_id)
        assert alone == folds.folds[held_by[clip_id]].predict(clip)
        assert alone.material == prediction.material
        assert alone.probabilities == pytest.approx(prediction.probabilities, abs=1e-6)
    metrics = json.loads((trained["root"] / "metrics.json").read_text())
    assert metrics["out_of_fold"]["n_clips"] == len(non_test) and metrics["out_of_fold"]["folds"] == 3


def test_out_of_fold_models_refuse_a_test_clip_naming_it_and_the_file(trained):
    path = trained["root"] / "sound_folds.pt"
    folds = OutOfFoldClassifier.load(path)
    test_clip = trained["manifest"].query("split == 'test'")["clip_id"].iloc[0]
    audio = load_decoded(trained["dataset"], test_clip)
    with pytest.raises(ValueError, match=rf"{re.escape(str(path))}.*{re.escape(test_clip)!s}"):
        folds.predict(audio, test_clip)
    with pytest.raises(ValueError, match=r"sample_rate=16000 \(expected 22050\)"):
        OutOfFoldClassifier.load(path, expect={"sample_rate": 22050})
    with pytest.raises(
        ValueError, match=r"format 'matcha-sound-classifier/2', expected 'matcha-sound-folds/1'"
    ):
        OutOfFoldClassifier.load(trained["root"] / "sound.pt")
    final = SoundClassifier.load(trained["root"] / "sound.pt")
    assert final.predict(audio, test_clip) == final.predict(audio)  # one interface, clip id ignored


def test_a_clips_input_does_not_depend_on_its_batch_with_the_per_clip_floor(trained):
    clip = load_decoded(trained["dataset"], trained["manifest"]["clip_id"].iloc[0])
    tone = np.sin(2 * np.pi * 1000 * np.arange(clip.size) / 16000).astype(np.float32)  # all in one band
    for floor, alike in (("clip", True), ("batch", False)):
        train = dataclasses.replace(trained["params"].train, floor=floor, top_db=40.0)
        features = FeatureConfig.from_params(16000, train)
        alone, batched = log_mel_inputs([clip], features), log_mel_inputs([clip, tone], features)[:1]
        assert torch.equal(alone, batched) == alike


def test_nested_cross_validation_chooses_inside_and_shares_the_plain_cv_models(trained, tmp_path):
    params, dataset, manifest = trained["params"], trained["dataset"], trained_on(trained["manifest"])
    train = dataclasses.replace(params.train, epochs=2, ensemble=1, cv=CrossValidation(folds=3, repeats=1))
    features = FeatureConfig.from_params(16000, train)
    data = load_clip_set(manifest, dataset, CLASSES, features, use_augmented=True)
    shifted = ShiftedClips.of(
        data.clips, list(manifest["material"]), list(manifest["clip_id"]), 16000, params.shift, 1
    )
    fewer = dataclasses.replace(train, channels=(4, 8))
    candidates = [Candidate("small", data, features, fewer), Candidate("larger", data, features, train)]
    selections = {c: Selection(c, ("small", "larger")) for c in ("cv", "shift")}
    report = nested_cross_validate(candidates, CLASSES, shifted, 3, params.seed, 1, selections)
    plain = cross_validate(data, CLASSES, features, train, params.seed, shifted)
    larger = report["candidates"]["larger"]
    assert larger["plain"]["accuracy"] == pytest.approx(plain.summary(CLASSES)["accuracy"])
    assert larger["shift"]["accuracy"] == pytest.approx(plain.shift_summary(CLASSES)["session"]["accuracy"])
    sizes = np.array(report["fold_sizes"])
    assert sizes.sum() == 64
    for criterion in ("cv", "shift"):
        nested = report["nested"][criterion]
        for scores, chosen in zip(nested["inner"], nested["chosen"], strict=True):  # ties: the later one
            assert chosen == ("larger" if scores["larger"] >= scores["small"] else "small")
        for kind in ("plain", "shift"):
            by_fold = [
                report["candidates"][name][f"fold_{kind}"][i] for i, name in enumerate(nested["chosen"])
            ]
            assert nested[kind]["accuracy"] == pytest.approx(np.dot(by_fold, sizes) / 64)
            assert nested[kind]["ci_low"] <= nested[kind]["accuracy"] <= nested[kind]["ci_high"]

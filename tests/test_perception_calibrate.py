"""`matcha calibrate` end to end on real clips with a small trained sound model (the test clips'
files away while it runs: it never opens one), then the Perceiver and SentenceLikelihood reading the
file it wrote."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import yaml

from pipeline.audio.manifest import MANIFEST_FILE, read_manifest
from pipeline.audio.prepare import prepare_dataset
from pipeline.audio.sources import SourceFolders
from pipeline.cli import main
from pipeline.params import ProtocolsParams, as_plain, load_params
from pipeline.perception.measured import MeasuredSentences
from pipeline.perception.perceiver import POOL_SPLITS, Perceiver, PerceptionModels
from pipeline.perception.scene import observe_scene
from pipeline.perception.sentences import DescriptionContext
from pipeline.perception.sound import ImpactSounds
from pipeline.protocols import protocol_rules
from pipeline.types import ClipPool, Protocol, SoundMode
from pipeline.world.materials import MATERIALS
from pipeline.world.world import World
from training.checkpoint import FOLDS_FORMAT, save_checkpoint
from training.data import class_order, load_clip_set
from training.features import FeatureConfig
from training.outoffold import collect_out_of_fold, out_of_fold_jobs
from training.recipe import fit_classifiers
from training.train import build_checkpoint, build_folds_checkpoint, train_classifier, trained_on

SMALL_MODEL = {"epochs": 4, "channels": (8, 16), "batch_size": 16}


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory, shared_clips, shared_test_clips, repo_root):
    """Real clips prepared (the release split), a small classifier trained on them, and a short
    calibration run by the CLI while the decoded test clips were away."""
    root = tmp_path_factory.mktemp("calibrate")
    params = load_params(repo_root / "params.yaml")
    params = replace(
        params,
        train=replace(params.train, **SMALL_MODEL),
        calibrate=replace(params.calibrate, objects_per_material=3, sentence_draws=2),
    )
    dataset = root / "dataset"
    sources = SourceFolders(shared_clips, shared_test_clips)
    manifest = prepare_dataset(sources, dataset, params.audio, params.split, params.seed, False).manifest
    result = train_classifier(
        manifest,
        dataset,
        list(params.audio.materials),
        params.audio.sample_rate,
        params.train,
        params.seed,
        use_augmented=False,
    )
    save_checkpoint(root / "sound.pt", build_checkpoint(result, params.train, manifest))
    classes = class_order(manifest, list(params.audio.materials))
    features = FeatureConfig.from_params(params.audio.sample_rate, params.train)
    data = load_clip_set(trained_on(manifest), dataset, classes, features, use_augmented=False)
    plan = out_of_fold_jobs(data, features, params.train, params.seed)
    folds = collect_out_of_fold(data, plan, fit_classifiers(plan.jobs, classes, 1, "out-of-fold models"))
    save_checkpoint(
        root / "sound_folds.pt", build_folds_checkpoint(folds, params.train, manifest), FOLDS_FORMAT
    )
    params_path = root / "params.yaml"
    params_path.write_text(yaml.safe_dump(as_plain(params)))
    tested = [
        dataset / "clips" / f"{clip_id}.wav" for clip_id in manifest.query("split == 'test'")["clip_id"]
    ]
    away = root / "away"
    away.mkdir()
    for path in tested:  # a test clip opened by the calibration would be a FileNotFoundError
        path.rename(away / path.name)
    code = main(
        [
            "--params",
            str(params_path),
            "calibrate",
            "--sound-folds",
            str(root / "sound_folds.pt"),
            "--dataset",
            str(dataset),
            "--out",
            str(root / "perception.json"),
            "--plot",
            str(root / "cal.png"),
        ]
    )
    for path in tested:
        (away / path.name).rename(path)
    assert code == 0
    return {"root": root, "dataset": dataset, "params": params}


def test_evaluation_knocks_play_the_test_clips_and_the_held_out_pool_the_others(calibrated):
    manifest = read_manifest(calibrated["dataset"] / MANIFEST_FILE)
    for pool, source in ((ClipPool.EVALUATION, "audio.test_source"), (ClipPool.HELD_OUT, "audio.source")):
        sounds = ImpactSounds(calibrated["dataset"], POOL_SPLITS[pool], 16000, -40.0)
        played = [clip for material in MATERIALS for clip in sounds.recordings(material)]
        expected = manifest.loc[manifest["source"] == source, "clip_id"]
        assert sorted(played) == sorted(expected)
    assert (
        len(ImpactSounds(calibrated["dataset"], POOL_SPLITS[ClipPool.EVALUATION], 16000, -40.0).origins) == 15
    )


def test_calibration_file_holds_thresholds_and_sentence_counts(calibrated):
    content = json.loads((calibrated["root"] / "perception.json").read_text())
    assert content["objects"] == 3 * len(MATERIALS)
    thresholds = content["haptic_thresholds"]
    fibre, metal = content["readings"]["fibre"], content["readings"]["metal"]
    assert fibre["stiffness"]["max"] < thresholds["soft"] < metal["stiffness"]["min"]
    assert fibre["temperature_drop_c"]["max"] < thresholds["cold"] <= metal["temperature_drop_c"]["min"]
    assert [b["material"] for b in content["weight_bands"]] == [
        "fibre",
        "plastic",
        "ceramic",
        "glass",
        "metal",
    ]
    for skill, tables in (
        ("knock_on", ("distinct", "indistinct")),
        ("touch", ("touch",)),
        ("weigh", ("adjective",)),
    ):
        for table in tables:
            counts = content["sentences"]["extended"][skill][table]
            per_material = {m: sum(c.get(m, 0) for c in counts.values()) for m in MATERIALS}
            assert per_material == dict.fromkeys(MATERIALS, 3 * 2)
    # fibre has no recordings: its knock is a near-silent thud, heard as no clear impact
    extended = content["sentences"]["extended"]["knock_on"]["distinct"]
    assert extended["There is no obvious impact sound."]["fibre"] == 6
    # the paper protocol: only knocks are counted (its touch and weight words are fixed by rule)
    paper = content["sentences"]["paper"]
    assert set(paper) == {"knock_on"} and set(paper["knock_on"]) == {"distinct", "indistinct"}
    assert paper["knock_on"]["distinct"]["It is made of fibre."]["fibre"] == 6
    assert (calibrated["root"] / "cal.png").stat().st_size > 10_000


def test_calibration_knocks_only_clips_outside_the_test_split(calibrated):
    """The calibration hears the held-out pool through the out-of-fold models: a test clip would be
    refused by them, so counting sentences at all shows no test clip was played."""
    from training.predict import OutOfFoldClassifier

    manifest = read_manifest(calibrated["dataset"] / MANIFEST_FILE)
    folds = OutOfFoldClassifier.load(calibrated["root"] / "sound_folds.pt")
    test_clips = set(manifest.loc[manifest["split"] == "test", "clip_id"])
    assert test_clips and not test_clips & folds.clip_ids
    with pytest.raises(ValueError, match="no fold model that held out"):
        folds.predict(np.zeros(16000, np.float32), sorted(test_clips)[0])


@pytest.fixture(scope="module")
def scene_results(calibrated):
    world = World(calibrated["params"].world, render=False)
    scene, _ = observe_scene(world, 21)
    results = {
        (obj.object_id, skill): world.execute(skill, obj.object_id)
        for obj in scene.objects
        for skill in ("knock_on", "touch", "weigh")
    }
    results[(scene.target_id, "pick_up")] = world.execute("pick_up", scene.target_id)
    world.close()
    return scene, results


def _models(calibrated) -> PerceptionModels:
    root = calibrated["root"]
    return PerceptionModels.from_files(
        root / "perception.json", root / "sound.pt", calibrated["dataset"], ClipPool.EVALUATION
    )


def _perceiver(calibrated, sound_mode="distinct", weight_mode="adjective", seed=0):
    context = DescriptionContext(seed, SoundMode(sound_mode), weight_mode)
    return Perceiver(_models(calibrated), MeasuredSentences(), context)


def test_perceiver_describes_every_skill(calibrated, scene_results):
    scene, results = scene_results
    manifest = read_manifest(calibrated["dataset"] / MANIFEST_FILE)
    perceiver = _perceiver(calibrated)
    numeric = _perceiver(calibrated, weight_mode="numeric")
    for (object_id, skill), result in results.items():
        obj = scene.by_id(object_id)
        feedback = perceiver.describe(obj, result)
        if skill == "knock_on":
            assert (
                feedback.modality == "sound" and feedback.audio is not None and feedback.audio_rate == 16000
            )
            assert feedback.audio.dtype == np.float32 and feedback.evidence["probabilities"]
            recording = feedback.recording
            assert recording.object_id == object_id and recording.gain == feedback.evidence["gain"]
            if obj.truth.material == "fibre":
                assert feedback.evidence["clip_id"] is None
                assert feedback.text == "There is no obvious impact sound."
                assert (recording.clip_id, recording.path, recording.sha256) == ("", "", "")
            else:  # an evaluation knock: one of the release's test clips, named by file and sha256
                clip = manifest.set_index("clip_id").loc[feedback.evidence["clip_id"]]
                assert recording.clip_id == feedback.evidence["clip_id"]
                assert (recording.source, recording.path) == ("audio.test_source", clip["source_path"])
                assert recording.path.startswith(f"{obj.truth.material}/")
                assert recording.sha256 == clip["sha256"] and recording.crop_start_s == 0.0
            assert feedback.text.startswith(("It is probably made of", "It could be", "There is no"))
        elif skill == "touch":
            assert feedback.modality == "haptics" and feedback.text.startswith("It feels ")
            assert ("soft" in feedback.text or "flexible" in feedback.text) == obj.truth.soft
        elif skill == "weigh":
            assert feedback.modality == "weight" and feedback.text.startswith("It weighs ")
            grams = round(result.readings.mass_g)
            assert numeric.describe(obj, result).text == f"It weighs {grams}g."
        else:
            assert feedback.modality == "action" and feedback.text == "It is in the container."


def test_perceiver_is_deterministic_and_indistinct_uses_table_1_words(calibrated, scene_results):
    scene, results = scene_results
    first = [
        _perceiver(calibrated, "indistinct", seed=3).describe(scene.by_id(o), r).text
        for (o, _), r in results.items()
    ]
    again = [
        _perceiver(calibrated, "indistinct", seed=3).describe(scene.by_id(o), r).text
        for (o, _), r in results.items()
    ]
    assert first == again
    knocks = [t for t, ((_, skill), _) in zip(first, results.items(), strict=True) if skill == "knock_on"]
    assert all(t.startswith("It sounds ") for t in knocks)


def test_likelihood_of_the_written_file_points_to_the_right_material(calibrated):
    extended = protocol_rules(Protocol.EXTENDED, ProtocolsParams())
    likelihood = extended.likelihood(calibrated["root"] / "perception.json")
    heavy = likelihood.likelihood("weigh", "It weighs heavy.")
    assert max(heavy, key=heavy.get) == "metal"
    silent = likelihood.likelihood("knock_on", "There is no obvious impact sound.")
    assert max(silent, key=silent.get) == "fibre"
    grams = likelihood.likelihood("weigh", "It weighs 10g.")
    assert max(grams, key=grams.get) == "fibre"


def test_perception_models_refuse_missing_files(calibrated, tmp_path):
    root = calibrated["root"]
    with pytest.raises(FileNotFoundError, match=r"perception\.json"):
        PerceptionModels.from_files(
            tmp_path / "perception.json", root / "sound.pt", calibrated["dataset"], ClipPool.EVALUATION
        )


def test_calibrate_command_names_missing_sound_folds(tmp_path, capsys, repo_root):
    code = main(
        [
            "--params",
            str(repo_root / "params.yaml"),
            "calibrate",
            "--sound-folds",
            str(tmp_path / "x.pt"),
            "--out",
            str(tmp_path / "p.json"),
        ]
    )
    assert code == 2
    assert "x.pt" in capsys.readouterr().err
    assert not (tmp_path / "p.json").exists()

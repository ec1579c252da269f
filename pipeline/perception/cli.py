"""Subcommands of the perception part: `matcha predict`, `matcha world demo` (`matcha calibrate`,
which counts every protocol's sentences, is registered by `pipeline.protocols.cli`)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from pipeline.params import Params
from pipeline.paths import DATASET_DIR, PERCEPTION_CALIBRATION, SOUND_MODEL
from pipeline.types import SKILLS, ClipPool, SoundMode


def run_predict(args: argparse.Namespace, params: Params | None) -> int:
    """Classify each file and print the material, the class probabilities and both sentences.

    A file that cannot be classified is reported on its own line (with `--json`: an object with
    "path" and "error") and the others go on; the exit status is 1 when any file failed. Only the
    part of a long file the classifier hears is read (`read_impact_window`).
    """
    import sys

    import numpy as np
    import torch

    from pipeline.audio.reader import AudioReadError, read_impact_window
    from pipeline.perception.vocabulary import distinct_sound_sentence, indistinct_sound_sentence
    from training.predict import SoundClassifier
    from training.prediction import NO_CLEAR_IMPACT

    torch.set_num_threads(1)  # one small clip at a time: extra threads only contend
    classifier = SoundClassifier.load(args.model)
    rng = np.random.default_rng(args.seed)
    failed = 0
    for name in args.files:
        try:
            clip = read_impact_window(
                Path(name), classifier.sample_rate, classifier.clip_seconds, classifier.features.pre_onset_s
            )
            prediction = classifier.predict(clip.audio)
        except ValueError as error:  # unreadable audio (AudioReadError) or audio predict refuses
            failed += 1
            reason = error.reason if isinstance(error, AudioReadError) else str(error)
            if args.json:
                print(json.dumps({"path": name, "error": reason}), flush=True)
            else:
                print(f"{name}: error: {reason}", file=sys.stderr, flush=True)
            continue
        result = {
            "path": name,
            "material": prediction.material,
            "probabilities": prediction.probabilities,
            "distinct": distinct_sound_sentence(prediction.probabilities),
            "indistinct": indistinct_sound_sentence(prediction.material, rng),
        }
        if args.json:
            print(json.dumps(result), flush=True)
            continue
        ranked = sorted(prediction.probabilities.items(), key=lambda item: item[1], reverse=True)
        print(f"{name}: {prediction.material or NO_CLEAR_IMPACT}")
        print("  " + ", ".join(f"{label} {p:.1%}" for label, p in ranked))
        print(f"  distinct:   {result['distinct']}")
        print(f"  indistinct: {result['indistinct']}", flush=True)
    if failed:
        print(
            f"matcha predict: {failed} of {len(args.files)} file(s) could not be classified", file=sys.stderr
        )
    return 1 if failed else 0


def _demo_perceivers(args: argparse.Namespace, params: Params) -> dict[SoundMode, object] | None:
    """Perceivers of the extended protocol's sentences for both sound modes, or None (with a note)
    when calibration or sound model is missing."""
    from pipeline.perception.measured import MeasuredSentences
    from pipeline.perception.perceiver import Perceiver, PerceptionModels
    from pipeline.perception.sentences import DescriptionContext

    missing = [str(p) for p in (args.calibration, args.sound_model) if not Path(p).is_file()]
    if missing:
        print(f"note: {', '.join(missing)} not found: showing readings only (run `dvc repro calibrate`)")
        return None
    models = PerceptionModels.from_files(
        Path(args.calibration), Path(args.sound_model), Path(args.dataset), ClipPool.EVALUATION
    )
    weight_mode = str(params.protocols.extended.weight_mode)
    return {
        mode: Perceiver(models, MeasuredSentences(), DescriptionContext(args.seed, mode, weight_mode))
        for mode in SoundMode
    }


def run_world_demo(args: argparse.Namespace, params: Params) -> int:
    """Run every skill on every object of one scene; print readings and sentences, save frames as PNG."""
    from PIL import Image

    from pipeline.perception.scene import observe_scene
    from pipeline.world.world import World

    world = World(params.world, render=True)
    perceivers = _demo_perceivers(args, params)
    scene, frame = observe_scene(world, args.seed)
    out = Path(args.out or f"plots/world_demo/seed{args.seed}")
    out.mkdir(parents=True, exist_ok=True)
    Image.fromarray(frame.rgb).save(out / "scene.png")
    print(f'Human: "{scene.instruction}" in the scene contains [{", ".join(scene.names)}]')
    for obj in scene.objects:
        truth = obj.truth
        print(
            f"  {obj.name} ({obj.object_id}): {truth.material}, {truth.mass_kg * 1000:.1f} g, "
            f"{'soft' if truth.soft else 'hard'}{'  <- target' if obj.object_id == scene.target_id else ''}"
        )
    for skill in SKILLS:
        for obj in scene.objects:
            result = world.execute(skill, obj.object_id)
            values = result.readings.as_dict() if result.readings is not None else {}
            readings = ", ".join(f"{k}={v:.4g}" for k, v in values.items())
            status = "ok" if result.motion_ok else f"FAILED: {result.failure}"
            print(
                f"> robot.{skill}({obj.name})  [{status}; "
                f"t={result.t_start:.2f}-{result.t_end:.2f} s] {readings}"
            )
            if perceivers is not None:
                for mode, perceiver in perceivers.items():
                    if mode is SoundMode.INDISTINCT and skill != "knock_on":
                        continue
                    label = f"Feedback ({mode})" if skill == "knock_on" else "Feedback"
                    print(f"  {label}: {perceiver.describe(obj, result).text}")
            for frame in result.frames:
                Image.fromarray(frame.rgb).save(out / f"{skill}_{obj.object_id}.png")
    world.close()
    print(f"frames saved under {out}/")
    return 0


def register(sub: argparse._SubParsersAction) -> None:
    """Add `predict` and `world demo` to the `matcha` parser."""
    predict = sub.add_parser(
        "predict",
        help="name the material of impact-sound files (a file that fails is reported, the rest go on)",
    )
    predict.add_argument("files", nargs="+", metavar="FILE", help="audio files (WAV or OGG, any rate)")
    predict.add_argument("--model", default=str(SOUND_MODEL), help=f"checkpoint (default: {SOUND_MODEL})")
    predict.add_argument(
        "--json", action="store_true", help='print one JSON object per file ({"path", "error"} for a failure)'
    )
    predict.add_argument("--seed", type=int, default=0, help="seed for the choice of indistinct adjective")
    predict.set_defaults(handler=run_predict, needs_params=False)

    world = sub.add_parser("world", help="the MuJoCo world")
    world_sub = world.add_subparsers(dest="world_command", required=True, metavar="WORLD_COMMAND")
    demo = world_sub.add_parser("demo", help="run every skill on every object of one scene")
    demo.add_argument("--seed", type=int, required=True, help="scenario seed")
    demo.add_argument(
        "--out", default=None, help="folder for the PNG frames (default plots/world_demo/seed<N>)"
    )
    demo.add_argument("--calibration", default=str(PERCEPTION_CALIBRATION), help="perception calibration")
    demo.add_argument("--sound-model", default=str(SOUND_MODEL), help="trained sound classifier")
    demo.add_argument("--dataset", default=str(DATASET_DIR), help="folder of clips.parquet and clips/")
    demo.set_defaults(handler=run_world_demo)

"""Stage `calibrate`: sample many objects per material, run each skill on them in the MuJoCo world,
fit the perception thresholds and count each protocol's sentences per material → models/perception.json.

The knocks play the held-out clip pool (every split but test), each clip classified by the
cross-validation model that did not train on it: nothing fitted here hears an evaluation clip, and
the classifier behaves as it does on the evaluation clips, which the final model never trained on.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from tqdm import tqdm

from pipeline.params import Params, WorldParams
from pipeline.perception.calibration import (
    Calibration,
    fit_haptic_thresholds,
    fit_weight_bands,
    reading_stats,
    touch_density,
    weight_density,
)
from pipeline.perception.lazy_classifier import ClipClassifier
from pipeline.perception.likelihood import canonical_sentence
from pipeline.perception.perceiver import POOL_SPLITS, Perceiver, PerceptionModels
from pipeline.perception.scene import observe_scene
from pipeline.perception.sentences import DescriptionContext, SentenceRules
from pipeline.perception.sound import ImpactSounds
from pipeline.types import EXPLORING_SKILLS, ClipPool, SceneObject, SkillResult, SoundMode, Trajectory
from pipeline.world.materials import MATERIALS
from pipeline.world.world import World


@dataclass
class Measured:
    """One object's skill results (trajectories dropped) and its ground truth."""

    obj: SceneObject
    results: dict[str, SkillResult]


def _without_trajectory(result: SkillResult) -> SkillResult:
    empty = Trajectory(
        time=np.zeros(0),
        joint_names=[],
        qpos=np.zeros((0, 0)),
        qvel=np.zeros((0, 0)),
        effort=np.zeros((0, 0)),
        ee_pose=np.zeros((0, 7)),
        body_names=[],
        body_poses=np.zeros((0, 0, 7)),
        wrist_wrench=np.zeros((0, 6)),
        fingertip_touch=np.zeros((0, 0)),
    )
    return replace(result, trajectory=empty, frames=[])


def measure_objects(
    world_params: WorldParams, per_material: int, first_scene_seed: int
) -> tuple[list[Measured], int]:
    """Run knock_on, touch and weigh on sampled scenes until every material has `per_material` objects.

    Returns the measured objects and the number of motions that failed (those objects are skipped).
    """
    world = World(world_params, render=False)
    counts: dict[str, int] = dict.fromkeys(MATERIALS, 0)
    measured: list[Measured] = []
    failures = 0
    progress = tqdm(total=per_material * len(counts), desc="calibrate: objects", unit="object")
    scene_seed = first_scene_seed
    try:
        while min(counts.values()) < per_material:
            scene, _frame = observe_scene(world, scene_seed)
            scene_seed += 1
            for obj in scene.objects:
                if counts[obj.truth.material] >= per_material:
                    continue
                results = {skill: world.execute(skill, obj.object_id) for skill in EXPLORING_SKILLS}
                if not all(r.motion_ok for r in results.values()):
                    failures += 1
                    continue
                measured.append(Measured(obj, {k: _without_trajectory(r) for k, r in results.items()}))
                counts[obj.truth.material] += 1
                progress.update(1)
    finally:
        world.close()
        progress.close()
    return measured, failures


def readings_table(measured: list[Measured]) -> pd.DataFrame:
    """One row per object: material, soft, true mass and every skill reading."""
    rows = []
    for item in measured:
        row: dict[str, Any] = {
            "material": item.obj.truth.material,
            "soft": item.obj.truth.soft,
            "true_mass_g": item.obj.truth.mass_kg * 1000.0,
        }
        for result in item.results.values():
            row.update(result.readings.as_dict())
        rows.append(row)
    return pd.DataFrame(rows)


class CachedClassifier:
    """A sound classifier that remembers its prediction for audio it has heard before.

    Calibration plays the same clips at the same gains many times (both sound modes, every draw).
    """

    def __init__(self, classifier: ClipClassifier):
        self.classifier = classifier
        self.sample_rate = classifier.sample_rate
        self._seen: dict[tuple[str | None, bytes], object] = {}

    def predict(self, audio: np.ndarray, clip_id: str | None = None):
        key = (clip_id, hashlib.blake2b(np.ascontiguousarray(audio).tobytes(), digest_size=16).digest())
        if key not in self._seen:
            self._seen[key] = self.classifier.predict(audio, clip_id)
        return self._seen[key]


def count_sentences(
    measured: list[Measured],
    models: PerceptionModels,
    rules: SentenceRules,
    draws: int,
    seed: int,
    label: str,
) -> dict[str, dict[str, dict[str, dict[str, int]]]]:
    """skill -> table -> canonical sentence -> material -> how often the sentence model `rules` said
    it, over `draws` per object (each draw is a new episode seed: new clips and assigned phrases)."""
    counts: dict[str, dict[str, dict[str, dict[str, int]]]] = {}
    for draw in tqdm(range(draws), desc=f"calibrate: {label} sentences", unit="draw"):
        for table_spec in rules.counted_tables:
            context = DescriptionContext(
                seed + draw, SoundMode(table_spec.sound_mode), table_spec.weight_mode
            )
            perceiver = Perceiver(models, rules, context)
            table = counts.setdefault(table_spec.skill, {}).setdefault(table_spec.name, {})
            for item in measured:
                text = canonical_sentence(perceiver.describe(item.obj, item.results[table_spec.skill]).text)
                by_material = table.setdefault(text, {})
                by_material[item.obj.truth.material] = by_material.get(item.obj.truth.material, 0) + 1
    return counts


def run_calibration(
    params: Params,
    sound_folds_path: Path,
    dataset_dir: Path,
    out_path: Path,
    plot_path: Path | None,
    sentence_models: Mapping[str, SentenceRules],
) -> Calibration:
    """The whole stage: measure, fit, count each protocol's sentences (`sentence_models`: protocol
    name → its sentence model), write the calibration (and its plot)."""
    import torch

    from training.predict import OutOfFoldClassifier

    torch.set_num_threads(1)  # many small predictions: threads only contend on 2 cores
    settings = params.calibrate
    seed = params.seed
    classifier = OutOfFoldClassifier.load(sound_folds_path, expect={"sample_rate": params.audio.sample_rate})
    sounds = ImpactSounds(
        dataset_dir, POOL_SPLITS[ClipPool.HELD_OUT], classifier.sample_rate, settings.thud_level_db
    )
    measured, failures = measure_objects(
        params.world, settings.objects_per_material, settings.first_scene_seed
    )
    table = readings_table(measured)
    calibration = Calibration(
        materials=list(MATERIALS),
        haptic_thresholds=fit_haptic_thresholds(table),
        weight_bands=fit_weight_bands(table),
        reference_impulse={m: float(g["impulse"].median()) for m, g in table.groupby("material")},
        thud_level_db=settings.thud_level_db,
        sample_rate=classifier.sample_rate,
        weight_density=weight_density(table),
        touch_density=touch_density(table),
        readings=reading_stats(table),
        objects=len(table),
        seed=seed,
    )
    models = PerceptionModels(calibration, CachedClassifier(classifier), sounds, ClipPool.HELD_OUT)
    calibration.sentences = {
        name: count_sentences(measured, models, rules, settings.sentence_draws, seed, name)
        for name, rules in sentence_models.items()
        if rules.counted_tables
    }
    calibration.save(out_path)
    if plot_path is not None:
        from pipeline.perception.plots import plot_readings

        plot_readings(table, calibration, plot_path)
    if failures:
        print(f"calibrate: {failures} object(s) skipped because a motion failed")
    return calibration

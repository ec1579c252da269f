"""The perceiver: one skill's raw readings → the sentence the agent is told (pipeline.types.Feedback).

The models (calibration, sound classifier, recorded clips) are loaded once (`PerceptionModels.load`);
a perceiver is cheap to build from them for every episode. What the sentences are is the protocol's
sentence model (`pipeline.perception.sentences.SentenceRules`); the perceiver runs it and records the
evidence each sentence was based on.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.paths import DATASET_DIR, PERCEPTION_CALIBRATION, SOUND_FOLDS, SOUND_MODEL
from pipeline.perception.calibration import Calibration
from pipeline.perception.haptics import ADJECTIVES, adjective_holds, touch_material
from pipeline.perception.lazy_classifier import ClassifierOnFirstUse, ClipClassifier
from pipeline.perception.sentences import DescriptionContext, SentenceRules
from pipeline.perception.sound import ImpactSounds
from pipeline.perception.weight import weight_band
from pipeline.types import (
    ClipPool,
    Feedback,
    KnockReadings,
    SceneObject,
    Skill,
    SkillResult,
    TouchReadings,
    WeighReadings,
)

POOL_SPLITS: dict[ClipPool, tuple[str, ...]] = {
    ClipPool.EVALUATION: ("test",),
    ClipPool.HELD_OUT: ("train", "val"),
}


@dataclass(frozen=True)
class PerceptionModels:
    """What every perceiver of a process shares: calibration, sound model and the clip pool."""

    calibration: Calibration
    classifier: ClipClassifier
    sounds: ImpactSounds
    pool: ClipPool

    @classmethod
    def load(cls, root: Path, pool: ClipPool) -> PerceptionModels:
        """The models of a checkout at `root` for clip `pool` (evaluation: the test clips and the
        final model; held out: the other clips and the out-of-fold models)."""
        root = Path(root)
        model = SOUND_MODEL if pool is ClipPool.EVALUATION else SOUND_FOLDS
        return cls.from_files(root / PERCEPTION_CALIBRATION, root / model, root / DATASET_DIR, pool)

    @classmethod
    def from_files(
        cls, calibration_path: Path, sound_model_path: Path, dataset_dir: Path, pool: ClipPool
    ) -> PerceptionModels:
        """The models from their files (`sound_model_path`: the final model for the evaluation pool,
        the out-of-fold models for the held-out pool; read at the first knock)."""
        calibration = Calibration.load(calibration_path)
        expect = {"sample_rate": calibration.sample_rate}
        load = partial(_load_classifier, sound_model_path, pool, expect)
        classifier = ClassifierOnFirstUse(sound_model_path, load, calibration.sample_rate)
        sounds = ImpactSounds(
            dataset_dir, POOL_SPLITS[pool], calibration.sample_rate, calibration.thud_level_db
        )
        return cls(calibration, classifier, sounds, pool)


def _load_classifier(path: Path, pool: ClipPool, expect: dict[str, Any]) -> ClipClassifier:
    """The final model (evaluation pool) or the out-of-fold models (held-out pool) at `path`."""
    from training.predict import OutOfFoldClassifier, SoundClassifier

    loader = SoundClassifier if pool is ClipPool.EVALUATION else OutOfFoldClassifier
    return loader.load(path, expect=expect)


class Perceiver:
    """Describes one episode's skill results with `models` under a protocol's `rules`."""

    def __init__(self, models: PerceptionModels, rules: SentenceRules, context: DescriptionContext) -> None:
        self.models = models
        self.rules = rules
        self.context = context

    def rng_for(self, obj: SceneObject, result: SkillResult) -> np.random.Generator:
        """Random stream of one description: fixed by the episode seed, the object and the skill's time."""
        key = f"{obj.object_id}|{result.skill}|{result.t_start:.6f}|{obj.truth.mass_kg:.9f}".encode()
        return np.random.default_rng([self.context.seed, zlib.crc32(key)])

    def describe(self, obj: SceneObject, result: SkillResult) -> Feedback:
        """The sentence for `result` of a skill on `obj`, with the evidence it was based on."""
        rng = self.rng_for(obj, result)
        evidence: dict[str, Any] = {
            "readings": result.readings.as_dict() if result.readings is not None else {},
            "motion_ok": result.motion_ok,
            "failure": result.failure,
            "failure_kind": result.failure_kind,
        }
        if result.skill is Skill.PICK_UP:
            evidence["in_container"] = result.in_container
            return Feedback(text=self.rules.pick(result), modality="action", evidence=evidence)
        if not result.motion_ok:
            return Feedback(text=self.rules.failure(result), modality="action", evidence=evidence)
        readings = result.readings
        calibration, context = self.models.calibration, self.context
        if isinstance(readings, KnockReadings):
            clip = self.rules.clip(obj, readings, self.models.sounds, calibration, context, rng)
            prediction = self.models.classifier.predict(clip.audio, clip.clip_id)
            evidence.update(
                sound_mode=context.sound_mode,
                clip_id=clip.clip_id,
                clip_pool=self.models.pool,
                gain=clip.gain,
                predicted=prediction.material,
                probabilities=dict(prediction.probabilities),
            )
            text = self.rules.sound(obj, clip, prediction, context, rng)
            return Feedback(
                text=text,
                modality="sound",
                evidence=evidence,
                audio=clip.audio,
                audio_rate=clip.sample_rate,
                recording=self.models.sounds.recording(obj.object_id, clip),
            )
        if isinstance(readings, TouchReadings):
            thresholds = calibration.haptic_thresholds
            evidence["adjectives"] = [w for w in ADJECTIVES if adjective_holds(w, readings, thresholds)]
            evidence["indicated_material"] = touch_material(readings, calibration.touch_density)
            text = self.rules.touch(obj, readings, calibration, context, rng)
            return Feedback(text=text, modality="haptics", evidence=evidence)
        if isinstance(readings, WeighReadings):
            evidence.update(
                weight_mode=context.weight_mode, band=weight_band(readings.mass_g, calibration.weight_bands)
            )
            text = self.rules.weight(obj, readings, calibration, context, rng)
            return Feedback(text=text, modality="weight", evidence=evidence)
        raise ValueError(f"no sentence for the readings of skill {result.skill!r}: {readings!r}")

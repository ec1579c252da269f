"""The perceiver: one skill's raw readings → the sentence the agent is told (pipeline.types.Feedback).

The protocol picks the sentence model: `extended` says what the readings measure (the most specific
Table 1 phrase that holds, the weight band's words or grams, the extended sound sentences);
`paper` assigns each object Table 1 phrases of the material its readings indicate and phrases
knocks as the paper does (pipeline.perception.paper_words).
"""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np

from pipeline.perception.calibration import Calibration
from pipeline.perception.haptics import ADJECTIVES, adjective_holds, haptic_sentence
from pipeline.perception.paper_words import (
    paper_sound_sentence,
    paper_touch_sentence,
    paper_weight_sentence,
    touch_material,
)
from pipeline.perception.sound import ImpactClip, ImpactSounds, impact_gain, sound_sentence
from pipeline.perception.weight import weight_band, weight_sentence
from pipeline.types import (
    Feedback,
    KnockReadings,
    Protocol,
    SceneObject,
    SkillResult,
    SoundMode,
    TouchReadings,
    WeighReadings,
    WeightMode,
)


def failure_sentence(result: SkillResult) -> str:
    """What the agent hears when a motion failed, or when a pick did not end in the container."""
    if result.motion_ok:
        return "It is not in the container."
    reason = result.failure or ""
    if "out of reach" in reason:
        return "The robot cannot reach it."
    if result.skill == "pick_up":
        return "The grasp failed."
    if "slipped" in reason:
        return "It slipped out of the grasp."
    return f"The robot failed to {result.skill.replace('_', ' ')} it."


class Perceiver:
    """Turns SkillResults into Feedback with the calibrated thresholds and the trained sound model."""

    def __init__(
        self,
        calibration_path: Path,
        sound_model_path: Path,
        dataset_dir: Path,
        sound_mode: str,
        weight_mode: str,
        seed: int,
        protocol: Protocol,
    ):
        from training.predict import SoundClassifier

        calibration = Calibration.load(calibration_path)
        classifier = SoundClassifier.load(sound_model_path, expect={"sample_rate": calibration.sample_rate})
        sounds = ImpactSounds(dataset_dir, classifier.sample_rate, calibration.thud_level_db)
        self._setup(calibration, classifier, sounds, sound_mode, weight_mode, seed, protocol)

    @classmethod
    def from_parts(
        cls,
        calibration: Calibration,
        classifier,
        sounds: ImpactSounds,
        sound_mode: str,
        weight_mode: str,
        seed: int,
        protocol: Protocol,
    ) -> Perceiver:
        """A perceiver from objects already in memory (used by `matcha calibrate` and tests)."""
        perceiver = cls.__new__(cls)
        perceiver._setup(calibration, classifier, sounds, sound_mode, weight_mode, seed, protocol)
        return perceiver

    def _setup(self, calibration, classifier, sounds, sound_mode, weight_mode, seed, protocol) -> None:
        sound_mode = SoundMode.parse(sound_mode, "sound mode")
        weight_mode = WeightMode.parse(weight_mode, "weight mode")
        self.calibration, self.classifier, self.sounds = calibration, classifier, sounds
        self.sound_mode, self.weight_mode, self.seed = sound_mode, weight_mode, int(seed)
        self.protocol = Protocol(protocol)

    @staticmethod
    def object_key(obj: SceneObject) -> str:
        """Names an object within its episode (and apart from other scenes' objects of the same id)."""
        return f"{obj.object_id}|{obj.truth.mass_kg:.9f}"

    def rng_for(self, obj: SceneObject, result: SkillResult) -> np.random.Generator:
        """Random stream of one description: fixed by the perceiver seed, the object and the skill's time."""
        key = f"{obj.object_id}|{result.skill}|{result.t_start:.6f}|{obj.truth.mass_kg:.9f}".encode()
        return np.random.default_rng([self.seed, zlib.crc32(key)])

    def hear(self, material: str, readings: KnockReadings, rng: np.random.Generator):
        """The clip a knock plays and the classifier's prediction for it."""
        gain = impact_gain(readings.impulse, self.calibration.reference_impulse.get(material, 0.0))
        clip: ImpactClip = self.sounds.play(material, gain, rng)
        return clip, self.classifier.predict(clip.audio)

    def describe(self, obj: SceneObject, result: SkillResult) -> Feedback:
        """The sentence for `result` of a skill on `obj`, with the evidence it was based on."""
        rng = self.rng_for(obj, result)
        evidence: dict = {
            "readings": result.readings.as_dict() if result.readings is not None else {},
            "motion_ok": result.motion_ok,
            "failure": result.failure,
        }
        if result.skill == "pick_up":
            text = "It is in the container." if result.in_container else failure_sentence(result)
            return Feedback(
                text=text, modality="action", evidence={**evidence, "in_container": result.in_container}
            )
        if not result.motion_ok:
            return Feedback(text=failure_sentence(result), modality="action", evidence=evidence)
        readings = result.readings
        paper = self.protocol is Protocol.PAPER
        if isinstance(readings, KnockReadings):
            clip, prediction = self.hear(obj.truth.material, readings, rng)
            if not paper:
                text = sound_sentence(prediction.probabilities, prediction.material, self.sound_mode, rng)
            elif clip.clip_id is None:  # no recording of this material: the paper knows it for certain
                text = paper_sound_sentence({obj.truth.material: 1.0}, self.sound_mode, rng)
            else:
                text = paper_sound_sentence(prediction.probabilities, self.sound_mode, rng)
            evidence.update(
                protocol=self.protocol,
                sound_mode=self.sound_mode,
                clip_id=clip.clip_id,
                gain=clip.gain,
                predicted=prediction.material,
                probabilities=dict(prediction.probabilities),
            )
            return Feedback(
                text=text, modality="sound", evidence=evidence, audio=clip.audio, audio_rate=clip.sample_rate
            )
        if isinstance(readings, TouchReadings):
            thresholds = self.calibration.haptic_thresholds
            evidence["adjectives"] = [w for w in ADJECTIVES if adjective_holds(w, readings, thresholds)]
            if paper:
                material = touch_material(readings, self.calibration.touch_density)
                evidence["indicated_material"] = material
                text = paper_touch_sentence(material, self.seed, self.object_key(obj))
            else:
                text = haptic_sentence(readings, thresholds, rng)
            return Feedback(text=text, modality="haptics", evidence=evidence)
        if isinstance(readings, WeighReadings):
            mass, bands = readings.mass_g, self.calibration.weight_bands
            evidence.update(weight_mode=self.weight_mode, band=weight_band(mass, bands))
            if paper:
                text = paper_weight_sentence(mass, bands, self.seed, self.object_key(obj))
            else:
                text = weight_sentence(mass, self.weight_mode, bands, rng)
            return Feedback(text=text, modality="weight", evidence=evidence)
        raise ValueError(f"no sentence for the readings of skill {result.skill!r}: {readings!r}")

"""The extended protocol's sentence model: sentences say what the readings measure.

Touch: the most specific Table 1 phrase whose adjectives all hold for the calibrated thresholds;
weight: the band's Table 1 adjectives or the grams (`protocols.extended.weight_mode`); knock: a new
recording of the material each time, as loud as the arm hit it, classified and put as the
classifier's verdict (distinct) or one Table 1 adjective of the heard material (indistinct).
"""

from __future__ import annotations

import re

import numpy as np

from pipeline.perception.calibration import Calibration
from pipeline.perception.haptics import haptic_sentence
from pipeline.perception.sentences import CountedTable, DescriptionContext, SentenceTable
from pipeline.perception.sound import ImpactClip, ImpactSounds, impact_gain, sound_sentence
from pipeline.perception.vocabulary import DESCRIPTIONS, NO_IMPACT_MATERIAL, NO_IMPACT_SENTENCE
from pipeline.perception.weight import weight_sentence
from pipeline.types import (
    FailureKind,
    KnockReadings,
    SceneObject,
    Skill,
    SkillResult,
    SoundMode,
    TouchReadings,
    WeighReadings,
)
from training.prediction import SoundPrediction

# distinct sentences name the most probable class first
_MADE_OF = re.compile(r"(?:^|\. )it is (?:probably )?made of (?P<material>\w+)")
_COULD_BE = re.compile(r"could be (?P<material>\w+) with")
_SOUNDS = re.compile(r"sounds (?P<words>.+?)\.?$")


def failure_sentence(skill: Skill, failure: FailureKind | None) -> str:
    """What the agent hears when `skill`'s motion failed (`failure`: why, as the world knows it)."""
    if failure is FailureKind.UNREACHABLE:
        return "The robot cannot reach it."
    if skill is Skill.PICK_UP:
        return "The grasp failed."
    if failure is FailureKind.SLIPPED:
        return "It slipped out of the grasp."
    return f"The robot failed to {skill.replace('_', ' ')} it."


def pick_sentence(in_container: bool) -> str:
    """What the agent hears after a pick_up whose motion went through."""
    return "It is in the container." if in_container else "It is not in the container."


class MeasuredSentences:
    """`SentenceRules` of the extended protocol (module docstring)."""

    counted_tables = (
        CountedTable(Skill.KNOCK_ON, "distinct", SoundMode.DISTINCT, "adjective"),
        CountedTable(Skill.KNOCK_ON, "indistinct", SoundMode.INDISTINCT, "adjective"),
        CountedTable(Skill.TOUCH, "touch", SoundMode.DISTINCT, "adjective"),
        CountedTable(Skill.WEIGH, "adjective", SoundMode.DISTINCT, "adjective"),
    )
    repeatable = frozenset({Skill.KNOCK_ON})  # a new clip each time; touch and weigh read the same again

    def clip(
        self,
        obj: SceneObject,
        readings: KnockReadings,
        sounds: ImpactSounds,
        calibration: Calibration,
        context: DescriptionContext,
        rng: np.random.Generator,
    ) -> ImpactClip:
        material = obj.truth.material
        gain = impact_gain(readings.impulse, calibration.reference_impulse.get(material, 0.0))
        return sounds.play(material, gain, rng)

    def sound(
        self,
        obj: SceneObject,
        clip: ImpactClip,
        prediction: SoundPrediction,
        context: DescriptionContext,
        rng: np.random.Generator,
    ) -> str:
        return sound_sentence(prediction.probabilities, prediction.material, context.sound_mode, rng)

    def touch(
        self,
        obj: SceneObject,
        readings: TouchReadings,
        calibration: Calibration,
        context: DescriptionContext,
        rng: np.random.Generator,
    ) -> str:
        return haptic_sentence(readings, calibration.haptic_thresholds, rng)

    def weight(
        self,
        obj: SceneObject,
        readings: WeighReadings,
        calibration: Calibration,
        context: DescriptionContext,
        rng: np.random.Generator,
    ) -> str:
        return weight_sentence(readings.mass_g, context.weight_mode, calibration.weight_bands, rng)

    def failure(self, result: SkillResult) -> str:
        return failure_sentence(result.skill, result.failure_kind)

    def pick(self, result: SkillResult) -> str:
        if not result.motion_ok:
            return self.failure(result)
        return pick_sentence(bool(result.in_container))

    def exact_tables(self) -> dict[str, dict[str, SentenceTable]]:
        return {}

    def materials_heard(self, sentence: str) -> set[str]:
        """Distinct: the best class; indistinct: every material whose Table 1 sound words hold the
        adjective; no clear impact: the material without impact recordings."""
        text = " ".join(sentence.strip().lower().split())
        if text == NO_IMPACT_SENTENCE.lower():
            return {NO_IMPACT_MATERIAL}
        for pattern in (_MADE_OF, _COULD_BE):
            match = pattern.search(text)
            if match:
                return {match["material"]}
        match = _SOUNDS.search(text)
        if match is None:
            return set()
        words = match["words"].strip()
        return {name for name, table in DESCRIPTIONS.items() if words in table.sound}

"""What a protocol's sentence model decides (the perceiver asks it; `pipeline.protocols` implement it):
which clip a knock plays, the sentence each skill's readings get, and what a planner may assume about
those sentences (the candidates, exact likelihoods where the protocol fixes them, which repeats
are new evidence)."""

from __future__ import annotations

import zlib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol, TypeVar

import numpy as np

from pipeline.perception.calibration import Calibration
from pipeline.perception.sound import ImpactClip, ImpactSounds
from pipeline.types import (
    KnockReadings,
    SceneObject,
    Skill,
    SkillResult,
    SoundMode,
    TouchReadings,
    WeighReadings,
)
from training.prediction import SoundPrediction

T = TypeVar("T")

# sentence → material → probability (or count)
SentenceTable = Mapping[str, Mapping[str, float]]


def object_key(obj: SceneObject) -> str:
    """Names an object within its episode (and apart from other scenes' objects of the same id)."""
    return f"{obj.object_id}|{obj.truth.mass_kg:.9f}"


def assigned(seed: int, obj: SceneObject, what: str, options: Sequence[T]) -> T:
    """One of `options`, fixed for `obj` in the episode of `seed` (the same every time it is asked)."""
    rng = np.random.default_rng([int(seed), zlib.crc32(f"{object_key(obj)}|{what}".encode())])
    return options[int(rng.integers(len(options)))]


@dataclass(frozen=True)
class DescriptionContext:
    """Everything of the episode a sentence may depend on besides the readings."""

    seed: int  # the episode seed: phrases or clips assigned once per object derive from it
    sound_mode: SoundMode
    weight_mode: str  # the extended protocol's weight mode (adjective | numeric)


@dataclass(frozen=True)
class CountedTable:
    """One sentence table the calibration counts per material: `skill`'s sentences in these modes."""

    skill: Skill
    name: str  # its key in models/perception.json (`sentences.<protocol>.<skill>.<name>`)
    sound_mode: SoundMode
    weight_mode: str


class SentenceRules(Protocol):
    """One protocol's sentence model."""

    counted_tables: tuple[CountedTable, ...]  # what `matcha calibrate` counts for this protocol
    repeatable: frozenset[Skill]  # skills whose repeat on the same object is new evidence

    def clip(
        self,
        obj: SceneObject,
        readings: KnockReadings,
        sounds: ImpactSounds,
        calibration: Calibration,
        context: DescriptionContext,
        rng: np.random.Generator,
    ) -> ImpactClip:
        """The audio a knock on `obj` plays (and the classifier hears)."""
        ...

    def sound(
        self,
        obj: SceneObject,
        clip: ImpactClip,
        prediction: SoundPrediction,
        context: DescriptionContext,
        rng: np.random.Generator,
    ) -> str: ...

    def touch(
        self,
        obj: SceneObject,
        readings: TouchReadings,
        calibration: Calibration,
        context: DescriptionContext,
        rng: np.random.Generator,
    ) -> str: ...

    def weight(
        self,
        obj: SceneObject,
        readings: WeighReadings,
        calibration: Calibration,
        context: DescriptionContext,
        rng: np.random.Generator,
    ) -> str: ...

    def failure(self, result: SkillResult) -> str:
        """What the agent hears when an exploring skill's motion failed."""
        ...

    def pick(self, result: SkillResult) -> str:
        """What the agent hears after a pick_up (done or failed)."""
        ...

    def exact_tables(self) -> dict[str, dict[str, SentenceTable]]:
        """skill → table → P(sentence | material) for the sentences the protocol fixes by rule
        (nothing to calibrate); the calibration counts the others."""
        ...

    def materials_heard(self, sentence: str) -> set[str]:
        """The materials a knock's sentence points to (the sound-only rule picks by it)."""
        ...

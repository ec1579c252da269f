"""The `paraphrased` protocol's sentence model: held-out wording the fine-tuned agent never saw.

The extended protocol's sentence model decides everything (clips, readings, draws); each sentence
it says is then replaced by its paraphrase from `paraphrases.tsv`, a table written once by hand and
never used for training. A row's original is a sentence, or a pattern whose `{field}`s stand for
one word or number each (`It weighs {grams}g.`) and reappear in the paraphrase. A sentence the
table lacks is an error naming it and the table, never passed through in the original wording.

Planners read sentences in the extended wording (its calibrated counts, `materials_heard`), so
this model offers them nothing: `bayes` and `sound_rule` under `paraphrased` are an error.
"""

from __future__ import annotations

import csv
import re
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from pipeline.perception.calibration import Calibration
from pipeline.perception.sentences import CountedTable, DescriptionContext, SentenceRules, SentenceTable
from pipeline.perception.sound import ImpactClip, ImpactSounds
from pipeline.types import KnockReadings, SceneObject, SkillResult, TouchReadings, WeighReadings
from training.prediction import SoundPrediction

PARAPHRASES = Path(__file__).with_name("paraphrases.tsv")
_FIELD = re.compile(r"\{(\w+)\}")
NO_PLANNERS = (
    "planners read sentences in the extended protocol's wording; protocol 'paraphrased' rewords them"
    " for LLM agents: run bayes and sound_rule under 'extended'"
)


def _pattern(original: str) -> re.Pattern[str]:
    """`original` as a regular expression: each `{field}` one word or number, the rest literal."""
    parts = _FIELD.split(original)  # literal, field, literal, ...
    return re.compile(
        "".join(re.escape(part) if i % 2 == 0 else rf"(?P<{part}>\w+)" for i, part in enumerate(parts))
    )


class Paraphrases:
    """The paraphrase table: original sentence (or pattern) → paraphrase."""

    def __init__(self, rows: Sequence[tuple[str, str]], source: Path) -> None:
        self.rows = tuple(rows)
        self.source = Path(source)
        originals = [original for original, _ in self.rows]
        repeated = sorted({o for o in originals if originals.count(o) > 1})
        if repeated:
            raise ValueError(f"{self.source}: more than one paraphrase of {', '.join(map(repr, repeated))}")
        self.exact: dict[str, str] = {}
        self.patterns: list[tuple[re.Pattern[str], str]] = []
        for original, paraphrase in self.rows:
            fields = sorted(_FIELD.findall(original))
            if fields != sorted(_FIELD.findall(paraphrase)):
                raise ValueError(f"{self.source}: {paraphrase!r} must carry the fields of {original!r}")
            if fields:
                self.patterns.append((_pattern(original), paraphrase))
            else:
                self.exact[original] = paraphrase

    @classmethod
    def load(cls, path: Path = PARAPHRASES) -> Paraphrases:
        """The table of a tab-separated file with the columns `original` and `paraphrase`."""
        with Path(path).open(encoding="utf-8", newline="") as file:
            reader = csv.DictReader(file, delimiter="\t", quoting=csv.QUOTE_NONE)
            if reader.fieldnames != ["original", "paraphrase"]:
                raise ValueError(f"{path}: the columns must be original, paraphrase; got {reader.fieldnames}")
            return cls([(row["original"], row["paraphrase"]) for row in reader], Path(path))

    def paraphrase(self, sentence: str) -> str:
        """The paraphrase of `sentence`; a sentence without one is a ValueError naming the table."""
        if sentence in self.exact:
            return self.exact[sentence]
        for pattern, paraphrase in self.patterns:
            match = pattern.fullmatch(sentence)
            if match:
                return paraphrase.format(**match.groupdict())
        raise ValueError(f"no paraphrase of {sentence!r} in {self.source}: add a row for it")


class ParaphrasedSentences:
    """`SentenceRules` of the paraphrased protocol: what `rules` say, in the table's `wording`."""

    counted_tables: tuple[CountedTable, ...] = ()  # the calibration counts the extended wording only

    def __init__(self, rules: SentenceRules, wording: Paraphrases) -> None:
        self.rules = rules
        self.wording = wording
        self.repeatable = rules.repeatable

    def clip(
        self,
        obj: SceneObject,
        readings: KnockReadings,
        sounds: ImpactSounds,
        calibration: Calibration,
        context: DescriptionContext,
        rng: np.random.Generator,
    ) -> ImpactClip:
        return self.rules.clip(obj, readings, sounds, calibration, context, rng)

    def sound(
        self,
        obj: SceneObject,
        clip: ImpactClip,
        prediction: SoundPrediction,
        context: DescriptionContext,
        rng: np.random.Generator,
    ) -> str:
        return self.wording.paraphrase(self.rules.sound(obj, clip, prediction, context, rng))

    def touch(
        self,
        obj: SceneObject,
        readings: TouchReadings,
        calibration: Calibration,
        context: DescriptionContext,
        rng: np.random.Generator,
    ) -> str:
        return self.wording.paraphrase(self.rules.touch(obj, readings, calibration, context, rng))

    def weight(
        self,
        obj: SceneObject,
        readings: WeighReadings,
        calibration: Calibration,
        context: DescriptionContext,
        rng: np.random.Generator,
    ) -> str:
        return self.wording.paraphrase(self.rules.weight(obj, readings, calibration, context, rng))

    def failure(self, result: SkillResult) -> str:
        return self.wording.paraphrase(self.rules.failure(result))

    def pick(self, result: SkillResult) -> str:
        return self.wording.paraphrase(self.rules.pick(result))

    def exact_tables(self) -> dict[str, dict[str, SentenceTable]]:
        """None for planners: a ValueError (`bayes` loads its likelihoods through this)."""
        raise ValueError(NO_PLANNERS)

    def materials_heard(self, sentence: str) -> set[str]:
        """None for planners: a ValueError (`sound_rule` reads its knocks through this)."""
        raise ValueError(NO_PLANNERS)

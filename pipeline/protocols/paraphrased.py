"""The `paraphrased` protocol's sentence model: held-out wording the fine-tuned agent never saw.

The extended protocol's sentence model decides everything (clips, readings, draws); each sentence
it says is then replaced by its paraphrase from the table of `protocols.paraphrased.table` (by
default the shipped `paraphrases.tsv`, written once by hand and never used for training; a user
brings another). A row's original is a sentence, or a pattern whose `{field}`s stand for
one word or number each (`It weighs {grams}g.`) and reappear in the paraphrase. A sentence the
table lacks is an error naming it and the table, never passed through in the original wording.

Planners read sentences in the extended wording (its calibrated counts, `materials_heard`), so
this model offers them nothing: `bayes` and `sound_rule` under `paraphrased` are an error.
"""

from __future__ import annotations

import csv
import hashlib
import io
import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.digests import file_sha256
from pipeline.perception.calibration import Calibration
from pipeline.perception.sentences import CountedTable, DescriptionContext, SentenceRules, SentenceTable
from pipeline.perception.sound import ImpactClip, ImpactSounds
from pipeline.types import KnockReadings, SceneObject, SkillResult, TouchReadings, WeighReadings
from training.prediction import SoundPrediction

PARAPHRASES = Path(__file__).with_name("paraphrases.tsv")
COLUMNS = ["original", "paraphrase"]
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


@dataclass(frozen=True)
class Row:
    """One row of a paraphrase table: its line in the file, the original and its paraphrase."""

    line: int
    original: str
    paraphrase: str

    @property
    def fields(self) -> list[str]:
        return sorted(_FIELD.findall(self.original))


class Paraphrases:
    """The paraphrase table: original sentence (or pattern) → paraphrase. A row whose paraphrase does
    not carry its original's fields, or a second row of the same original, is a ValueError naming the
    table and the line."""

    def __init__(self, rows: Sequence[Row], source: Path, sha256: str | None = None) -> None:
        self.rows = tuple(rows)
        self.source = Path(source)
        self.sha256 = sha256 or file_sha256(self.source)  # of the bytes the rows were read from
        self.exact: dict[str, Row] = {}
        self.patterns: list[tuple[re.Pattern[str], Row]] = []
        first_line: dict[str, int] = {}
        for row in self.rows:
            where = f"{self.source} line {row.line}"
            if row.original in first_line:
                raise ValueError(
                    f"{where}: more than one paraphrase of {row.original!r} (line {first_line[row.original]})"
                )
            first_line[row.original] = row.line
            if row.fields != sorted(_FIELD.findall(row.paraphrase)):
                raise ValueError(f"{where}: {row.paraphrase!r} must carry the fields of {row.original!r}")
            if row.fields:
                self.patterns.append((_pattern(row.original), row))
            else:
                self.exact[row.original] = row

    @classmethod
    def load(cls, path: Path = PARAPHRASES) -> Paraphrases:
        """The table of a tab-separated file with the columns `original` and `paraphrase`; a line
        with another number of fields, or an empty one, is a ValueError naming the file and line."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"paraphrase table {path} not found")
        data = path.read_bytes()
        with io.StringIO(data.decode("utf-8"), newline="") as file:
            reader = csv.reader(file, delimiter="\t", quoting=csv.QUOTE_NONE)
            header = next(reader, None)
            if header != COLUMNS:
                raise ValueError(f"{path}: the columns must be original, paraphrase; got {header}")
            rows = []
            for fields in reader:
                where = f"{path} line {reader.line_num}"
                if len(fields) != len(COLUMNS):
                    raise ValueError(f"{where}: {len(fields)} tab-separated fields, not 2: {fields!r}")
                if not all(text.strip() for text in fields):
                    raise ValueError(f"{where}: an empty original or paraphrase: {fields!r}")
                rows.append(Row(reader.line_num, *fields))
        return cls(rows, path, hashlib.sha256(data).hexdigest())

    def inverted(self) -> Paraphrases:
        """The table read backwards (paraphrase → original), to trace a reworded sentence back; two
        rows of the same paraphrase are a ValueError naming the table and the lines."""
        backwards = [Row(row.line, row.paraphrase, row.original) for row in self.rows]
        return Paraphrases(backwards, self.source, self.sha256)

    def _match(self, sentence: str) -> tuple[Row, dict[str, str] | None]:
        """The row of `sentence` and, for a pattern, the words its fields stand for."""
        if sentence in self.exact:
            return self.exact[sentence], None
        for pattern, row in self.patterns:
            match = pattern.fullmatch(sentence)
            if match:
                return row, match.groupdict()
        raise ValueError(f"no paraphrase of {sentence!r} in {self.source}: add a row for it")

    def row_of(self, sentence: str) -> Row:
        """The row that paraphrases `sentence`; none is a ValueError naming the sentence and the table."""
        return self._match(sentence)[0]

    def paraphrase(self, sentence: str) -> str:
        """The paraphrase of `sentence`; a sentence without one is a ValueError naming the table."""
        row, fields = self._match(sentence)
        return row.paraphrase if fields is None else row.paraphrase.format(**fields)

    def check_covers(self, sentences: Iterable[str]) -> None:
        """A ValueError naming the table and the first of `sentences` it has no row for."""
        for sentence in sentences:
            try:
                self.row_of(sentence)
            except ValueError:
                raise ValueError(
                    f"{self.source}: no row paraphrases {sentence!r}, a sentence the extended protocol says"
                ) from None

    def rows_said(self, texts: Iterable[str]) -> set[int]:
        """The lines of the rows whose paraphrase is one of `texts` (what a table's episodes said)."""
        reworded = [(_pattern(row.paraphrase), row.line) for row in self.rows]
        return {line for text in texts for pattern, line in reworded if pattern.fullmatch(text)}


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

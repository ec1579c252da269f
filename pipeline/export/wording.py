"""Re-wording the extended protocol's feedback for training: many surface forms per sentence.

The surface forms are data (`surface_forms.yaml` beside this module: frames, words and number
formats per canonical sentence; its header says how they combine). `matcha export --reword SHARE`
writes that share of the extended-protocol episodes with every feedback sentence drawn from its
forms, seeded per episode (`Rewording`); the recordings keep the canonical wording, and so do the
other episodes (the paper protocol's official sentences among them).
"""

from __future__ import annotations

import re
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, replace
from itertools import product
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from pipeline.agent.transcript import Transcript
from pipeline.types import Protocol

SURFACE_FORMS = Path(__file__).with_name("surface_forms.yaml")
REWORDED_PROTOCOLS = frozenset({str(Protocol.EXTENDED)})  # the paper protocol keeps the official wording
_PLACEHOLDER = re.compile(r"\{(\w+)\}")


@dataclass(frozen=True)
class Surface:
    """One sentence as re-worded: its text, and its form (the text with numbers left as fields)."""

    key: str  # the canonical sentence, numbers left as fields (`It weighs {grams}g.`)
    form: str
    text: str


@dataclass(frozen=True)
class Entry:
    """One canonical sentence (or pattern of them) and the frames it may be written in."""

    canonical: str
    pattern: re.Pattern[str]
    frames: tuple[str, ...]
    value_frames: Mapping[
        str, Mapping[str, tuple[str, ...]]
    ]  # field -> its value -> frames for that value only


def _kilograms(grams: str) -> str:
    return f"{int(grams) / 1000:.3f}".rstrip("0").rstrip(".")


def _capitalised(text: str) -> str:
    return text[:1].upper() + text[1:]


class SurfaceForms:
    """The surface forms of `surface_forms.yaml`; a malformed file is a ValueError naming it."""

    def __init__(self, document: Mapping[str, Any], source: Path) -> None:
        self.source = Path(source)
        self.fillers: dict[str, list[str]] = dict(document.get("fillers") or {})
        self.numbers = self._aliased(document.get("numbers") or {}, "numbers")
        self.words = self._aliased(document.get("words") or {}, "words")
        self.entries = tuple(self._entry(item) for item in document.get("sentences") or [])

    def _aliased(self, section: Mapping[str, Any], name: str) -> dict[str, Any]:
        """The section with each alias (a field named by another field's name) resolved."""
        resolved = {}
        for field, value in section.items():
            target = section.get(value) if isinstance(value, str) else value
            if target is None or isinstance(target, str):
                raise ValueError(f"{self.source}: {name}.{field} names no list of its section: {value!r}")
            resolved[field] = target
        return resolved

    def _entry(self, item: Mapping[str, Any]) -> Entry:
        canonical = item["canonical"]
        fields = _PLACEHOLDER.findall(canonical)
        unknown = [f for f in fields if f not in self.numbers and f not in self.words]
        if unknown:
            raise ValueError(f"{self.source}: {canonical!r}: no numbers or words for {unknown}")
        value_frames = {
            field: {value: tuple(frames) for value, frames in by_value.items()}
            for field, by_value in (item.get("value_frames") or {}).items()
        }
        for field, by_value in value_frames.items():
            if field not in fields or field not in self.words:
                raise ValueError(
                    f"{self.source}: value_frames of {canonical!r}: {field!r} is none of its word fields"
                )
            unknown_values = sorted(set(by_value) - set(self.words[field]))
            if unknown_values:
                raise ValueError(
                    f"{self.source}: value_frames.{field} of {canonical!r}: no such value {unknown_values}"
                )
        every_frame = [
            *item["frames"],
            *(f for by_value in value_frames.values() for fs in by_value.values() for f in fs),
        ]
        for frame in every_frame:
            stray = set(_PLACEHOLDER.findall(frame)) - set(fields) - set(self.fillers)
            if stray:
                raise ValueError(f"{self.source}: frame {frame!r} of {canonical!r}: unknown {sorted(stray)}")
        parts = _PLACEHOLDER.split(canonical)  # literal, field, literal, ...
        regex = "".join(
            re.escape(part) if i % 2 == 0 else self._field_regex(part) for i, part in enumerate(parts)
        )
        return Entry(canonical, re.compile(regex), tuple(item["frames"]), value_frames)

    def _field_regex(self, field: str) -> str:
        if field in self.numbers:
            return rf"(?P<{field}>\d+)"
        values = sorted(self.words[field], key=len, reverse=True)  # longest first: "tinkling and brittle"
        return f"(?P<{field}>{'|'.join(map(re.escape, values))})"

    @classmethod
    def load(cls, path: Path = SURFACE_FORMS) -> SurfaceForms:
        """The surface forms of a YAML file of the layout of `surface_forms.yaml`."""
        try:
            return cls(yaml.safe_load(Path(path).read_text(encoding="utf-8")), Path(path))
        except (KeyError, TypeError, AttributeError) as error:
            raise ValueError(f"{path}: not a surface-forms file ({error!r})") from None

    def _match(self, sentence: str) -> tuple[Entry, dict[str, str]]:
        for entry in self.entries:
            match = entry.pattern.fullmatch(sentence)
            if match:
                return entry, match.groupdict()
        raise ValueError(f"no surface forms of {sentence!r} in {self.source}: add an entry for it")

    def key(self, sentence: str) -> str:
        """The canonical sentence with its numbers left as fields: what the forms are counted by."""
        entry, values = self._match(sentence)
        shown = {f: f"{{{f}}}" if f in self.numbers else value for f, value in values.items()}
        return entry.canonical.format(**shown)

    def _options(self, frame: str, values: Mapping[str, str]) -> dict[str, list[tuple[str, str]]]:
        """Each placeholder of `frame`: its (text, form) options."""
        options: dict[str, list[tuple[str, str]]] = {}
        for name in dict.fromkeys(_PLACEHOLDER.findall(frame)):
            if name in self.numbers:
                value = values[name]
                options[name] = [
                    (
                        way.format(value=value, kg=_kilograms(value)),
                        way.format(value=f"<{name}>", kg=f"<{name} kg>"),
                    )
                    for way in self.numbers[name]
                ]
            elif name in values:
                options[name] = [(word, word) for word in self.words[name][values[name]]]
            else:
                options[name] = [(filler, filler) for filler in self.fillers[name]]
        return options

    def _frames(self, sentence: str) -> list[tuple[str, dict[str, list[tuple[str, str]]]]]:
        """Every frame of `sentence`'s entry with the (text, form) options of its placeholders."""
        entry, values = self._match(sentence)
        own = [
            frame
            for field, by_value in entry.value_frames.items()
            for frame in by_value.get(values[field], ())
        ]
        return [(frame, self._options(frame, values)) for frame in (*entry.frames, *own)]

    def forms(self, sentence: str) -> list[str]:
        """Every surface form of `sentence` (for the checks: the forms `draw` chooses among)."""
        texts = []
        for frame, options in self._frames(sentence):
            for choice in product(*options.values()):
                filled = {name: text for name, (text, _) in zip(options, choice, strict=True)}
                texts.append(_capitalised(frame.format(**filled)))
        return list(dict.fromkeys(texts))

    def draw(self, sentence: str, rng: np.random.Generator) -> Surface:
        """One surface form of `sentence`: a frame, then each of its choices, uniformly."""
        frames = self._frames(sentence)
        frame, options = frames[int(rng.integers(len(frames)))]
        chosen = {name: option[int(rng.integers(len(option)))] for name, option in options.items()}
        text = frame.format(**{name: text for name, (text, _) in chosen.items()})
        form = frame.format(**{name: form for name, (_, form) in chosen.items()})
        return Surface(self.key(sentence), _capitalised(form), _capitalised(text))


@dataclass(frozen=True)
class Rewording:
    """Which episodes are re-worded (`share` of the extended-protocol ones) and how, from `seed`;
    `drills`: how many reading drills each extended-protocol episode also gives
    (`pipeline.export.drills`)."""

    forms: SurfaceForms
    share: float
    seed: int
    drills: int = 0

    def rng(self, setting: str, episode_seed: int, drill: int = 0) -> np.random.Generator:
        """The generator of one episode's draws (the same for the same setting and seed), or of its
        `drill`-th reading drill's (from 1)."""
        key = [self.seed, int(episode_seed), zlib.crc32(setting.encode())]
        return np.random.default_rng([*key, drill] if drill else key)

    def transcript(
        self, protocol: str, setting: str, episode_seed: int, transcript: Transcript
    ) -> tuple[Transcript, tuple[Surface, ...]]:
        """`transcript` with its feedback re-worded, if this episode is one of the share (else as
        recorded), and the surface forms it was given."""
        rng = self.rng(setting, episode_seed)
        if protocol not in REWORDED_PROTOCOLS or rng.random() >= self.share:
            return transcript, ()
        return self.reworded(transcript, rng)

    def reworded(
        self, transcript: Transcript, rng: np.random.Generator
    ) -> tuple[Transcript, tuple[Surface, ...]]:
        """`transcript` with every feedback sentence drawn from its forms by `rng`, and those forms."""
        turns, surfaces = [], []
        for turn in transcript.turns:
            if turn.speaker == "feedback":
                surface = self.forms.draw(turn.text, rng)
                surfaces.append(surface)
                turn = replace(turn, text=surface.text)
            turns.append(turn)
        return replace(transcript, turns=turns), tuple(surfaces)

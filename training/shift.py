"""The session-shift evaluation: held-out clips as another recording session would deliver them.

Every material of the shipped clips was recorded in one session, so a model can learn the session
(background, room, level, where the clip is cut) instead of the material, and a cross-validation
over those clips cannot notice. Here each held-out clip is scored again under the shifts a new
session brings, each drawn `shift.versions` times from a generator seeded by (seed, clip, version,
condition), so every recipe is scored on the very same shifted clips:

- `reverb`: a room (synthetic response, reverberation time and direct-to-reverberant ratio drawn);
- `eq`: a microphone's response (low shelf, high shelf and one peak, each up to ± `eq_db`);
- `background`: the clip's own background attenuated, then the background of a clip of *another
  material* mixed in at that clip's own level relative to its impact (± `background_db`): the
  noise floor is swapped between materials;
- `gain`: the level, clipped at full scale;
- `position`: the impact moved in the clip (its lead replaced by `lead_s` of background);
- `length`: the clip cut (keeping at least `min_tail_s` after the impact: every shipped clip holds
  0.18 s or more) or extended with background to `clip_s`.

Condition `session` applies them all, in that order (a knock in a room, through a microphone, over
background noise, at some gain, cut into a clip): its accuracy is the figure to optimise. Each
other condition applies one shift alone and tells which cue a model leans on.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from tqdm import tqdm

from pipeline.audio.acoustics import (
    at_level,
    background_level_db,
    background_spectrum,
    biquad,
    coloured_noise,
    equalise,
    impact_start,
    reverberate,
    room_impulse,
    spectral_gate,
)
from pipeline.params import ShiftParams
from training.evaluation import predicted_names
from training.predict import SoundClassifier

SESSION = "session"
SHIFT_KEY = 0x5E55  # keeps the shift generators apart from every other seeded draw


@dataclass(frozen=True)
class Background:
    """A clip's background: the shape of its spectrum and its level relative to the clip's impact."""

    spectrum: np.ndarray
    relative_db: float

    @classmethod
    def of(cls, audio: np.ndarray, rate: int) -> Background:
        return cls(background_spectrum(audio), background_level_db(audio, rate))

    def noise(
        self, audio: np.ndarray, rate: int, length: int, rng: np.random.Generator, offset_db: float = 0.0
    ) -> np.ndarray:
        """`length` samples of this background at its relative level under the impact of `audio`."""
        return at_level(coloured_noise(self.spectrum, length, rng), audio, rate, self.relative_db + offset_db)


@dataclass(frozen=True)
class ShiftContext:
    """What the shifts draw on: the rate, the ranges, and every clip's background by material."""

    rate: int
    params: ShiftParams
    backgrounds: dict[str, list[Background]]

    def donors(self, material: str) -> list[Background]:
        """Backgrounds of the clips of every other material."""
        return [b for name, group in sorted(self.backgrounds.items()) if name != material for b in group]


Shift = Callable[[np.ndarray, str, np.random.Generator, ShiftContext], np.ndarray]


def draw(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(*bounds))


def reverb(audio: np.ndarray, material: str, rng: np.random.Generator, ctx: ShiftContext) -> np.ndarray:
    response = room_impulse(ctx.rate, draw(rng, ctx.params.rt60_s), draw(rng, ctx.params.drr_db), rng)
    return reverberate(audio, response)


def eq(audio: np.ndarray, material: str, rng: np.random.Generator, ctx: ShiftContext) -> np.ndarray:
    most = ctx.params.eq_db
    sections = [
        biquad("low_shelf", ctx.rate, draw(rng, (80, 400)), draw(rng, (-most, most))),
        biquad("high_shelf", ctx.rate, draw(rng, (2000, 6000)), draw(rng, (-most, most))),
        biquad("peak", ctx.rate, draw(rng, (300, 5000)), draw(rng, (-most, most)), draw(rng, (0.7, 2.0))),
    ]
    return equalise(audio, sections)


def background(audio: np.ndarray, material: str, rng: np.random.Generator, ctx: ShiftContext) -> np.ndarray:
    donors = ctx.donors(material)
    donor = donors[int(rng.integers(len(donors)))]
    quieter = spectral_gate(audio, ctx.params.denoise_db)
    return quieter + donor.noise(audio, ctx.rate, audio.size, rng, draw(rng, ctx.params.background_db))


def gain(audio: np.ndarray, material: str, rng: np.random.Generator, ctx: ShiftContext) -> np.ndarray:
    return np.clip(audio * np.float32(10 ** (draw(rng, ctx.params.gain_db) / 20)), -1.0, 1.0)


def position(audio: np.ndarray, material: str, rng: np.random.Generator, ctx: ShiftContext) -> np.ndarray:
    start = max(0, impact_start(audio, ctx.rate) - round(0.005 * ctx.rate))
    lead = round(draw(rng, ctx.params.lead_s) * ctx.rate)
    return np.concatenate([Background.of(audio, ctx.rate).noise(audio, ctx.rate, lead, rng), audio[start:]])


def length(audio: np.ndarray, material: str, rng: np.random.Generator, ctx: ShiftContext) -> np.ndarray:
    wanted = max(
        round(draw(rng, ctx.params.clip_s) * ctx.rate),
        impact_start(audio, ctx.rate) + round(ctx.params.min_tail_s * ctx.rate),
    )
    if wanted <= audio.size:
        return audio[:wanted]
    tail = Background.of(audio, ctx.rate).noise(audio, ctx.rate, wanted - audio.size, rng)
    return np.concatenate([audio, tail])


SHIFTS: dict[str, Shift] = {
    "reverb": reverb,
    "eq": eq,
    "background": background,
    "gain": gain,
    "position": position,
    "length": length,
}
CONDITIONS = (SESSION, *SHIFTS)


def shifted(
    audio: np.ndarray, material: str, condition: str, rng: np.random.Generator, ctx: ShiftContext
) -> np.ndarray:
    """One clip under `condition`: SESSION (every shift), one shift's name, or names joined by "+"."""
    for name in SHIFTS if condition == SESSION else condition.split("+"):
        audio = SHIFTS[name](np.asarray(audio, dtype=np.float32), material, rng, ctx)
    return np.clip(audio, -1.0, 1.0).astype(np.float32)


def shift_rng(seed: int, clip_id: str, version: int, condition: str) -> np.random.Generator:
    return np.random.default_rng(
        [seed, SHIFT_KEY, zlib.crc32(clip_id.encode()), version, zlib.crc32(condition.encode())]
    )


def shifted_versions(
    clips: list[np.ndarray],
    materials: list[str],
    clip_ids: list[str],
    ctx: ShiftContext,
    seed: int,
    condition: str,
) -> list[list[np.ndarray]]:
    """`shift.versions` shifted copies of each clip under `condition`, the same for every model."""
    return [
        [
            shifted(clip, material, condition, shift_rng(seed, clip_id, v, condition), ctx)
            for v in range(ctx.params.versions)
        ]
        for clip, material, clip_id in zip(clips, materials, clip_ids, strict=True)
    ]


@dataclass(frozen=True)
class ShiftedClips:
    """Every clip of a data set under every condition, `versions` times: condition -> clip -> versions."""

    versions: dict[str, list[list[np.ndarray]]]

    @classmethod
    def of(
        cls,
        clips: list[np.ndarray],
        materials: list[str],
        clip_ids: list[str],
        rate: int,
        params: ShiftParams,
        seed: int,
        conditions: tuple[str, ...] = CONDITIONS,
    ) -> ShiftedClips:
        backgrounds: dict[str, list[Background]] = {}
        for clip, material in zip(clips, materials, strict=True):
            backgrounds.setdefault(material, []).append(Background.of(clip, rate))
        ctx = ShiftContext(rate, params, backgrounds)
        return cls(
            {
                c: shifted_versions(clips, materials, clip_ids, ctx, seed, c)
                for c in tqdm(conditions, desc="train: shifted clips", unit="condition")
            }
        )

    def accuracy(
        self, classifier: SoundClassifier, rows: np.ndarray, materials: list[str]
    ) -> dict[str, np.ndarray]:
        """Per condition, the share of each clip's shifted versions that `classifier` gets right."""
        scores = {}
        for condition, per_clip in self.versions.items():
            flat = [version for row in rows for version in per_clip[row]]
            right = np.array(predicted_names(classifier, flat)) == np.repeat(
                materials, len(per_clip[rows[0]])
            )
            scores[condition] = right.reshape(len(rows), -1).mean(axis=1)
        return scores

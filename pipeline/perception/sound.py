"""Sound: the recorded impacts a knock can play, and the extended protocol's knock sentences.

The clips come from one pool of the clip manifest's splits: the *test* split for evaluation episodes
(under `split.test: release` the release's 15 test clips), the other splits for calibration and
demonstrations (what was fitted never hears an evaluation clip). Every knock names the file it
played (`ImpactSounds.recording`: the source folder's parameter, the path below it, its sha256 and
where the played audio starts). Which clip a knock plays is the protocol's (`SentenceRules.clip`):
under the extended protocol a new clip each knock, scaled by how hard the arm actually hit
(impulse relative to the calibrated typical impulse of that material). A material without
recordings (fibre) gives a near-silent, low thud synthesised from the impact.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from pipeline.audio.manifest import MANIFEST_FILE, load_decoded, read_manifest
from pipeline.audio.reader import impact_level_db
from pipeline.perception.vocabulary import distinct_sound_sentence, indistinct_sound_sentence
from pipeline.types import KnockRecording, SoundMode

GAIN_RANGE = (0.25, 4.0)  # a knock is at most 12 dB quieter or louder than a typical one
THUD_SECONDS = 0.4


@dataclass(frozen=True)
class ImpactClip:
    """The audio one knock produced."""

    audio: np.ndarray  # mono float32
    sample_rate: int
    clip_id: str | None  # the recording it came from (None for a synthesised thud)
    gain: float
    start_s: float = 0.0  # where in the decoded clip the audio starts (a crop's start)


def impact_gain(impulse: float, reference: float) -> float:
    """Amplitude factor of a knock with `impulse` (N·s) against a material's typical impulse."""
    if reference <= 0 or not np.isfinite(impulse):
        return 1.0
    return float(np.clip(impulse / reference, *GAIN_RANGE))


def thud(sample_rate: int, level_db: float, gain: float, rng: np.random.Generator) -> np.ndarray:
    """A muffled, heavily damped low thud whose loudest 10 ms are at `level_db` dBFS (times `gain`)."""
    t = np.arange(round(THUD_SECONDS * sample_rate)) / sample_rate
    onset = 0.05
    envelope = np.where(t >= onset, np.exp(-(t - onset) / 0.012), 0.0)
    wave = envelope * np.sin(2 * np.pi * 90.0 * (t - onset)) + 0.05 * rng.standard_normal(t.size) * envelope
    scale = 10 ** ((level_db - impact_level_db(wave, sample_rate)) / 20.0) * gain
    return (wave * scale).astype(np.float32)


class ImpactSounds:
    """The recordings of some splits of the clip manifest, per material, ready to be played."""

    def __init__(self, dataset_dir: Path, splits: tuple[str, ...], sample_rate: int, thud_level_db: float):
        self.dataset_dir = Path(dataset_dir)
        self.splits = tuple(splits)
        manifest = read_manifest(self.dataset_dir / MANIFEST_FILE)
        pool = manifest[manifest["split"].isin(self.splits)]
        self.clip_ids: dict[str, list[str]] = {
            material: sorted(group["clip_id"]) for material, group in pool.groupby("material")
        }
        self.origins = pool.set_index("clip_id")[["source", "source_path", "sha256", "source_offset_s"]]
        self.sample_rate = int(sample_rate)
        self.thud_level_db = float(thud_level_db)
        self._cache: dict[str, np.ndarray] = {}

    def recordings(self, material: str) -> list[str]:
        """The clip ids of `material` in the pool (sorted; empty for a material without recordings)."""
        return self.clip_ids.get(material, [])

    def audio(self, clip_id: str) -> np.ndarray:
        """One decoded clip (mono float32 at `sample_rate`), decoded once."""
        if clip_id not in self._cache:
            self._cache[clip_id] = load_decoded(self.dataset_dir, clip_id)
        return self._cache[clip_id]

    def recording(self, object_id: str, clip: ImpactClip) -> KnockRecording:
        """Which file of which source folder `clip` was played from, and where in it it starts."""
        if clip.clip_id is None:
            return KnockRecording(object_id, "", "", "", "", 0.0, clip.gain)
        origin = self.origins.loc[clip.clip_id]
        return KnockRecording(
            object_id=object_id,
            clip_id=clip.clip_id,
            source=str(origin["source"]),
            path=str(origin["source_path"]),
            sha256=str(origin["sha256"]),
            crop_start_s=float(origin["source_offset_s"]) + clip.start_s,
            gain=clip.gain,
        )

    def thud(self, gain: float, rng: np.random.Generator) -> ImpactClip:
        """The knock on a material without recordings: a synthesised thud."""
        return ImpactClip(thud(self.sample_rate, self.thud_level_db, gain, rng), self.sample_rate, None, gain)

    def play(self, material: str, gain: float, rng: np.random.Generator) -> ImpactClip:
        """A random recording of `material` scaled by `gain` (or a thud when there is none)."""
        clip_ids = self.recordings(material)
        if not clip_ids:
            return self.thud(gain, rng)
        clip_id = clip_ids[int(rng.integers(len(clip_ids)))]
        audio = np.clip(self.audio(clip_id) * gain, -1.0, 1.0).astype(np.float32)
        return ImpactClip(audio, self.sample_rate, clip_id, gain)


def sound_sentence(
    probabilities: dict[str, float], material: str | None, mode: str, rng: np.random.Generator
) -> str:
    """The knock sentence of the classifier's output in `mode` (distinct | indistinct)."""
    if mode == "distinct":
        return distinct_sound_sentence(probabilities)
    if mode == "indistinct":
        return indistinct_sound_sentence(material, rng)
    raise ValueError(f"unknown sound mode {mode!r}; modes: {', '.join(SoundMode)}")

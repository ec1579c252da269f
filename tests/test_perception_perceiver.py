"""The perceiver running each protocol's sentence model, which material touch readings indicate, and
the paper's word model."""

from __future__ import annotations

import re

import numpy as np
import pytest
from helpers_perception import BANDS

from pipeline.params import ProtocolsParams
from pipeline.perception.calibration import Calibration
from pipeline.perception.haptics import touch_material
from pipeline.perception.information import mutual_information, word_model_table
from pipeline.perception.perceiver import Perceiver, PerceptionModels
from pipeline.perception.sound import ImpactClip
from pipeline.perception.vocabulary import DESCRIPTIONS, NO_CLEAR_IMPACT
from pipeline.protocols import protocol_rules
from pipeline.types import (
    ClipPool,
    GroundTruth,
    KnockReadings,
    KnockRecording,
    Protocol,
    SceneObject,
    SkillResult,
    SoundMode,
    TouchReadings,
    Trajectory,
    WeighReadings,
)
from training.prediction import SoundPrediction

MASS_G = {"fibre": 10.0, "plastic": 30.0, "ceramic": 100.0, "glass": 150.0, "metal": 300.0}
# touch features per material: (log10 stiffness, temperature drop °C, friction)
TOUCH = {
    "metal": (5.3, 10.5, 0.25),
    "glass": (5.2, 6.7, 0.22),
    "ceramic": (5.1, 5.6, 0.46),
    "plastic": (4.6, 4.5, 0.48),
    "fibre": (2.3, 1.5, 0.57),
}
DENSITY = {
    m: {
        "log10_stiffness": {"mean": k, "std": 0.05},
        "temperature_drop_c": {"mean": t, "std": 0.3},
        "friction": {"mean": f, "std": 0.02},
    }
    for m, (k, t, f) in TOUCH.items()
}


def touch_readings(material: str) -> TouchReadings:
    k, t, f = TOUCH[material]
    return TouchReadings(
        contact_force=1.0, compression_mm=0.1, stiffness=10**k, temperature_drop_c=t, friction=f
    )


def phrase(sentence: str, verb: str) -> str:
    match = re.fullmatch(rf"It {verb} (.+)\.", sentence)
    assert match, sentence
    return match[1]


@pytest.mark.parametrize("material", list(DESCRIPTIONS))
def test_touch_readings_indicate_the_material_whose_densities_explain_them(material):
    assert touch_material(touch_readings(material), DENSITY) == material


def test_touch_material_leaves_out_readings_that_are_not_finite():
    glass = touch_readings("glass")
    no_stroke = TouchReadings(**{**glass.as_dict(), "friction": float("nan")})
    assert touch_material(no_stroke, DENSITY) == "glass"
    with pytest.raises(ValueError, match="touch densities"):
        touch_material(glass, {})


def test_the_paper_word_model_carries_the_papers_bits_per_action():
    materials = list(DESCRIPTIONS)
    assert mutual_information(word_model_table("weight"), materials) == pytest.approx(np.log2(5), abs=1e-9)
    assert mutual_information(word_model_table("sound"), materials) == pytest.approx(2.16, abs=0.005)
    assert mutual_information(word_model_table("haptics"), materials) == pytest.approx(1.71, abs=0.005)
    assert mutual_information({"It feels hard.": dict.fromkeys(materials, 3)}, materials) == 0.0


# ---- the perceiver picks the sentence model by protocol ---------------------------------------
class FixedClassifier:
    """A test double of training.predict.SoundClassifier: always the same prediction; it keeps
    what it was asked to classify."""

    sample_rate = 16000
    classes = ("metal", "glass", "ceramic", "plastic")

    def __init__(self, probabilities: dict[str, float]):
        self.probabilities = probabilities
        self.heard: list[tuple[str | None, int]] = []

    def predict(self, audio: np.ndarray, clip_id: str | None = None) -> SoundPrediction:
        self.heard.append((clip_id, audio.size))
        return SoundPrediction(
            material=max(self.probabilities, key=self.probabilities.get), probabilities=self.probabilities
        )


class ThreeClipSounds:
    """A test double of ImpactSounds: three 0.5 s recordings of every material but fibre."""

    sample_rate = 16000

    def recordings(self, material: str) -> list[str]:
        return [] if material == "fibre" else [f"{material}/Clip_{i}" for i in (1, 2, 3)]

    def audio(self, clip_id: str) -> np.ndarray:
        return np.linspace(0.0, 1.0, 8000, dtype=np.float32)

    def thud(self, gain: float, rng: np.random.Generator) -> ImpactClip:
        return ImpactClip(np.zeros(160, np.float32), self.sample_rate, None, gain)

    def play(self, material: str, gain: float, rng: np.random.Generator) -> ImpactClip:
        clips = self.recordings(material)
        if not clips:
            return self.thud(gain, rng)
        return ImpactClip(self.audio(clips[0]), self.sample_rate, clips[int(rng.integers(3))], gain)

    def recording(self, object_id: str, clip: ImpactClip) -> KnockRecording:
        path = f"{clip.clip_id}.wav" if clip.clip_id else ""
        return KnockRecording(
            object_id, clip.clip_id or "", "audio.test_source", path, "", clip.start_s, clip.gain
        )


def calibration() -> Calibration:
    return Calibration(
        materials=list(DESCRIPTIONS),
        haptic_thresholds={
            "soft": 4000.0,
            "flexible": 240.0,
            "rigid": 1.8e5,
            "cold": 6.2,
            "smooth": 0.35,
            "tough": 9.0e4,
        },
        weight_bands=BANDS,
        reference_impulse={},
        thud_level_db=-80.0,
        sample_rate=16000,
        weight_density={},
        touch_density=DENSITY,
    )


def empty_trajectory() -> Trajectory:
    z = np.zeros((0, 0))
    return Trajectory(
        np.zeros(0), [], z, z, z, np.zeros((0, 7)), [], np.zeros((0, 0, 7)), np.zeros((0, 6)), z
    )


def scene_object(material: str) -> SceneObject:
    truth = GroundTruth(material, MASS_G[material] / 1000, material == "fibre", 1e5, 0.5, 1000.0)
    return SceneObject("obj0", "red block", "red", "block", (0.4, 0.0, 0.02), truth)


def result(skill: str, readings, t_start: float = 0.0) -> SkillResult:
    return SkillResult(skill, "obj0", None, None, readings, empty_trajectory(), t_start=t_start)


def perceiver(protocol: Protocol, sound_mode: str = "distinct", seed: int = 3) -> Perceiver:
    classifier = FixedClassifier({"glass": 0.9, "ceramic": 0.1, NO_CLEAR_IMPACT: 0.0})
    models = PerceptionModels(calibration(), classifier, ThreeClipSounds(), ClipPool.EVALUATION)
    rules = protocol_rules(protocol, ProtocolsParams())
    return Perceiver(models, rules.sentences, rules.description_context(seed, SoundMode(sound_mode)))


def test_perceiver_uses_the_paper_model_under_the_paper_protocol_and_repeats_itself():
    paper, extended = perceiver(Protocol.PAPER), perceiver(Protocol.EXTENDED)
    glass = scene_object("glass")
    touch = touch_readings("glass")
    felt = {paper.describe(glass, result("touch", touch, t)).text for t in (1.0, 2.5, 7.0)}
    assert len(felt) == 1 and phrase(felt.pop(), "feels") in DESCRIPTIONS["glass"].haptics
    weigh = WeighReadings(mass_g=148.0, lift_height=0.1)
    weighed = {paper.describe(glass, result("weigh", weigh, t)).text for t in (1.0, 2.5)}
    assert len(weighed) == 1 and phrase(weighed.pop(), "weighs") in DESCRIPTIONS["glass"].paper_weight
    assert extended.describe(glass, result("weigh", weigh)).text == "It weighs a little bit heavy."
    # the paper's phrase is the true material's even where the readings indicate another
    metal_touch = paper.describe(glass, result("touch", touch_readings("metal")))
    assert metal_touch.evidence["indicated_material"] == "metal"
    assert phrase(metal_touch.text, "feels") in DESCRIPTIONS["glass"].haptics
    knock = KnockReadings(impact_speed=0.3, peak_force=5.0, contact_time=0.001, impulse=0.01, impact_time=0.1)
    assert paper.describe(glass, result("knock_on", knock)).text == "It is made of glass."
    assert extended.describe(glass, result("knock_on", knock)).text == "It is probably made of glass."
    # fibre has no recording: the paper knows it for certain, whatever the classifier would say
    assert paper.describe(scene_object("fibre"), result("knock_on", knock)).text == "It is made of fibre."
    fibre_words = {f"It sounds {w}." for w in DESCRIPTIONS["fibre"].sound}
    indistinct = perceiver(Protocol.PAPER, "indistinct")
    assert indistinct.describe(scene_object("fibre"), result("knock_on", knock)).text in fibre_words


def test_paper_knocks_replay_one_clip_per_object_cropped_to_one_second_from_its_first_tenth():
    paper = perceiver(Protocol.PAPER, seed=5)
    knock = KnockReadings(impact_speed=0.3, peak_force=5.0, contact_time=0.001, impulse=0.01, impact_time=0.1)
    glass = scene_object("glass")
    played = [paper.describe(glass, result("knock_on", knock, t)) for t in (1.0, 2.0, 3.0, 4.0)]
    assert len({feedback.evidence["clip_id"] for feedback in played}) == 1  # the object's one clip
    recording = ThreeClipSounds().audio("glass/Clip_1")
    for feedback in played:
        assert feedback.audio.size == 16000 and feedback.evidence["gain"] == 1.0  # one second, as recorded
        start = int(np.flatnonzero(recording == feedback.audio[0])[0])
        assert 0 <= start <= recording.size // 10  # a random start within the first tenth
        assert feedback.recording.crop_start_s == start / 16000  # the knock names where its crop starts
        assert feedback.recording.clip_id == feedback.evidence["clip_id"]
        assert np.array_equal(feedback.audio[: recording.size - start], recording[start:])
    assert len({feedback.audio[0] for feedback in played}) > 1  # a new crop each knock
    extended = perceiver(Protocol.EXTENDED, seed=5)
    clips = {extended.describe(glass, result("knock_on", knock, t)).evidence["clip_id"] for t in range(12)}
    assert len(clips) > 1  # the extended protocol plays a new recording each knock

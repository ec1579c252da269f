"""The paper protocol's sentence model: assigned Table 1 phrases, the paper's sound sentences, and the
perceiver choosing its sentence model by protocol."""

from __future__ import annotations

import re

import numpy as np
import pytest
from helpers_perception import BANDS

from pipeline.perception.calibration import Calibration
from pipeline.perception.information import mutual_information, word_model_table
from pipeline.perception.paper_words import (
    UNCERTAIN_PREFIX,
    paper_sound_sentence,
    paper_touch_sentence,
    paper_weight_sentence,
    touch_material,
)
from pipeline.perception.perceiver import Perceiver
from pipeline.perception.sound import ImpactClip
from pipeline.perception.vocabulary import DESCRIPTIONS, NO_CLEAR_IMPACT
from pipeline.types import (
    GroundTruth,
    KnockReadings,
    Protocol,
    SceneObject,
    SkillResult,
    TouchReadings,
    Trajectory,
    WeighReadings,
)
from training.predict import SoundPrediction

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
def test_touch_and_weight_phrases_come_from_the_indicated_materials_table_1_list(material):
    assert touch_material(touch_readings(material), DENSITY) == material
    felt = {phrase(paper_touch_sentence(material, seed, "obj0|0.1"), "feels") for seed in range(60)}
    weighed = {
        phrase(paper_weight_sentence(MASS_G[material], BANDS, seed, "obj0|0.1"), "weighs")
        for seed in range(60)
    }
    assert felt == set(DESCRIPTIONS[material].haptics)  # every phrase of the list, and only those
    assert weighed == set(DESCRIPTIONS[material].paper_weight)
    assert DESCRIPTIONS[material].weight_number in weighed  # the numbers are drawn like the words


def test_touch_material_leaves_out_readings_that_are_not_finite():
    glass = touch_readings("glass")
    no_stroke = TouchReadings(**{**glass.as_dict(), "friction": float("nan")})
    assert touch_material(no_stroke, DENSITY) == "glass"
    with pytest.raises(ValueError, match="touch densities"):
        touch_material(glass, {})


def test_assigned_phrases_repeat_for_the_same_object_and_episode_and_vary_across_them():
    same = {paper_touch_sentence("glass", 7, "obj1|0.15") for _ in range(5)}
    assert len(same) == 1
    across_objects = {paper_touch_sentence("glass", 7, f"obj1|0.{i}") for i in range(40)}
    assert len(across_objects) == len(DESCRIPTIONS["glass"].haptics)


def test_paper_distinct_sound_sentences_follow_the_85_and_50_percent_thresholds():
    def said(p_top, p_second=None):
        rest = 1.0 - p_top if p_second is None else p_second
        probabilities = {"glass": p_top, "ceramic": rest, NO_CLEAR_IMPACT: 0.0}
        return paper_sound_sentence(probabilities, "distinct", np.random.default_rng(0))

    assert said(0.86) == "It is made of glass."
    assert said(0.85) == "It is probably made of glass."
    assert said(0.51) == "It is probably made of glass."
    assert said(0.50, 0.30) == (
        f"{UNCERTAIN_PREFIX} It could be glass with a 50% chance, or ceramic with a 30% chance."
    )
    silent = {"glass": 0.0, "metal": 0.0, NO_CLEAR_IMPACT: 1.0}
    assert paper_sound_sentence(silent, "distinct", np.random.default_rng(0)) == "It is made of fibre."
    with pytest.raises(ValueError, match="unknown sound mode"):
        paper_sound_sentence(silent, "loud", np.random.default_rng(0))


def test_paper_indistinct_sound_sentences_name_one_or_two_classes():
    confident = {"metal": 0.7, "glass": 0.3}
    one = {paper_sound_sentence(confident, "indistinct", np.random.default_rng(i)) for i in range(30)}
    assert one == {f"It sounds {w}." for w in DESCRIPTIONS["metal"].sound}
    unsure = {"plastic": 0.5, "ceramic": 0.4, "glass": 0.1}
    two = {paper_sound_sentence(unsure, "indistinct", np.random.default_rng(i)) for i in range(60)}
    expected = {
        f"It sounds {a} mostly and also a little bit {b}."
        for a in DESCRIPTIONS["plastic"].sound
        for b in DESCRIPTIONS["ceramic"].sound
    }
    assert two == expected
    silent = {"metal": 0.0, NO_CLEAR_IMPACT: 1.0}
    fibre = {paper_sound_sentence(silent, "indistinct", np.random.default_rng(i)) for i in range(30)}
    assert fibre == {f"It sounds {w}." for w in DESCRIPTIONS["fibre"].sound}


def test_the_paper_word_model_carries_the_papers_bits_per_action():
    materials = list(DESCRIPTIONS)
    assert mutual_information(word_model_table("weight"), materials) == pytest.approx(np.log2(5), abs=1e-9)
    assert mutual_information(word_model_table("sound"), materials) == pytest.approx(2.16, abs=0.005)
    assert mutual_information(word_model_table("haptics"), materials) == pytest.approx(1.71, abs=0.005)
    assert mutual_information({"It feels hard.": dict.fromkeys(materials, 3)}, materials) == 0.0


# ---- the perceiver picks the sentence model by protocol ---------------------------------------
class FixedClassifier:
    """A test double of training.predict.SoundClassifier: always the same prediction."""

    sample_rate = 16000
    classes = ("metal", "glass", "ceramic", "plastic")

    def __init__(self, probabilities: dict[str, float]):
        self.probabilities = probabilities

    def predict(self, audio: np.ndarray) -> SoundPrediction:
        return SoundPrediction(
            material=max(self.probabilities, key=self.probabilities.get), probabilities=self.probabilities
        )


class OneClipSounds:
    """A test double of ImpactSounds: a recording for every material but fibre."""

    def play(self, material: str, gain: float, rng: np.random.Generator) -> ImpactClip:
        clip_id = None if material == "fibre" else f"{material}/Clip_1"
        return ImpactClip(np.zeros(160, np.float32), 16000, clip_id, gain)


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
    return SkillResult(skill, "obj0", True, None, readings, empty_trajectory(), t_start=t_start)


def perceiver(protocol: Protocol, sound_mode: str = "distinct", seed: int = 3) -> Perceiver:
    classifier = FixedClassifier({"glass": 0.9, "ceramic": 0.1, NO_CLEAR_IMPACT: 0.0})
    return Perceiver.from_parts(
        calibration(), classifier, OneClipSounds(), sound_mode, "adjective", seed, protocol
    )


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
    knock = KnockReadings(impact_speed=0.3, peak_force=5.0, contact_time=0.001, impulse=0.01, impact_time=0.1)
    assert paper.describe(glass, result("knock_on", knock)).text == "It is made of glass."
    assert extended.describe(glass, result("knock_on", knock)).text == "It is probably made of glass."
    # fibre has no recording: the paper knows it for certain, whatever the classifier would say
    assert paper.describe(scene_object("fibre"), result("knock_on", knock)).text == "It is made of fibre."
    fibre_words = {f"It sounds {w}." for w in DESCRIPTIONS["fibre"].sound}
    indistinct = perceiver(Protocol.PAPER, "indistinct")
    assert indistinct.describe(scene_object("fibre"), result("knock_on", knock)).text in fibre_words

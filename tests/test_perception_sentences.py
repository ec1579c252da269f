"""Sentences from readings (haptics, weight, sound), thresholds, likelihoods and the calibration file."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers_perception import BANDS

from pipeline.perception.calibration import Calibration, fit_haptic_thresholds, fit_weight_bands
from pipeline.perception.haptics import haptic_phrases, haptic_sentence, phrase_words
from pipeline.perception.likelihood import SentenceLikelihood, canonical_sentence
from pipeline.perception.measured import MeasuredSentences
from pipeline.perception.sound import impact_gain, sound_sentence, thud
from pipeline.perception.thresholds import best_split
from pipeline.perception.vocabulary import DESCRIPTIONS, NO_CLEAR_IMPACT
from pipeline.perception.weight import weight_band, weight_sentence
from pipeline.protocols.paper import PaperSentences
from pipeline.types import Protocol, TouchReadings

THRESHOLDS = {"soft": 4000.0, "flexible": 240.0, "rigid": 1.8e5, "cold": 6.2, "smooth": 0.35, "tough": 9.0e4}


def readings(stiffness, cold, friction):
    return TouchReadings(
        contact_force=1.0, compression_mm=0.1, stiffness=stiffness, temperature_drop_c=cold, friction=friction
    )


def test_phrases_split_into_table_1_adjectives():
    assert phrase_words("rigid, cold, and smooth") == ("rigid", "cold", "smooth")
    assert phrase_words("hard and cold") == ("hard", "cold")
    assert set(haptic_phrases()) == {p for w in DESCRIPTIONS.values() for p in w.haptics}


@pytest.mark.parametrize(
    ("reading", "allowed"),
    [
        (readings(2.0e5, 10.5, 0.25), {"It feels rigid, cold, and smooth."}),
        (readings(1.2e5, 10.5, 0.40), {"It feels hard and cold.", "It feels tough."}),
        (readings(1.5e5, 6.8, 0.22), {"It feels cold and smooth."}),
        (readings(1.5e5, 5.0, 0.22), {"It feels hard and smooth.", "It feels tough."}),
        (readings(1.3e5, 5.5, 0.47), {"It feels tough."}),
        (readings(6.0e4, 4.5, 0.40), {"It feels hard."}),
        (readings(290.0, 4.5, 0.50), {"It feels soft."}),
        (readings(190.0, 1.5, 0.57), {"It feels soft.", "It feels flexible."}),
    ],
)
def test_haptic_sentence_follows_the_readings(reading, allowed):
    said = {haptic_sentence(reading, THRESHOLDS, np.random.default_rng(i)) for i in range(30)}
    assert said == allowed


def test_soft_objects_are_never_called_tough_or_hard():
    for seed in range(20):
        text = haptic_sentence(readings(200.0, 1.0, 0.9), THRESHOLDS, np.random.default_rng(seed))
        assert text in ("It feels soft.", "It feels flexible.")


def test_weight_sentences_numeric_and_adjective():
    rng = np.random.default_rng(0)
    assert weight_sentence(148.4, "numeric", BANDS, rng) == "It weighs 148g."
    assert weight_sentence(148.0, "adjective", BANDS, rng) == "It weighs a little bit heavy."
    assert weight_sentence(310.0, "adjective", BANDS, rng) == "It weighs heavy."
    assert weight_sentence(29.0, "adjective", BANDS, rng) == "It weighs light."
    assert weight_band(10.0, BANDS) == "fibre" and weight_band(5000.0, BANDS) == "metal"
    assert {weight_sentence(100.0, "adjective", BANDS, np.random.default_rng(i)) for i in range(20)} == {
        "It weighs average weight.",
        "It weighs not too light nor not too heavy.",
    }
    with pytest.raises(ValueError, match="unknown weight mode 'grams'"):
        weight_sentence(1.0, "grams", BANDS, rng)


def test_sound_sentences_in_both_modes():
    rng = np.random.default_rng(0)
    probabilities = {"metal": 0.9, "glass": 0.1, NO_CLEAR_IMPACT: 0.0}
    assert sound_sentence(probabilities, "metal", "distinct", rng) == "It is probably made of metal."
    two_way = {"plastic": 0.47, "ceramic": 0.35, "glass": 0.18, NO_CLEAR_IMPACT: 0.0}
    assert sound_sentence(two_way, "plastic", "distinct", rng) == (
        "It could be plastic with a 47% chance, or ceramic with a 35% chance."
    )
    assert sound_sentence(two_way, "plastic", "indistinct", rng) in ("It sounds dull.", "It sounds muffled.")
    silent = {"metal": 0.0, NO_CLEAR_IMPACT: 1.0}
    assert sound_sentence(silent, None, "distinct", rng) == "There is no obvious impact sound."
    assert sound_sentence(silent, None, "indistinct", rng) in ("It sounds muted.", "It sounds silent.")
    with pytest.raises(ValueError, match="unknown sound mode"):
        sound_sentence(silent, None, "loud", rng)


def test_thud_is_quiet_and_gain_follows_the_impulse():
    audio = thud(16000, -70.0, 1.0, np.random.default_rng(0))
    frame = 160
    rms = np.sqrt(np.mean(audio[: audio.size // frame * frame].reshape(-1, frame) ** 2, axis=1)).max()
    assert 20 * np.log10(rms) == pytest.approx(-70.0, abs=1.0)
    assert np.abs(audio).max() < 1e-3
    assert impact_gain(0.2, 0.1) == 2.0 and impact_gain(0.05, 0.1) == 0.5
    assert impact_gain(100.0, 0.1) == 4.0 and impact_gain(1.0, 0.0) == 1.0


def test_best_split_separates_classes():
    values = np.array([1.0, 2.0, 3.0, 10.0, 11.0, 12.0])
    positive = np.array([True, True, True, False, False, False])
    assert best_split(values, positive, positive_below=True) == pytest.approx(6.5)
    assert best_split(values, positive, positive_below=True, log=True) == pytest.approx(np.sqrt(30.0))
    with pytest.raises(ValueError, match="both classes"):
        best_split(values, np.ones(6, bool), True)


def _table():
    import pandas as pd

    rng = np.random.default_rng(1)
    rows = []
    spec = {
        "metal": (300, 2e5, 10.5, 0.25, False),
        "glass": (150, 1.5e5, 6.7, 0.22, False),
        "ceramic": (100, 1.3e5, 5.6, 0.46, False),
        "plastic": (30, 6e4, 4.5, 0.48, False),
        "fibre": (10, 190, 1.5, 0.57, True),
    }
    for material, (mass, k, cold, mu, soft) in spec.items():
        for _ in range(8):
            rows.append(
                {
                    "material": material,
                    "soft": soft,
                    "mass_g": mass * rng.uniform(0.87, 1.13),
                    "stiffness": k * rng.uniform(0.9, 1.1),
                    "temperature_drop_c": cold + rng.normal(0, 0.2),
                    "friction": mu + rng.normal(0, 0.01),
                }
            )
    rows.append(
        {
            "material": "plastic",
            "soft": True,
            "mass_g": 31.0,
            "stiffness": 290.0,
            "temperature_drop_c": 4.4,
            "friction": 0.5,
        }
    )
    return pd.DataFrame(rows)


def test_fitted_thresholds_and_bands_separate_the_materials():
    table = _table()
    thresholds = fit_haptic_thresholds(table)
    assert 290.0 < thresholds["soft"] < 5e4
    assert thresholds["cold"] + 1.5 > 6.7 + 0.3 and thresholds["cold"] < 10.0
    bands = fit_weight_bands(table)
    assert [b["material"] for b in bands] == ["fibre", "plastic", "ceramic", "glass", "metal"]
    assert 12 < bands[0]["upper_g"] < 26 and bands[-1]["upper_g"] is None


def _calibration():
    return Calibration(
        materials=["metal", "glass", "ceramic", "plastic", "fibre"],
        haptic_thresholds=THRESHOLDS,
        weight_bands=BANDS,
        reference_impulse={"metal": 0.28},
        thud_level_db=-70.0,
        sample_rate=16000,
        weight_density={
            "metal": {"mean_g": 300.0, "std_g": 25.0},
            "glass": {"mean_g": 150.0, "std_g": 12.0},
            "ceramic": {"mean_g": 100.0, "std_g": 7.0},
            "plastic": {"mean_g": 30.0, "std_g": 2.5},
            "fibre": {"mean_g": 10.0, "std_g": 1.2},
        },
        touch_density={
            "metal": {
                "log10_stiffness": {"mean": 5.3, "std": 0.05},
                "temperature_drop_c": {"mean": 10.5, "std": 0.3},
            },
            "fibre": {
                "log10_stiffness": {"mean": 2.3, "std": 0.05},
                "temperature_drop_c": {"mean": 1.5, "std": 0.3},
            },
        },
        sentences={
            "extended": {
                "knock_on": {
                    "distinct": {
                        "It is probably made of glass.": {"glass": 8, "ceramic": 2},
                        "It is probably made of metal.": {"metal": 10},
                        "There is no obvious impact sound.": {"fibre": 10},
                        "It could be plastic or ceramic.": {"plastic": 5, "ceramic": 5},
                    },
                    "indistinct": {"It sounds tinkling.": {"glass": 10}},
                },
                "weigh": {"adjective": {"It weighs heavy.": {"metal": 10}}},
            },
            "paper": {
                "knock_on": {
                    "distinct": {
                        "The material cannot be certainly confirmed according to the impact sound. "
                        "It could be plastic or ceramic.": {"plastic": 5, "ceramic": 5},
                        "It is made of metal.": {"metal": 10},
                    },
                },
                "weigh": {"table1": {"It weighs 150g.": {"glass": 10}, "It weighs 300g.": {"metal": 10}}},
            },
        },
    )


def test_sentence_likelihood_from_counts(tmp_path):
    path = tmp_path / "perception.json"
    _calibration().save(path)
    likelihood = SentenceLikelihood.load(path, Protocol.EXTENDED, MeasuredSentences())
    p = likelihood.likelihood("knock_on", "It is probably made of glass.")
    assert set(p) == set(likelihood.materials) and all(v > 0 for v in p.values())
    assert max(p, key=p.get) == "glass" and p["fibre"] < p["ceramic"] < p["glass"]
    two_way = likelihood.likelihood(
        "knock_on", "It could be plastic with a 51% chance, or ceramic with a 40% chance."
    )
    assert two_way["plastic"] > two_way["metal"] and two_way["ceramic"] > two_way["glass"]
    assert likelihood.likelihood("weigh", "It weighs heavy.")["metal"] > 0.5
    unknown = likelihood.likelihood("touch", "It feels sticky.")
    assert len(set(unknown.values())) == 1
    numeric = likelihood.likelihood("weigh", "It weighs 148g.")
    assert max(numeric, key=numeric.get) == "glass" and min(numeric.values()) > 0
    assert (
        canonical_sentence("It could be a with a 1% chance, or b with a 2% chance.") == "It could be a or b."
    )


def test_paper_likelihood_reads_the_paper_tables_and_never_the_numeric_density(tmp_path):
    path = tmp_path / "perception.json"
    _calibration().save(path)
    paper = SentenceLikelihood.load(path, Protocol.PAPER, PaperSentences())
    # "150g" is a Table 1 weight word under the paper protocol, fixed by its rules, not a measured mass
    assert paper.likelihood("weigh", "It weighs 150g.") == {
        "metal": 0.0,
        "glass": 0.5,
        "ceramic": 0.0,
        "plastic": 0.0,
        "fibre": 0.0,
    }
    assert paper.likelihood("weigh", "It weighs heavy.")["metal"] == 0.5  # Table 1, not the counts
    assert paper.likelihood("touch", "It feels tough.")["ceramic"] == 0.5
    uncertain = paper.likelihood(
        "knock_on",
        "The material cannot be certainly confirmed according to the impact sound. "
        "It could be plastic with a 48% chance, or ceramic with a 31% chance.",
    )
    assert uncertain["plastic"] > uncertain["metal"] and uncertain["ceramic"] > uncertain["glass"]
    assert paper.likelihood("knock_on", "It is probably made of metal.") == paper.uniform()
    calibration = _calibration()
    calibration.sentences.pop("paper")
    calibration.save(path)
    with pytest.raises(ValueError, match="protocol 'paper'"):
        SentenceLikelihood.load(path, Protocol.PAPER, PaperSentences())


def test_calibration_file_errors_name_the_file(tmp_path):
    missing = tmp_path / "none.json"
    with pytest.raises(FileNotFoundError, match=r"none\.json"):
        Calibration.load(missing)
    foreign = tmp_path / "foreign.json"
    foreign.write_text(json.dumps({"format": "other"}))
    with pytest.raises(ValueError, match=r"foreign\.json"):
        Calibration.load(foreign)
    path = tmp_path / "ok.json"
    _calibration().save(path)
    assert Calibration.load(path) == _calibration()

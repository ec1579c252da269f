"""Re-wording for training (`matcha export --reword`): many surface forms per extended-protocol
sentence, none of them near a held-out table's wording; paper-protocol episodes keep theirs."""

from __future__ import annotations

import json
import re
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from edit_distance import distance, levenshtein, nearest, normalised
from test_protocol_paraphrased import replay_script, runtime

from finetune.data import surface_forms, trained_on
from pipeline.agent.transcript import Transcript
from pipeline.cli import main
from pipeline.episodes.episode import run_episode
from pipeline.episodes.spec import EpisodeSpec
from pipeline.export.dataset import read_jsonl
from pipeline.export.wording import SURFACE_FORMS, Rewording, SurfaceForms
from pipeline.perception.vocabulary import DESCRIPTIONS
from pipeline.protocols.extended import extended_sentences
from pipeline.protocols.paraphrased import PARAPHRASES, Paraphrases
from pipeline.record.writer import McapRecorder
from pipeline.types import Protocol, SoundMode

REPO_ROOT = Path(__file__).resolve().parent.parent
HELD_OUT = (PARAPHRASES, REPO_ROOT / "benchmarks" / "data" / "paraphrases_b.tsv")
# A third table, written after the forms by an author who saw neither them nor the other tables:
# near none of the forms, but sharing words with them as any author's wording would. These are the
# words the forms had when it came; no form may take another word of its own.
THIRD = REPO_ROOT / "benchmarks" / "data" / "paraphrases_c.tsv"
SHARED_WITH_THIRD = frozenset(
    "above attempt best beyond block but cushiony damped down durable extremely faint featherlight get"  # noqa: SIM905
    " going guess hefty high knocking loose make mass material middle my noise quiet range road seems"
    " sleek smothered suggests though typical unyielding very work".split()
)
# Never this near: at most 3 character edits per 10 (normalised: lower case, punctuation as spaces).
# A held-out sentence with one word of four or five swapped, or a frame of it with another short
# adjective ("The knock sounds flat." beside "The knock sounds glassy.", 0.17), falls below it.
NEAREST_ALLOWED = 0.3
# The forms do not depend on the digits but for their length: every sentence, grams at a few sizes
GRAMS = {f"It weighs {grams}g." for grams in (3, 12, 31, 98, 150, 302)}
FORMS = SurfaceForms.load()
# Words any wording may share with a held-out table: function words, which carry no wording of
# their own (prepositions, pronouns, auxiliaries; the possessive "s" of "robot's").
FUNCTION_WORDS = frozenset(
    {"as", "at", "by", "for", "from", "than", "up", "when", "its", "this", "you", "s"}
    | {"can", "did", "does", "has", "was"}
)
# Words a form may share with a held-out table though no canonical sentence spells them: the unit
# of the canonical numeric sentence, whose "g" of `It weighs {grams}g.` is grams.
UNIT_WORDS = frozenset({"grams"})


def checked_sentences() -> list[str]:
    """Every sentence the extended protocol says, the numeric weights at the sizes of `GRAMS`."""
    numeric = {f"It weighs {grams}g." for grams in range(1, 451)}
    return [s for s in extended_sentences() if s not in numeric or s in GRAMS]


@cache
def every_form() -> tuple[str, ...]:
    return tuple(form for sentence in checked_sentences() for form in FORMS.forms(sentence))


def test_the_distance_is_levenshtein_over_the_normalised_sentences():
    rng = np.random.default_rng(0)
    for _ in range(500):
        a, b = ("".join(rng.choice(list("ab c"), rng.integers(0, 30))) for _ in range(2))
        table = np.arange(len(b) + 1)
        for i, x in enumerate(a, start=1):
            row = [i]
            for j, y in enumerate(b, start=1):
                row.append(min(table[j] + 1, row[j - 1] + 1, table[j - 1] + (x != y)))
            table = np.array(row)
        assert levenshtein(a, b) == table[-1]
    assert normalised("It weighs 150 g.") == "it weighs 150 g" and distance("It is hot.", "it is hot") == 0


def test_every_sentence_the_extended_protocol_says_has_many_forms_and_none_is_canonical():
    for sentence in extended_sentences():
        forms = FORMS.forms(sentence)
        assert len(forms) >= 6 and sentence not in forms, sentence
    weighed = FORMS.forms("It weighs 150g.")
    assert {"It weighs 150 g.", "It weighs 150 grams.", "It weighs 0.15 kg."} <= set(weighed)
    assert "0.15 kg, once weighed." in weighed  # the number first
    assert "Heavy, once weighed." in FORMS.forms("It weighs heavy.")  # the cue first ...
    assert "Picked up, it feels heavy." in FORMS.forms("It weighs heavy.")  # ... and last
    assert "Presumably made of glass." in FORMS.forms("It is probably made of glass.")  # a hedge
    assert len(every_form()) > 7000


@pytest.mark.parametrize("table", (*HELD_OUT, THIRD), ids=lambda path: path.name)
def test_no_form_comes_near_a_sentence_of_a_held_out_table(table: Path):
    wording = Paraphrases.load(table)
    theirs = [wording.paraphrase(sentence) for sentence in checked_sentences()]
    assert nearest(list(every_form()), theirs, NEAREST_ALLOWED) == []


def content_words(sentences: list[str] | tuple[str, ...]) -> set[str]:
    """The lower-cased alphabetic words of `sentences` but the function words."""
    return {w for s in sentences for w in re.findall(r"[a-z]+", s.lower())} - FUNCTION_WORDS


def unseen_words(table: Path) -> set[str]:
    """The content words of a held-out table's sentences that no canonical sentence has: the
    wording the agent can only read there."""
    wording = Paraphrases.load(table)
    theirs = [wording.paraphrase(sentence) for sentence in checked_sentences()]
    return content_words(theirs) - content_words(extended_sentences())


@pytest.mark.parametrize("table", HELD_OUT, ids=lambda path: path.name)
def test_no_form_has_a_word_only_a_held_out_table_has(table: Path):
    assert content_words(every_form()) & (unseen_words(table) - UNIT_WORDS) == set()


def test_the_forms_take_no_word_of_the_third_table_they_did_not_have_when_it_came():
    assert content_words(every_form()) & (unseen_words(THIRD) - UNIT_WORDS) <= SHARED_WITH_THIRD
    assert {"clang", "chilly", "weighty", "scale"} <= unseen_words(THIRD) - content_words(every_form())


def test_the_unseen_words_are_the_tables_own_and_not_the_canonical_or_function_words():
    unseen = set().union(*map(unseen_words, HELD_OUT))
    assert {"glassy", "thud", "scale", "tap", "icy", "lift", "somewhat", "moderate", "grams"} <= unseen
    assert not unseen & {"heavy", "knock", "sounds", "weighs", "the", "from", "when"}


def test_no_weight_form_names_two_materials_bands():
    """A form of one material's weight word is none of another material's (fibre's two share)."""
    band = {word: m for m, words in DESCRIPTIONS.items() for word in words.weight}
    assert set(FORMS.words["weight"]) == set(band)
    written = {word: set(FORMS.forms(f"It weighs {word}.")) for word in band}
    for one, other in ((a, b) for a in band for b in band if band[a] != band[b]):
        assert not written[one] & written[other], (one, other)


def test_a_value_s_own_sentences_are_forms_of_that_value_alone():
    """`value_frames`: whole sentences that carry a band without its canonical word."""
    assert "It is leaden." in FORMS.forms("It weighs heavy.")
    assert "It is leaden." not in FORMS.forms("It weighs a little bit heavy.")
    assert "A featherweight." in FORMS.forms("It weighs underweight.")  # fibre's two bands share theirs
    assert "It yields to a squeeze." in FORMS.forms("It feels soft.")
    assert "It yields to a squeeze." not in FORMS.forms("It feels flexible.")


def test_the_check_finds_a_held_out_sentence_or_a_near_one_among_the_forms():
    theirs = ["The scale reads 150 grams.", "The knock sounds glassy."]
    forms = [*every_form()[:50], "the scale reads 150 grams", "The knock sounds flat."]
    assert [pair[1] for pair in nearest(forms, theirs, NEAREST_ALLOWED)] == [
        "the scale reads 150 grams",
        "The knock sounds flat.",
    ]


def test_the_second_table_is_worded_apart_from_the_shipped_one_and_the_protocols():
    shipped, second = (Paraphrases.load(path) for path in HELD_OUT)
    sentences = checked_sentences()
    ours = [second.paraphrase(s) for s in sentences]
    assert nearest(ours, [shipped.paraphrase(s) for s in sentences] + sentences, NEAREST_ALLOWED) == []


def transcript(*feedback: str) -> Transcript:
    lines = Transcript(instruction="pick up the glass block", names=("red block", "blue block"))
    lines.add(0, "human", "scene", 0.0)
    for text in feedback:
        lines.add(1, "ai", "glass? two > robot.weigh(red block)", 0.0)
        lines.add(1, "feedback", text, 0.0)
    return lines


def test_the_share_of_extended_episodes_is_reworded_seeded_and_the_paper_protocol_never():
    rewording = Rewording(FORMS, 0.5, seed=7)
    recorded = transcript("It weighs 150g.", "It is in the container.")
    drawn = [
        rewording.transcript("extended", "extended-bayes-distinct", seed, recorded) for seed in range(200)
    ]
    reworded = [surfaces for _, surfaces in drawn if surfaces]
    assert 70 < len(reworded) < 130
    for (lines, surfaces), seed in zip(drawn, range(200), strict=True):
        assert (lines, surfaces) == rewording.transcript(
            "extended", "extended-bayes-distinct", seed, recorded
        )
        said = [t.text for t in lines.turns if t.speaker == "feedback"]
        if surfaces:
            assert said == [s.text for s in surfaces] and said[0] in FORMS.forms("It weighs 150g.")
            assert [s.key for s in surfaces] == ["It weighs {grams}g.", "It is in the container."]
        else:
            assert lines is recorded
        assert [t.text for t in lines.turns if t.speaker != "feedback"] == [
            t.text for t in recorded.turns if t.speaker != "feedback"
        ]
    assert len({surfaces[0].text for surfaces in reworded}) > 10
    everything = Rewording(FORMS, 1.0, seed=7)
    assert all(
        everything.transcript("paper", "paper-bayes-distinct", s, recorded)[1] == () for s in range(50)
    )


def test_a_sentence_without_forms_is_an_error_naming_it_and_the_file():
    with pytest.raises(ValueError, match=r"no surface forms of 'It hums\.' in .*surface_forms\.yaml"):
        Rewording(FORMS, 1.0, 0).transcript("extended", "s", 1, transcript("It hums."))


def test_a_malformed_surface_forms_file_is_named(tmp_path: Path):
    path = tmp_path / "forms.yaml"
    path.write_text('sentences:\n  - canonical: "It is {colour}."\n    frames: ["Colour: {colour}."]\n')
    with pytest.raises(ValueError, match=r"forms\.yaml: 'It is \{colour\}\.': no numbers or words for"):
        SurfaceForms.load(path)
    path.write_text(
        'words: {size: {big: [big]}}\nsentences:\n  - canonical: "It is {size}."\n    frames: ["{hue}."]\n'
    )
    with pytest.raises(ValueError, match=r"frame '\{hue\}\.' of 'It is \{size\}\.': unknown \['hue'\]"):
        SurfaceForms.load(path)
    entry = (
        'words: {size: {big: [big]}}\nsentences:\n  - canonical: "It is {size}."\n    frames: ["{size}."]\n'
    )
    path.write_text(entry + '    value_frames: {size: {small: ["Tiny."]}}\n')
    with pytest.raises(
        ValueError, match=r"value_frames\.size of 'It is \{size\}\.': no such value \['small'\]"
    ):
        SurfaceForms.load(path)
    path.write_text(entry + '    value_frames: {hue: {red: ["Red."]}}\n')
    with pytest.raises(
        ValueError, match=r"value_frames of 'It is \{size\}\.': 'hue' is none of its word fields"
    ):
        SurfaceForms.load(path)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Replayed episodes (every skill, then the pick) under the paper and the extended protocol."""
    folder = tmp_path_factory.mktemp("episodes")
    lines = folder / "lines"
    lines.mkdir()
    for protocol in (Protocol.PAPER, Protocol.EXTENDED):
        for seed in (1003, 1004, 1005):
            script = replay_script(lines, seed)
            spec = EpisodeSpec(f"replay:{script}", SoundMode.DISTINCT, seed, protocol)
            (folder / spec.setting).mkdir(exist_ok=True)
            with McapRecorder(folder / spec.setting / f"{spec.episode_id}.mcap") as recorder:
                assert run_episode(spec, runtime(), recorder).complete
    return folder


def feedback_of(messages: list[dict]) -> list[str]:
    return [line for m in messages if m["role"] == "user" for line in m["content"].split("\n")]


def test_the_export_rewords_the_extended_episodes_and_says_how_in_manifest_and_card(
    recorded: Path, tmp_path: Path
):
    plain, reworded = tmp_path / "plain", tmp_path / "reworded"
    sources = [str(recorded / name) for name in sorted(p.name for p in recorded.iterdir()) if name != "lines"]
    assert main(["export", *sources, "--out", str(plain), "--val-fraction", "0"]) == 0
    arguments = ["--val-fraction", "0", "--reword", "1", "--reword-seed", "3"]
    assert main(["export", *sources, "--out", str(reworded), *arguments]) == 0
    before, after = read_jsonl(plain / "train.jsonl"), read_jsonl(reworded / "train.jsonl")
    assert len(before) == len(after) == 6
    manifest = json.loads((reworded / "dataset.json").read_text())
    card = (reworded / "README.md").read_text()
    extended, paper = before[:3], before[3:]  # sorted by setting: extended-replay-... first
    assert after[3:] == paper  # the official wording stays
    for old, new in zip(extended, after[:3], strict=True):
        assert [m["role"] for m in old] == [m["role"] for m in new]
        assert [m for m in old if m["role"] == "assistant"] == [m for m in new if m["role"] == "assistant"]
        changed = [(a, b) for a, b in zip(feedback_of(old), feedback_of(new), strict=True) if a != b]
        assert len(changed) == 4  # knock, touch, weigh, pick: every feedback sentence
        for was, now in changed:
            assert was.startswith("Feedback: ") and now.startswith("Feedback: ")
            assert now.removeprefix("Feedback: ") in FORMS.forms(was.removeprefix("Feedback: "))
    assert manifest["rewording"]["share"] == 1.0 and manifest["rewording"]["seed"] == 3
    assert manifest["splits"]["train"]["reworded"] == 3 and "rewording" not in json.loads(
        (plain / "dataset.json").read_text()
    )
    sentences = manifest["rewording"]["train_sentences"]
    assert sum(counts["reworded"] for counts in sentences.values()) == 12
    assert all(1 <= counts["forms"] <= counts["reworded"] for counts in sentences.values())
    assert manifest["rewording"]["surface_forms"]["file"] == SURFACE_FORMS.name
    assert "## Re-worded feedback" in card
    for key, counts in sentences.items():
        assert f"| {key} | {counts['reworded']} | {counts['forms']} |" in card
    assert "the turn texts are as recorded, but for the re-worded feedback (below)" in card
    forms = sorted(counts["forms"] for counts in sentences.values())  # what the fine-tune's metrics say
    summary = {"sentences": len(forms), "min": forms[0], "median": float(np.median(forms)), "max": forms[-1]}
    assert (
        surface_forms(manifest) == summary
        and surface_forms(json.loads((plain / "dataset.json").read_text())) is None
    )
    assert trained_on(manifest)["reworded_episodes"] == 3


def test_the_export_refuses_a_share_out_of_range_and_the_hf_format(recorded: Path, tmp_path: Path):
    out = tmp_path / "set"
    with pytest.raises(SystemExit):
        main(["export", str(recorded), "--out", str(out), "--reword", "1.5"])
    assert main(["export", str(recorded), "--out", str(out), "--reword", "0.5", "--format", "hf"]) == 2
    assert not out.exists()

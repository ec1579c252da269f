"""The planners on a small simulated environment (unit tests of the planners' logic)."""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.agent.base import EpisodeContext
from pipeline.agent.grammar import Command, parse_command
from pipeline.agent.loop import ActionReport, ChatResult, ChatSession, run_chat
from pipeline.agent.planners.bayes import COUNT_WORDS, BayesPlanner
from pipeline.agent.planners.gist import evidence_gist
from pipeline.agent.planners.outcomes import outcome_table, vocabulary_sentences
from pipeline.agent.planners.random_planner import RandomPlanner
from pipeline.agent.planners.slips import slipped_names
from pipeline.agent.planners.sound_rule import SoundRulePlanner
from pipeline.agent.transcript import Observation, Transcript
from pipeline.params import ExtendedProtocolParams
from pipeline.perception.measured import MeasuredSentences
from pipeline.perception.vocabulary import (
    NO_CLEAR_IMPACT,
    distinct_sound_sentence,
    indistinct_sound_sentence,
)
from pipeline.protocols.extended import ExtendedChat
from pipeline.protocols.paper import PaperChat, PaperSentences, percent, ranked_classes
from pipeline.types import Protocol, SoundMode
from training.prediction import SoundPrediction

MATERIALS = ["metal", "glass", "ceramic", "plastic", "fibre"]
WEIGHT = {
    "metal": "heavy",
    "glass": "a little bit heavy",
    "ceramic": "average weight",
    "plastic": "light",
    "fibre": "lightweight",
}
KNOCK_ACCURACY = 0.8


class TableLikelihood:
    """P(sentence | material): knocks right with KNOCK_ACCURACY, weighing tells plastic from fibre poorly."""

    materials = MATERIALS
    repeatable = frozenset({"knock_on"})

    def likelihood(self, skill: str, sentence: str) -> dict[str, float]:
        for heard in MATERIALS:
            if skill == "knock_on" and sentence == f"It is probably made of {heard}.":
                return {m: KNOCK_ACCURACY if m == heard else (1 - KNOCK_ACCURACY) / 4 for m in MATERIALS}
            if skill == "weigh" and sentence == f"It weighs {WEIGHT[heard]}.":
                light = {"plastic", "fibre"}
                return {
                    m: 0.5 if heard in light and m in light else 0.98 if m == heard else 0.005
                    for m in MATERIALS
                }
        return dict.fromkeys(MATERIALS, 0.2)


COLOURS = ("red block", "blue block", "green block", "purple block")


class SimulatedTable:
    """Objects with hidden materials; knocks and weighs are drawn from the table above."""

    def __init__(
        self, materials: list[str], rng: np.random.Generator, names: tuple[str, ...] = COLOURS
    ) -> None:
        self.materials = dict(zip(names[: len(materials)], materials, strict=True))
        self.rng = rng
        self.sim_time = 0.0
        self.likelihood = TableLikelihood()

    def act(self, skill: str, object_name: str) -> ActionReport:
        self.sim_time += 1.0
        truth = self.materials[object_name]
        if skill == "pick_up":
            return ActionReport("It is in the container.", in_container=True)
        if skill == "knock_on":
            p = [self.likelihood.likelihood(skill, f"It is probably made of {m}.")[truth] for m in MATERIALS]
            return ActionReport(f"It is probably made of {MATERIALS[self.rng.choice(5, p=p)]}.")
        if skill == "weigh":
            heard = truth if truth not in ("plastic", "fibre") else self.rng.choice(["plastic", "fibre"])
            return ActionReport(f"It weighs {WEIGHT[heard]}.")
        return ActionReport("It feels hard.")


def play(
    planner: object,
    seed: int,
    objects: int = 3,
    names: tuple[str, ...] = COLOURS,
    protocol: Protocol = Protocol.EXTENDED,
) -> ChatResult:
    rng = np.random.default_rng(seed)
    target = MATERIALS[seed % 5]
    others = [m for m in MATERIALS if m != target]
    materials = [str(m) for m in rng.choice(others, size=objects - 1)]
    position = int(rng.integers(objects))
    materials.insert(position, target)
    env = SimulatedTable(materials, rng, names)
    names = tuple(env.materials)
    planner.start(EpisodeContext(seed=seed, sound_mode="distinct", protocol=protocol))
    session = ChatSession(
        PaperChat() if protocol == Protocol.PAPER else ExtendedChat(ExtendedProtocolParams()),
        env,
        instruction=f"pick up the {target} block",
        names=names,
        target=names[position],
        seed=seed,
        emit=lambda turn: None,
    )
    session.open()
    return run_chat(planner, session)


def sound_rule() -> SoundRulePlanner:
    return SoundRulePlanner(MeasuredSentences().materials_heard)


def test_sound_sentences_point_to_materials() -> None:
    extended, paper = MeasuredSentences().materials_heard, PaperSentences().materials_heard
    assert extended("It is probably made of glass.") == {"glass"}
    assert extended("It could be plastic with a 47% chance, or ceramic with a 35% chance.") == {"plastic"}
    assert extended("It sounds tinkling and brittle.") == {"glass", "ceramic"}
    assert extended("It sounds muted.") == {"fibre"}
    assert extended("There is no obvious impact sound.") == {"fibre"}
    assert extended("It feels hard.") == set()
    assert paper("It is made of metal.") == {"metal"}
    assert paper("It sounds dull mostly and also a little bit rattling.") == {"plastic"}
    assert paper("It is made of unknown material becasue there is no obvious impact sound.") == {"fibre"}
    assert paper(
        "The material cannot be certainly confirmed according to the impact sound. "
        "It could be plastic with a 47% chance, or ceramic with a 35% chance."
    ) == {"plastic"}
    assert paper("It feels hard.") == set()


def every_knock_sentence(material: str) -> tuple[set[str], set[str]]:
    """Every sentence the extended and the paper protocol say of a knock the classifier hears as
    `material` (for fibre, a silent knock), in both sound modes."""
    second, third = [m for m in MATERIALS if m not in (material, "fibre")][:2]
    heard = [
        {material: p, second: 0.6 * (1 - p), third: 0.4 * (1 - p), NO_CLEAR_IMPACT: 0.0}
        for p in (0.95, 0.7, 0.45)
    ]
    if material == "fibre":
        heard = [{"metal": 0.0, "glass": 0.0, NO_CLEAR_IMPACT: 1.0}]
    extended, paper = set(), set()
    sentences = PaperSentences()
    for probabilities in heard:
        silent = probabilities[NO_CLEAR_IMPACT] == 1.0
        extended.add(distinct_sound_sentence(probabilities))
        (first, p0), (other, p1) = ranked_classes(SoundPrediction(material, probabilities))[:2]
        name = "unknown material becasue there is no obvious impact sound" if silent else first
        for seed in range(40):
            rng = np.random.default_rng(seed)
            extended.add(indistinct_sound_sentence(None if silent else material, rng))
            for mode in SoundMode:
                words = [
                    sentences.adjectives(m)[int(rng.integers(len(sentences.adjectives(m))))]
                    for m in (first, other)
                ]
                paper.add(
                    sentences.sound_sentence(
                        mode, (name, percent(p0), words[0]), (other, percent(p1), words[1])
                    )
                )
    return extended, paper


@pytest.mark.parametrize("material", MATERIALS)
def test_each_protocol_reads_every_knock_sentence_it_says(material: str) -> None:
    extended, paper = every_knock_sentence(material)
    assert len(extended) >= 2 and len(paper) >= 2
    for sentence in extended:
        assert material in MeasuredSentences().materials_heard(sentence), sentence
    for sentence in paper:
        assert material in PaperSentences().materials_heard(sentence), sentence


def test_outcome_table_drops_uninformative_sentences_and_normalises() -> None:
    table = outcome_table(TableLikelihood(), "weigh", MATERIALS, vocabulary_sentences("weigh", "adjective"))
    assert set(table.sentences) == {f"It weighs {w}." for w in WEIGHT.values()}
    assert np.allclose(table.probability.sum(axis=0), 1.0)
    assert (
        outcome_table(TableLikelihood(), "touch", MATERIALS, vocabulary_sentences("touch", None)).sentences
        == ()
    )


def test_bayes_weighs_first_and_picks_when_confident() -> None:
    planner = BayesPlanner(TableLikelihood(), confidence=0.95)
    result = play(planner, seed=1)  # target glass: weighing identifies it
    commands = [
        parse_command(t.text, result.transcript.names).command
        for t in result.transcript.turns
        if t.speaker == "ai"
    ]
    assert commands[0].skill == "weigh"
    assert result.success and result.end_reason == "picked"
    assert planner.target_probability.max() >= 0.95
    assert "probability" in result.explanation


def test_bayes_picks_the_most_probable_object_once_every_action_is_taken() -> None:
    class NothingRepeats(TableLikelihood):
        repeatable = frozenset()

    planner = BayesPlanner(NothingRepeats())
    planner.start(EpisodeContext(seed=1, sound_mode="distinct", protocol=Protocol.EXTENDED))
    names = ("red block", "blue block")
    transcript = Transcript('"pick up the plastic block"', names)
    heard = {"knock_on": "It is probably made of fibre.", "weigh": "It weighs light."}
    transcript.observations += [
        Observation(Command(skill, name), sentence) for name in names for skill, sentence in heard.items()
    ]
    # both objects read alike (plastic and fibre weigh alike here), every informative action is taken
    line = planner.next(transcript)
    assert line.endswith("robot.pick_up(red block)") and planner.explain(transcript).endswith(
        "(nothing more to learn)."
    )


def test_bayes_refuses_likelihoods_that_tell_nothing() -> None:
    class Uniform(TableLikelihood):
        def likelihood(self, skill: str, sentence: str) -> dict[str, float]:
            return dict.fromkeys(MATERIALS, 0.2)

    with pytest.raises(ValueError, match="re-run calibrate"):
        BayesPlanner(Uniform()).start(EpisodeContext(seed=1, sound_mode="distinct"))


@pytest.mark.parametrize("objects", [2, 4])
def test_bayes_and_sound_rule_handle_two_and_four_objects(objects: int) -> None:
    bayes = [play(BayesPlanner(TableLikelihood()), seed, objects) for seed in range(20)]
    rule = [play(sound_rule(), seed, objects) for seed in range(20)]
    for result in bayes + rule:
        assert result.end_reason == "picked" and result.picked in COLOURS[:objects]
        assert len(result.transcript.names) == objects
    assert sum(r.success for r in bayes) >= 16


@pytest.mark.parametrize("objects", [2, 3, 4])
def test_bayes_breaks_ties_in_scene_order_and_says_what_it_concluded(objects: int) -> None:
    """Equally informative knocks go to the first object not yet heard; before each command the
    planner names the material it looks for (first line), then restates the gist of the last
    sentence, the most probable material of the object it observed last and whether that is the
    target, and counts the objects that may still be the target, in a few tokens."""
    for seed in range(30):
        result = play(BayesPlanner(TableLikelihood()), seed, objects)
        target = result.transcript.target_material
        lines = [t.text for t in result.transcript.turns if t.speaker == "ai"]
        commands = [parse_command(line, result.transcript.names).command for line in lines]
        assert lines[0].startswith(f"{target}? {COUNT_WORDS[objects]} > robot.")
        assert commands[0].object_name == COLOURS[0]
        for line, before in zip(lines[1:], result.transcript.observations, strict=False):
            gist, conclusion = line.split(" > ", 1)[0].split(": ")
            assert gist == evidence_gist(before.feedback) != ""
            material, verdict, count = conclusion.split(" ")
            assert material in MATERIALS and verdict in ("yes", "no", "maybe")
            assert count in COUNT_WORDS[1 : objects + 1]
            if verdict == "yes":  # sure of the object it observed last: it picks that one
                assert material == target and count == "one"
                assert line.endswith(f"> robot.pick_up({before.command.object_name})")
            if material != target:  # another material is the likeliest: not sure it is the target
                assert verdict != "yes"
            if verdict == "no" and count != "one":  # a ruled-out object, others still open: it explores
                assert "pick_up" not in line
        assert commands[-1].skill == "pick_up"


@pytest.mark.parametrize("objects", [2, 3, 4])
def test_bayes_lines_under_the_paper_protocol_leave_out_the_gist_and_the_arrow(objects: int) -> None:
    """The paper protocol's answers get 16 tokens: its notes are the conclusion alone and run into
    the command (`plastic no two robot.weigh(…)`), the extended protocol's give the same conclusion
    after the sentence's gist and before a `>`, and the lines decide alike."""
    for seed in range(30):
        paper = play(BayesPlanner(TableLikelihood()), seed, objects, protocol=Protocol.PAPER)
        extended = play(BayesPlanner(TableLikelihood()), seed, objects)
        paper_lines, extended_lines = (
            [t.text for t in episode.transcript.turns if t.speaker == "ai"] for episode in (paper, extended)
        )
        assert paper_lines[0].replace(" robot.", " > robot.", 1) == extended_lines[0]
        assert paper_lines[0].startswith(f"{paper.transcript.target_material}? {COUNT_WORDS[objects]} robot.")
        for line, gisted in zip(paper_lines[1:], extended_lines[1:], strict=True):
            assert ">" not in line
            material, verdict, count = line.split(" robot.", 1)[0].split(" ")
            assert material in MATERIALS and verdict in ("yes", "no", "maybe") and count in COUNT_WORDS
            assert gisted.endswith(f": {line.replace(' robot.', ' > robot.', 1)}")


class BothModesLikelihood(TableLikelihood):
    """TableLikelihood, and indistinct knocks that tell glass from the rest."""

    def likelihood(self, skill: str, sentence: str) -> dict[str, float]:
        if skill == "knock_on" and sentence.startswith("It sounds "):
            glassy = sentence == "It sounds tinkling."
            return {m: 0.6 if (m == "glass") == glassy else 0.1 for m in MATERIALS}
        return super().likelihood(skill, sentence)


def test_bayes_without_the_sound_mode_plans_with_the_mode_its_first_knock_named() -> None:
    """Before a knock the knock table mixes both sound modes; once a knock sentence names the mode
    (here distinct: "It is probably made of ..."), the planner plans with that mode's table only."""
    distinct = set(vocabulary_sentences("knock_on", "distinct"))
    knocked = 0
    for seed in range(10):
        planner = BayesPlanner(BothModesLikelihood(), knows_sound_mode=False)
        planner.start(EpisodeContext(seed=seed, sound_mode="distinct"))
        assert not set(planner.tables["knock_on"].sentences) <= distinct  # the mixture of both modes
        result = play(planner, seed)
        heard = [o for o in result.transcript.observations if o.command.skill == "knock_on"]
        if heard:
            knocked += 1
            assert planner.heard_sound_mode(result.transcript) == "distinct"
            assert set(planner.tables["knock_on"].sentences) <= distinct
        else:
            assert planner.heard_sound_mode(result.transcript) is None
    assert knocked > 0


def test_bayes_is_seeded() -> None:
    first = [
        [t.text for t in play(BayesPlanner(TableLikelihood()), seed).transcript.turns] for seed in (3, 3)
    ]
    assert first[0] == first[1]


LOOK_ALIKES = (
    "yellow block on the left",
    "yellow block in the middle",
    "yellow block on the right",
    "red block",
)


def test_slips_mix_up_look_alikes_and_are_never_a_name_of_the_scene() -> None:
    assert slipped_names("yellow block on the right", LOOK_ALIKES) == [
        "yellow block",
        "yellow block in the right",
        "yellow block on the middle",
    ]
    assert slipped_names("red block", LOOK_ALIKES) == [
        "red block in the middle",
        "red block on the left",
        "red block on the right",
    ]
    assert slipped_names("red block", COLOURS) == []  # distinct colours: a swapped word names another block


def test_bayes_slips_where_look_alikes_allow_and_then_says_the_command_rightly() -> None:
    """A slip is rejected by the strict rules, changes no observation, and the next line is the
    command the planner would have said without it: the episode is the slip-free one plus one
    rejected line at most."""
    slips = 0
    for seed in range(20):
        plain = play(BayesPlanner(TableLikelihood()), seed, 4, LOOK_ALIKES)
        slipping = play(BayesPlanner(TableLikelihood(), slip_rate=0.5), seed, 4, LOOK_ALIKES)
        turns = slipping.transcript.turns
        kept = []
        for index, turn in enumerate(turns):
            if turn.speaker == "system":
                slip, correction = turns[index - 1].text, turns[index + 1].text
                intended = parse_command(correction, LOOK_ALIKES).command
                said = slip.split("(", 1)[1].rstrip(")")
                assert said in slipped_names(intended.object_name, LOOK_ALIKES)
                assert slip.replace(said, intended.object_name) == correction
                kept.pop()
                slips += 1
            else:
                kept.append(turn.text)
        assert kept == [t.text for t in plain.transcript.turns]
        assert (
            slipping.success == plain.success and slipping.invalid_commands == slipping.rounds - plain.rounds
        )
    assert slips > 5
    distinct = [
        play(BayesPlanner(TableLikelihood(), slip_rate=1.0), seed).invalid_commands for seed in range(5)
    ]
    assert distinct == [0] * 5


def test_bayes_beats_sound_rule_and_spends_fewer_actions_per_success() -> None:
    bayes, rule = BayesPlanner(TableLikelihood()), sound_rule()
    seeds = range(60)
    bayes_results = [play(bayes, s) for s in seeds]
    rule_results = [play(rule, s) for s in seeds]
    bayes_success = sum(r.success for r in bayes_results)
    rule_success = sum(r.success for r in rule_results)
    assert bayes_success > rule_success
    bayes_actions = sum(sum(r.actions.values()) for r in bayes_results)
    rule_actions = sum(sum(r.actions.values()) for r in rule_results)
    assert bayes_actions / bayes_success < rule_actions / rule_success
    assert all(r.invalid_commands == 0 for r in bayes_results + rule_results)


def test_sound_rule_knocks_until_the_target_sounds_right() -> None:
    result = play(sound_rule(), seed=11)
    skills = [t.text.split(".")[1].split("(")[0] for t in result.transcript.turns if t.speaker == "ai"]
    assert skills[-1] == "pick_up" and set(skills[:-1]) == {"knock_on"} and len(skills) <= 4
    knocked = [t.text for t in result.transcript.turns if t.speaker == "ai"][:-1]
    assert len(set(knocked)) == len(knocked)  # never the same object twice


def test_random_planner_explores_at_most_its_budget_and_varies_with_seed() -> None:
    planner = RandomPlanner(max_actions=2)
    results = [play(planner, seed) for seed in range(30)]
    assert all(r.end_reason == "picked" and sum(r.actions.values()) <= 3 for r in results)
    assert len({r.picked for r in results}) > 1
    assert 0 < sum(r.success for r in results) < 30

"""The `paper` protocol against the authors' code (xf-zhao/Matcha-agent @ 4b198ba5), rule by rule.

Every expectation here is written out by hand from the reference files (managers.py, main.py,
knocking.py, sound_module.py), not computed by the code under test; docs/protocols.md lists which
test pins which rule.
"""

from __future__ import annotations

import hashlib
from importlib import resources

import numpy as np
import pytest

from pipeline.agent.transcript import Transcript
from pipeline.perception.sentences import DescriptionContext
from pipeline.perception.sound import ImpactClip
from pipeline.protocols.paper import PaperChat, PaperCommands, PaperSentences
from pipeline.types import (
    FailureKind,
    GroundTruth,
    PaperSoundWords,
    SceneObject,
    Skill,
    SkillResult,
    SoundMode,
    TouchReadings,
    WeighReadings,
)
from training.prediction import NO_CLEAR_IMPACT, SoundPrediction

NAMES = ("red block", "green block on the left", "green block on the right")
# sha256 of prompts.txt at the reference commit
OFFICIAL_PROMPT_SHA256 = "84b8a973c09dd6300544c3e19560a9f40ed233bb9e41fe28aeb80b7d68b9f4b0"

# knocking.py MATERIALS: (touch phrases, weight phrases) per material
TOUCH = {
    "metal": {"hard and cold", "rigid, cold, and smooth"},
    "glass": {"hard", "hard and smooth", "cold and smooth"},
    "ceramic": {"hard", "tough"},
    "plastic": {"hard", "soft"},
    "fibre": {"soft", "flexible"},
}
WEIGHT = {
    "metal": {"heavy", "300g"},
    "glass": {"a little bit heavy", "150g"},
    "ceramic": {"100g", "average weight", "not too light nor not too heavy"},
    "plastic": {"light", "30g"},
    "fibre": {"lightweight", "underweight", "10g"},
}
# sound_module.py ADJECTIVES
ADJECTIVES = {
    "metal": {"resonant and echoing", "metallic", "ringing"},
    "glass": {"tinkling"},
    "ceramic": {"clinking and rattling", "rattling"},
    "plastic": {"dull", "muffled"},
    "fibre": {"muted", "silent"},
}


def test_official_prompt_is_prompts_txt_verbatim() -> None:
    data = resources.files("pipeline.agent").joinpath("prompts", "official.txt").read_bytes()
    assert hashlib.sha256(data).hexdigest() == OFFICIAL_PROMPT_SHA256
    text = data.decode("utf-8")
    assert text.startswith("The followings are conversations with an AI") and text.endswith("done()\n")
    assert text.count('Human: "pick up the') == 5


def resolve(commands: PaperCommands, line: str, invalid_so_far: int = 0):
    return commands.resolve(line, NAMES, invalid_so_far)


@pytest.mark.parametrize(
    ("line", "skill", "target"),
    [
        ("AI: > robot.knock_on(red block)", "knock_on", "red block"),  # the first line carries AI: itself
        (" > robot.touch(green block on the left)", "touch", "green block on the left"),
        ("> robot.Weigh(red block)", "weigh", "red block"),  # the skill is lower-cased
        ("> robot.pickup(red block)", "pick_up", "red block"),  # aliases
        ("> robot.pick up(red block)", "pick_up", "red block"),
        ("> robot.knock on(red block)", "knock_on", "red block"),
        ("> robot.knockon(red block)", "knock_on", "red block"),
        (r"> robot.knock\_on(red block)", "knock_on", "red block"),
        ("> robot.touch_on(red block)", "touch", "red block"),
        ("> robot.weigh up(red block)", "weigh", "red block"),
        ("> robot.smell(red block)", "knock_on", "red block"),  # any other skill is a knock ...
        ("> robot.touch (red block)", "knock_on", "red block"),  # ... "touch " included
        ("> robot.ask_human(red block)", "knock_on", "red block"),  # crashes the code: our deviation
        ("> robot.knock_on[red block]", "knock_on", "red block"),  # brackets read as parentheses
        ("> robot.weigh(red block) because it is red", "weigh", "red block"),
        ("> robot.weigh(red block) robot.touch(green block on the right)", "weigh", "red block"),
    ],
)
def test_command_lines_are_read_as_managers_py_reads_them(line: str, skill: str, target: str) -> None:
    resolution = resolve(PaperCommands(seed=1), line)
    assert resolution.command is not None and not resolution.invalid and resolution.note is None
    assert (resolution.command.skill, resolution.command.object_name) == (skill, target)


@pytest.mark.parametrize(
    "line", ["I will knock first.", ">robot.knock_on(red block)", "", "robot.touch(red block)"]
)
def test_a_line_without_space_robot_dot_gets_no_reply_and_is_not_counted(line: str) -> None:
    # managers.py 163-164: the description is "" (explain()'s "go on." is the discarded explanation)
    resolution = resolve(PaperCommands(seed=1), line, invalid_so_far=5)  # not forced either
    assert resolution.command is None and not resolution.invalid and resolution.reply is None
    assert not resolution.command_line


@pytest.mark.parametrize(
    "line",
    [
        "> robot.knock_on(Red Block)",  # names match exactly: case ...
        "> robot.knock_on( red block)",  # ... and spaces
        '> robot.knock_on("red block")',
        "> robot.knock_on(blue block)",
        "> robot.knock_on",  # no "(": the code raises IndexError; our deviation: an invalid target
        "> robot.knock_on(red block",  # no ")": the code's target is "red block\n", no name
        "> robot.knock_on[red block",
    ],
)
def test_an_unknown_target_is_a_random_object_counted_invalid(line: str) -> None:
    resolution = resolve(PaperCommands(seed=2), line)
    command = resolution.command
    assert command is not None and resolution.invalid and not resolution.forced
    assert command.skill == "knock_on" and command.object_name in NAMES
    assert resolution.note == f"Invalid target. Randomly knock on the {command.object_name} instead."
    assert resolution.command_line


def test_the_substitute_is_seeded_per_episode() -> None:
    def substitutes(seed: int) -> list[str]:
        commands = PaperCommands(seed)
        return [resolve(commands, "> robot.weigh(x)").command.object_name for _ in range(8)]

    assert substitutes(4) == substitutes(4)
    assert len({tuple(substitutes(seed)) for seed in range(6)}) > 1


def test_after_five_invalid_targets_the_next_command_line_is_a_forced_pick_of_the_object_it_names() -> None:
    commands = PaperCommands(seed=3)
    fifth = resolve(commands, "> robot.weigh(x)", invalid_so_far=4)
    assert fifth.invalid and not fifth.forced and fifth.command.skill == "weigh"  # the 5th still runs
    forced = resolve(commands, "> robot.touch(green block on the right)", invalid_so_far=5)
    assert forced.forced and not forced.invalid
    assert (forced.command.skill, forced.command.object_name) == ("pick_up", "green block on the right")
    assert forced.note == "Too many invalid actions. Randomly pick up the green block on the right instead."
    random_pick = resolve(commands, "> robot.touch(x)", invalid_so_far=5)
    assert random_pick.forced and random_pick.command.skill == "pick_up" and not random_pick.invalid
    assert (
        random_pick.note
        == f"Too many invalid actions. Randomly pick up the {random_pick.command.object_name} instead."
    )


def transcript_with(*turns: tuple[int, str, str]) -> Transcript:
    transcript = Transcript("pick up the glass block", NAMES)
    for round_, speaker, text in turns:
        transcript.add(round_, speaker, text, 0.0)
    return transcript


def test_the_prompt_is_prompts_txt_a_newline_and_the_episode_as_the_code_concatenates_it() -> None:
    chat = PaperChat()
    scene = chat.scene_text("pick up the glass block", NAMES)
    transcript = transcript_with(
        (0, "human", scene),
        (1, "ai", "AI: > robot.knock_on(red block)"),
        (1, "feedback", "It is made of metal."),
        (2, "ai", " thinking"),
        (3, "ai", " > robot.pick_up(green block on the left)"),
        (3, "feedback", "Explain why."),
    )
    expected = (
        "PROMPTS\n"
        'Human: "pick up the glass block" in the scene that contains '
        "[red block, green block on the left, green block on the right].\n"
        "AI: > robot.knock_on(red block)\n"
        "Human: It is made of metal.\nAI:"
        " thinking\n"
        " > robot.pick_up(green block on the left)\n"
        "Human: Explain why.\nAI:"
    )
    assert chat.completion_prompt("PROMPTS\n", transcript) == "PROMPTS\n\n" + expected[len("PROMPTS\n") :]


def test_answers_get_16_tokens_until_explain_is_in_the_episode_then_128_at_temperature_0() -> None:
    chat = PaperChat()
    scene = (0, "human", chat.scene_text("pick up the glass block", NAMES))
    assert chat.decoding(transcript_with(scene), explaining=False).max_tokens == 16
    assert chat.decoding(transcript_with(scene), explaining=True).max_tokens == 16  # only the text decides
    mentioned = transcript_with(scene, (1, "ai", "I will EXPLAIN later"))
    assert chat.decoding(mentioned, explaining=False).max_tokens == 128
    picked = transcript_with(scene, (1, "ai", "> robot.pick_up(red block)"), (1, "feedback", "Explain why."))
    decoding = chat.decoding(picked, explaining=True)
    assert (decoding.max_tokens, decoding.temperature) == (128, 0.0)
    assert chat.limits.max_rounds == 15 and chat.closing_question("red block") is None


def test_the_command_is_the_first_line_of_the_completion_unstripped() -> None:
    chat = PaperChat()
    assert chat.answer_line(" > robot.touch(red block)\nHuman: It feels hard.") == " > robot.touch(red block)"
    assert chat.answer_line("\n> robot.touch(red block)") == ""  # a leading newline: an empty line


def scene_object(material: str, object_id: str = "obj0", mass_kg: float = 0.1) -> SceneObject:
    truth = GroundTruth(material, mass_kg, material == "fibre", 1e4, 0.5, 1000.0)
    return SceneObject(object_id, "red block", "red", "block", (0.4, 0.0, 0.02), truth)


def prediction(**probabilities: float) -> SoundPrediction:
    by_class = {"metal": 0.0, "glass": 0.0, "ceramic": 0.0, "plastic": 0.0, NO_CLEAR_IMPACT: 0.0}
    by_class.update({name.replace("_", " "): p for name, p in probabilities.items()})
    return SoundPrediction(max(by_class, key=by_class.get), by_class)


RECORDED = ImpactClip(np.zeros(16000, np.float32), 16000, "glass/Clip_1", 1.0)
UNRECORDED = ImpactClip(np.zeros(16000, np.float32), 16000, None, 1.0)


def sound(
    probabilities: SoundPrediction, mode: SoundMode, clip: ImpactClip = RECORDED, seed: int = 0, words=None
):
    sentences = PaperSentences(words or PaperSoundWords.OFFICIAL)
    context = DescriptionContext(seed, mode, "table1")
    return sentences.sound(scene_object("glass"), clip, probabilities, context, np.random.default_rng(seed))


@pytest.mark.parametrize(
    ("probabilities", "sentence"),
    [
        (prediction(glass=0.8601, ceramic=0.1399), "It is made of glass."),
        (prediction(glass=0.8599, ceramic=0.1401), "It is probably made of glass."),  # int(85.99) = 85
        (prediction(glass=0.5101, ceramic=0.4899), "It is probably made of glass."),  # int(51.01) = 51
        (
            prediction(glass=0.5001, ceramic=0.2999, metal=0.2),  # int(50.01) = 50: not above 50
            "The material cannot be certainly confirmed according to the impact sound. "
            "It could be glass with a 50% chance, or ceramic with a 29% chance.",
        ),
        (
            prediction(no_clear_impact=1.0),  # our "no clear impact" is the code's fibre class
            "It is made of unknown material becasue there is no obvious impact sound.",
        ),
    ],
)
def test_distinct_knock_sentences_truncate_to_whole_percent(probabilities, sentence: str) -> None:
    assert sound(probabilities, SoundMode.DISTINCT) == sentence


def test_an_object_without_recordings_is_fibre_for_certain() -> None:
    assert sound(prediction(glass=0.9), SoundMode.DISTINCT, UNRECORDED) == "It is made of fibre."
    said = {sound(prediction(glass=0.9), SoundMode.INDISTINCT, UNRECORDED, seed) for seed in range(20)}
    assert said == {"It sounds muted.", "It sounds silent."}


def test_indistinct_knocks_use_sound_module_adjectives() -> None:
    one = {sound(prediction(ceramic=0.51, glass=0.49), SoundMode.INDISTINCT, seed=s) for s in range(20)}
    assert one == {f"It sounds {word}." for word in ADJECTIVES["ceramic"]}
    mixed = {
        sound(prediction(ceramic=0.5, glass=0.4, metal=0.1), SoundMode.INDISTINCT, seed=s) for s in range(20)
    }
    assert mixed == {
        f"It sounds {word} mostly and also a little bit tinkling." for word in ADJECTIVES["ceramic"]
    }
    for material, words in ADJECTIVES.items():
        assert set(PaperSentences().adjectives(material)) == words


def test_table1_sound_words_are_an_option_where_glass_and_ceramic_share_a_word() -> None:
    table1 = PaperSentences(PaperSoundWords.TABLE1)
    assert "tinkling and brittle" in table1.adjectives(
        "glass"
    ) and "tinkling and brittle" in table1.adjectives("ceramic")
    assert table1.materials_heard("It sounds tinkling and brittle.") == {"glass", "ceramic"}
    assert PaperSentences().materials_heard("It sounds tinkling.") == {"glass"}


def result(skill: Skill, readings=None, failure: FailureKind | None = None) -> SkillResult:
    from pipeline.types import Trajectory

    empty = Trajectory(
        np.zeros(0),
        [],
        np.zeros((0, 0)),
        np.zeros((0, 0)),
        np.zeros((0, 0)),
        np.zeros((0, 7)),
        [],
        np.zeros((0, 0, 7)),
        np.zeros((0, 6)),
        np.zeros((0, 0)),
    )
    return SkillResult(skill, "obj0", failure, None if failure else "x", readings, empty, in_container=False)


def test_touch_and_weight_phrases_come_from_the_true_material_once_per_object_and_episode() -> None:
    sentences = PaperSentences()
    # readings of a heavy, stiff, cold object: they do not decide the phrase, the true material does
    touch = TouchReadings(1.0, 0.01, 1e6, 9.0, 0.3)
    weigh = WeighReadings(300.0, 0.1)
    for material in TOUCH:
        said_touch, said_weight = set(), set()
        for seed in range(30):
            obj = scene_object(material, mass_kg=0.01 + seed * 1e-4)
            context = DescriptionContext(seed, SoundMode.DISTINCT, "table1")
            rng = np.random.default_rng(seed)
            first = sentences.touch(obj, touch, None, context, rng)
            assert sentences.touch(obj, touch, None, context, np.random.default_rng(seed + 1)) == first
            said_touch.add(first)
            said_weight.add(sentences.weight(obj, weigh, None, context, rng))
        assert said_touch == {f"It feels {p}." for p in TOUCH[material]}
        assert said_weight == {f"It weighs {p}." for p in WEIGHT[material]}


def test_failed_motions_and_picks_are_answered_as_the_code_answers() -> None:
    sentences = PaperSentences()
    assert sentences.failure(result(Skill.KNOCK_ON, failure=FailureKind.NO_CONTACT)) == (
        "The robot is currently not able to knock on the targeted object."
    )
    assert sentences.failure(result(Skill.TOUCH, failure=FailureKind.NOT_PRESSED)) == "Cannot touch it."
    assert sentences.failure(result(Skill.WEIGH, failure=FailureKind.SLIPPED)) == "Not able to weigh it now."
    assert sentences.pick(result(Skill.PICK_UP, failure=FailureKind.DROPPED)) == "Explain why."
    assert sentences.pick(result(Skill.PICK_UP)) == "Explain why."


def test_exact_likelihoods_are_the_uniform_draw_of_each_materials_list() -> None:
    tables = PaperSentences().exact_tables()
    touch = tables["touch"]["touch"]
    assert touch["It feels hard."] == pytest.approx({"glass": 1 / 3, "ceramic": 1 / 2, "plastic": 1 / 2})
    weigh = tables["weigh"]["table1"]
    assert weigh["It weighs 100g."] == pytest.approx({"ceramic": 1 / 3})
    for table in (touch, weigh):
        for material in TOUCH:
            assert sum(row.get(material, 0.0) for row in table.values()) == pytest.approx(1.0)


def test_each_setting_runs_the_papers_50_episodes_not_main_pys_30(repo_root) -> None:
    """main.py runs --episodes 30 (seeds episode, and episode + 1000 for indistinct); the paper says 50
    scenarios per setting, and we run 50, seeds first_seed.. in both sound modes (docs/protocols.md)."""
    from eval.paper import PAPER_EPISODES_PER_SETTING
    from pipeline.params import load_params

    generate = load_params(repo_root / "params.yaml").generate
    assert generate.episodes == PAPER_EPISODES_PER_SETTING == 50
    assert (generate.first_seed, set(generate.sound_modes)) == (
        1000,
        {SoundMode.DISTINCT, SoundMode.INDISTINCT},
    )

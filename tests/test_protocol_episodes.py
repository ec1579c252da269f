"""Whole paper-protocol episodes (MuJoCo world, real perception, the `replay` agent) against the
transcript the authors' code (xf-zhao/Matcha-agent @ 4b198ba5, managers.py and main.py) would
produce for the same agent lines, written out here by hand.

What our world, classifier and seeds choose (the sound sentence, the phrase drawn from a
material's list, a random substitute) is matched against every value the code could print there.
"""

from __future__ import annotations

import re
import zlib
from pathlib import Path

import pytest
from helpers_episodes import runtime
from test_protocol_paper import TOUCH, WEIGHT

from pipeline.agent.observers import EpisodeEvents
from pipeline.agent.prompt import PromptTemplate
from pipeline.episodes.episode import run_episode
from pipeline.episodes.spec import EpisodeSpec
from pipeline.perception.haptics import touch_material
from pipeline.perception.scene import observe_scene
from pipeline.perception.weight import weight_band
from pipeline.types import EndReason, Protocol, Skill, SoundMode

pytestmark = pytest.mark.usefixtures("episode_models")  # real episodes need trained models

SEED = 1003
MATERIAL = r"(?:metal|glass|ceramic|plastic|fibre|unknown material becasue there is no obvious impact sound)"
DISTINCT = (
    rf"(?:It is made of {MATERIAL}\.|It is probably made of {MATERIAL}\.|The material cannot be certainly"
    rf" confirmed according to the impact sound\. It could be {MATERIAL} with a \d+% chance, or {MATERIAL}"
    r" with a \d+% chance\.)"
)


def one_of(phrases: set[str]) -> str:
    return "(?:" + "|".join(re.escape(p) for p in sorted(phrases)) + ")"


def play(tmp_path: Path, lines: list[str], sound_mode: SoundMode = SoundMode.DISTINCT):
    script = tmp_path / f"lines-{zlib.crc32(repr(lines).encode())}.txt"  # agents are kept per spec
    script.write_text("\n".join(lines) + "\n", encoding="utf-8")
    log = EpisodeEvents()
    outcome = run_episode(EpisodeSpec(f"replay:{script}", sound_mode, SEED, Protocol.PAPER), runtime(), log)
    calls = [arguments[0] for name, arguments in log.events if name == "on_llm_call"]
    skills = [arguments for name, arguments in log.events if name == "on_skill"]
    return outcome, calls, skills


def scene_of(seed: int = SEED):
    scene, _ = observe_scene(runtime().world, seed)
    return scene


def test_invalid_targets_a_forced_pick_and_the_explanation_are_the_codes_transcript(tmp_path: Path) -> None:
    scene = scene_of()
    names = scene.names
    lines = [
        "Let me think.",
        f"AI: > robot.knock on({names[0]})",
        f" > robot.touch_on({names[1]})",
        *[" > robot.weigh(nothing)"] * 5,
        f" > robot.touch({names[2]})",
        " Because I was told to.",
    ]
    outcome, calls, skills = play(tmp_path, lines)
    assert outcome.complete and outcome.end_reason is EndReason.FORCED_PICK
    assert (outcome.rounds, outcome.invalid_commands, outcome.picked) == (9, 5, names[2])
    assert outcome.command_lines == 8  # every line but the first, each substitute counted once
    assert outcome.success == (names[2] == scene.by_id(scene.target_id).name)
    material = {obj.name: obj.truth.material for obj in scene.objects}
    expected = (
        'Human: "{instruction}" in the scene that contains [{objects}].\n'
        "Let me think.\n"  # no reply: the model's next line follows
        "AI: > robot.knock on({n0})\nHuman: {distinct}\nAI:"
        " > robot.touch_on({n1})\nHuman: It feels {touch}.\nAI:"
        + (
            " > robot.weigh(nothing)\n"
            "Human: Invalid target. Randomly weigh the {any} instead. It weighs {weight}.\nAI:"
        )
        * 5
        + " > robot.touch({n2})\n"
        "Human: Too many invalid actions. Randomly pick up the {n2} instead. Explain why.\nAI:"
    )
    pattern = (
        re.escape(expected)
        .replace(re.escape("{instruction}"), re.escape(scene.instruction))
        .replace(re.escape("{objects}"), re.escape(", ".join(names)))
        .replace(re.escape("{n0}"), re.escape(names[0]))
        .replace(re.escape("{n1}"), re.escape(names[1]))
        .replace(re.escape("{n2}"), re.escape(names[2]))
        .replace(re.escape("{distinct}"), DISTINCT)
        .replace(re.escape("{touch}"), one_of(TOUCH[material[names[1]]]))
        .replace(re.escape("{any}"), one_of(set(names)))
        .replace(re.escape("{weight}"), one_of(set().union(*WEIGHT.values())))
    )
    official = PromptTemplate.load("official").text
    assert len(calls) == 10  # nine lines and the explanation
    explanation_prompt = calls[-1].prompt
    assert explanation_prompt.startswith(official + "\n")
    assert re.fullmatch(pattern, explanation_prompt[len(official) + 1 :]), explanation_prompt[len(official) :]
    # every substitute object is weighed with the one phrase of its own material
    substitutes = re.findall(r"Randomly weigh the (.+?) instead\. It weighs (.+?)\.\n", explanation_prompt)
    assert len(substitutes) == 5 and {name for name, _ in substitutes} <= set(names)
    for name, phrase in substitutes:
        assert phrase in WEIGHT[material[name]]
        assert {p for n, p in substitutes if n == name} == {phrase}  # once per object and episode
    assert [call.parameters["max_tokens"] for call in calls] == [16] * 9 + [128]
    assert {call.parameters["temperature"] for call in calls} == {0.0}
    assert [result.skill for result, _ in skills] == [
        Skill.KNOCK_ON,
        Skill.TOUCH,
        *[Skill.WEIGH] * 5,
        Skill.PICK_UP,
    ]


def test_at_the_round_limit_the_agent_gets_one_more_line_and_explain_raises_the_token_limit(
    tmp_path: Path,
) -> None:
    lines = ["hmm", "I will explain later.", *["hmm"] * 13, "the end"]
    outcome, calls, skills = play(tmp_path, lines)
    assert outcome.end_reason is EndReason.MAX_ROUNDS and outcome.rounds == 15 and not skills
    assert outcome.invalid_commands == 0 and outcome.explanation == "the end" and outcome.picked is None
    assert calls[-1].prompt.endswith("later.\n" + "hmm\n" * 13) and "Explain why" not in calls[-1].prompt
    assert "Human: go on." not in calls[-1].prompt and outcome.command_lines == 0
    # "explain" in the agent's own second line: 128 tokens from the third call on
    assert [call.parameters["max_tokens"] for call in calls] == [16, 16] + [128] * 14
    quiet, calls, _ = play(tmp_path, ["hmm"] * 15 + ["the end"], SoundMode.INDISTINCT)
    assert quiet.end_reason is EndReason.MAX_ROUNDS and {c.parameters["max_tokens"] for c in calls} == {16}


def test_one_clip_per_object_every_knock(tmp_path: Path) -> None:
    scene = scene_of()
    recorded = next(obj for obj in scene.objects if obj.truth.material != "fibre")
    lines = [f"> robot.knock_on({recorded.name})"] * 3 + ["> robot.pick_up(x)", "done"]
    outcome, _, skills = play(tmp_path, lines, SoundMode.INDISTINCT)
    knocks = [feedback for result, feedback in skills if result.skill is Skill.KNOCK_ON]
    assert len({feedback.evidence["clip_id"] for feedback in knocks}) == 1
    assert knocks[0].evidence["clip_pool"] == "evaluation"
    # one of the release's 15 test clips, as knocking.py reads Sound/resources/<material>/test/
    assert len({(feedback.recording.path, feedback.recording.sha256) for feedback in knocks}) == 1
    assert knocks[0].recording.source == "audio.test_source"
    assert knocks[0].recording.path.startswith(f"{recorded.truth.material}/")
    assert all(re.fullmatch(r"It sounds .+\.", feedback.text) for feedback in knocks)
    assert outcome.picked in scene.names and outcome.invalid_commands == 1  # "x" is no object


def test_paper_words_are_the_true_materials_whatever_the_readings_indicate() -> None:
    """The paper protocol names the true material, as the code does. The weighed mass always falls in
    the true material's band; a touch's readings can point to another material (the touch densities
    are fitted: the test suite's small calibration reads one glass object of seed 2003 as metal;
    test_perception_perceiver.py pins the words for readings of another material)."""
    world, perceivers = runtime().world, runtime()
    calibration = perceivers.models.calibration
    paper = perceivers.protocol(Protocol.PAPER)
    for seed in range(2000, 2010):
        scene = scene_of(seed)
        perceiver = perceivers.perceiver(paper, SoundMode.DISTINCT, seed)
        for obj in scene.objects:
            touch, weigh = (
                world.execute(Skill.TOUCH, obj.object_id),
                world.execute(Skill.WEIGH, obj.object_id),
            )
            assert weight_band(weigh.readings.mass_g, calibration.weight_bands) == obj.truth.material
            felt = perceiver.describe(obj, touch)
            assert felt.text.removeprefix("It feels ").removesuffix(".") in TOUCH[obj.truth.material]
            indicated = touch_material(touch.readings, calibration.touch_density)
            assert felt.evidence["indicated_material"] == indicated  # recorded beside the words

"""The chat loop, prompt rendering and replay agent, with a fake environment (unit tests of the loop)."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from pipeline.agent.backends.replay import ReplayBackend
from pipeline.agent.base import EpisodeContext
from pipeline.agent.commands import PaperCommands, StrictCommands, command_reader
from pipeline.agent.llm_agent import LLMAgent
from pipeline.agent.loop import ActionReport, ChatLimits, run_chat
from pipeline.agent.prompt import PromptTemplate
from pipeline.agent.transcript import Transcript, instructed_material
from pipeline.types import LLMCall, Protocol, Turn

NAMES = ("yellow block", "blue block", "green block")
FEEDBACK = {"weigh": "It weighs light.", "knock_on": "It sounds tinkling.", "touch": "It feels hard."}


class FakeEnvironment:
    """Answers every command with a fixed sentence and advances a clock."""

    def __init__(self) -> None:
        self.sim_time = 0.0
        self.executed: list[tuple[str, str]] = []

    def act(self, skill: str, object_name: str) -> ActionReport:
        self.executed.append((skill, object_name))
        self.sim_time += 1.5
        if skill == "pick_up":
            return ActionReport("It is in the container.", in_container=True)
        return ActionReport(FEEDBACK[skill])


def replay_agent(tmp_path: Path, lines: list[str]) -> tuple[LLMAgent, list[LLMCall]]:
    path = tmp_path / "agent.txt"
    path.write_text("\n".join(lines) + "\n")
    agent = LLMAgent("replay", ReplayBackend(path), PromptTemplate.load())
    calls: list[LLMCall] = []
    agent.start(EpisodeContext(seed=7, sound_mode="distinct", on_llm_call=calls.append))
    return agent, calls


def play(agent: LLMAgent, env: FakeEnvironment, limits: ChatLimits | None = None, commands=None) -> tuple:
    turns: list[Turn] = []
    result = run_chat(
        agent,
        env,
        instruction="pick up the glass block",
        names=NAMES,
        target="blue block",
        limits=limits or ChatLimits(max_rounds=15, max_invalid=5),
        emit=turns.append,
        commands=commands,
    )
    return result, turns


def test_paper_example_episode_succeeds_and_asks_for_an_explanation(tmp_path: Path) -> None:
    agent, calls = replay_agent(
        tmp_path,
        [
            "> robot.weigh(yellow block)",
            " > robot.knock_on(blue block)",
            "> robot.pick_up(blue block)",
            "Because it sounded tinkling like glass.",
        ],
    )
    env = FakeEnvironment()
    result, turns = play(agent, env)
    assert result.success and result.end_reason == "picked" and result.picked == "blue block"
    assert result.rounds == 3 and result.invalid_commands == 0
    assert result.actions == {"knock_on": 1, "touch": 0, "weigh": 1, "pick_up": 1}
    assert env.executed == [("weigh", "yellow block"), ("knock_on", "blue block"), ("pick_up", "blue block")]
    assert [t.speaker for t in turns] == [
        "human",
        "ai",
        "feedback",
        "ai",
        "feedback",
        "ai",
        "feedback",
        "human",
        "explanation",
    ]
    assert (
        turns[0].text
        == '"pick up the glass block" in the scene contains [yellow block, blue block, green block]'
    )
    assert result.explanation == "Because it sounded tinkling like glass."
    assert [t.sim_time for t in turns] == sorted(t.sim_time for t in turns)
    assert len(calls) == 4  # three commands and the explanation
    assert calls[1].prompt.endswith(
        'Human: "pick up the glass block" in the scene contains [yellow block, blue block, green block]\n'
        "AI: > robot.weigh(yellow block)\nFeedback: It weighs light.\nAI:"
    )


def test_wrong_pick_is_a_failure(tmp_path: Path) -> None:
    agent, _ = replay_agent(tmp_path, ["> robot.pick_up(green block)", "guess"])
    result, _ = play(agent, FakeEnvironment())
    assert not result.success and result.picked == "green block" and result.end_reason == "picked"


def test_invalid_commands_are_explained_counted_and_end_the_episode(tmp_path: Path) -> None:
    lines = [
        "> robot.knock_on(metal block)",
        "> robot.weigh(yellow block, blue block)",
        "",
        "hello",
        "> robot.lift(blue block)",
        "never read",
        "explanation",
    ]
    agent, _ = replay_agent(tmp_path, lines)
    env = FakeEnvironment()
    result, turns = play(agent, env, ChatLimits(max_rounds=15, max_invalid=5))
    assert result.end_reason == "max_invalid" and not result.success
    assert result.invalid_commands == 5 and result.rounds == 5 and env.executed == []
    messages = [t.text for t in turns if t.speaker == "system"]
    assert "'metal block' is not an object in the scene" in messages[0]
    assert "names 2 objects" in messages[1]
    assert result.explanation == "never read"  # the 6th line answers the explanation question
    assert "did not pick up" in [t.text for t in turns if t.speaker == "human"][-1]


INVALID_LINES = [
    "> robot.knock_on(metal block)",  # unknown object
    "> robot.weigh(yellow block, blue block)",  # two objects
    "> robot.lift(blue block)",  # unknown skill, known object
    "hello",  # no command at all
    "> robot.touch()",  # no object: the 5th invalid line forces a pick
    "explanation",
]


def test_paper_protocol_replaces_invalid_commands_and_forces_a_pick(tmp_path: Path) -> None:
    agent, _ = replay_agent(tmp_path, INVALID_LINES)
    env = FakeEnvironment()
    commands = command_reader(Protocol.PAPER, seed=11, max_invalid=5)
    result, turns = play(agent, env, commands=commands)
    assert isinstance(commands, PaperCommands)
    assert result.invalid_commands == 5 and result.rounds == 5
    assert result.end_reason == "forced_pick" and result.picked is not None
    skills = [skill for skill, _ in env.executed]
    # unknown object → random object (same skill); unknown skill → knock_on; forced pick_up last
    assert skills == ["knock_on", "weigh", "knock_on", "knock_on", "pick_up"]
    assert env.executed[2] == ("knock_on", "blue block")  # the object was valid: kept
    assert all(name in NAMES for _, name in env.executed)
    feedback = [t.text for t in turns if t.speaker == "feedback"]
    knocked = env.executed[0][1]
    assert feedback[0] == f"Invalid target. Randomly knock on the {knocked} instead. It sounds tinkling."
    assert feedback[1].startswith("Invalid target. Randomly weigh the ") and feedback[1].endswith("light.")
    assert feedback[2] == "It sounds tinkling."  # lift → knock_on without a note: the target was valid
    assert feedback[4].startswith(
        f"Too many invalid commands. Randomly pick up the {env.executed[4][1]} instead."
    )
    assert not [t for t in turns if t.speaker == "system"]  # nothing is rejected
    assert result.success == (env.executed[4][1] == "blue block")


def test_paper_substitutions_are_seeded(tmp_path: Path) -> None:
    def executed(seed: int) -> list[tuple[str, str]]:
        agent, _ = replay_agent(tmp_path, INVALID_LINES)
        env = FakeEnvironment()
        play(agent, env, commands=command_reader(Protocol.PAPER, seed=seed, max_invalid=5))
        return env.executed

    assert executed(3) == executed(3)
    assert len({tuple(executed(seed)) for seed in range(8)}) > 1


def test_extended_protocol_rejects_strictly() -> None:
    assert isinstance(command_reader(Protocol.EXTENDED, seed=1, max_invalid=5), StrictCommands)
    resolution = StrictCommands().resolve("> robot.knock_on(metal block)", NAMES, 0)
    assert resolution.command is None and resolution.invalid and "not an object" in str(resolution.message)


PAPER_PREAMBLE = """The followings are conversations with an AI to complete tasks that require active information gathering from multimodalities. Otherwise, the materials of objects are unknown, and it will be ambiguous for an AI to choose the right object.
AI has the following skills to help complete a task:
1. "robot.knock_on()": to knock on any object and hear the sound to determine the material it consists of. Most of the materials can be determined by this skill.
2. "robot.touch()": to touch with haptics sensors. It is useful for some of the materials.
3. "robot.weigh()": to weigh objects if the knocking method is not proper.
4. "robot.pick_up()": to pick up the targeted object. After this skill is performed, the episode will terminate with the result.
Note that the tasks are always set to be accomplishable, and the selected skill should start with a ">" symbol."""  # noqa: E501

PAPER_EXEMPLAR = """Human: "pick up the glass block" in the scene contains [yellow block, blue block, green block]
AI: > robot.weigh(yellow block)
Feedback: It weighs light.
AI: > robot.weigh(blue block)
Feedback: It weighs a little bit heavy.
AI: > robot.knock_on(blue block)
Feedback: It sounds tinkling.
AI: > robot.pick_up(blue block)
done()"""  # noqa: E501


def test_paper_prompt_has_the_papers_preamble_and_exemplar_verbatim_and_four_more() -> None:
    template = PromptTemplate.load("paper_5shot")
    assert template.text.startswith(PAPER_PREAMBLE + "\n\n" + PAPER_EXEMPLAR + "\n")
    scenes = [line for line in template.text.splitlines() if line.startswith("Human:")]
    assert len(scenes) == 5
    sizes = {line.count(",") + 1 for line in scenes}
    assert {2, 3, 4} <= sizes  # scenes of 2, 3 and 4 objects, as the paper's code has
    for line in template.text.splitlines():
        if line.startswith("AI:"):
            assert line.startswith("AI: > robot.") and line.endswith(")")
    # every example command is executable in its own scene
    from pipeline.agent.grammar import parse_command

    names: list[str] = []
    for line in template.text.splitlines():
        if line.startswith("Human:"):
            names = line.split("[", 1)[1].rstrip("]").split(", ")
        elif line.startswith("AI:"):
            assert parse_command(line[len("AI:") :], names).valid, line


def test_round_limit_ends_the_episode(tmp_path: Path) -> None:
    agent, _ = replay_agent(tmp_path, ["> robot.touch(yellow block)"] * 3 + ["I ran out of time."])
    result, _ = play(agent, FakeEnvironment(), ChatLimits(max_rounds=3, max_invalid=5))
    assert result.end_reason == "max_rounds" and result.rounds == 3 and result.actions["touch"] == 3
    assert result.explanation == "I ran out of time."


def test_replay_running_out_of_lines_is_an_error_naming_the_file(tmp_path: Path) -> None:
    agent, _ = replay_agent(tmp_path, ["> robot.touch(yellow block)"])
    with pytest.raises(RuntimeError, match=r"agent\.txt has 1 line"):
        play(agent, FakeEnvironment())


def test_replay_rewinds_each_episode(tmp_path: Path) -> None:
    agent, _ = replay_agent(tmp_path, ["> robot.pick_up(blue block)", "it is glass"])
    first, _ = play(agent, FakeEnvironment())
    agent.start(EpisodeContext(seed=8, sound_mode="distinct"))
    second, _ = play(agent, FakeEnvironment())
    assert first.success and second.success and second.explanation == "it is glass"


def test_prompt_template_has_five_examples_and_chat_rendering_matches(tmp_path: Path) -> None:
    template = PromptTemplate.load()
    assert template.text.count('Human: "pick up the') == 5
    assert "the selected skill should start with a '>' symbol" in template.text.lower()
    transcript = Transcript("pick up the glass block", NAMES)
    transcript.add(
        0,
        "human",
        '"pick up the glass block" in the scene contains [yellow block, blue block, green block]',
        0,
    )
    transcript.add(1, "ai", "> robot.weigh(yellow block)", 0)
    transcript.add(1, "feedback", "It weighs light.", 1)
    completion = template.completion(transcript)
    assert completion.startswith(template.text.rstrip()) and completion.endswith(
        "Feedback: It weighs light.\nAI:"
    )
    messages = template.chat(transcript)
    assert messages[0]["role"] == "system" and "robot.knock_on()" in messages[0]["content"]
    assert messages[-1] == {"role": "user", "content": "Feedback: It weighs light."}
    assert messages[-2] == {"role": "assistant", "content": "> robot.weigh(yellow block)"}
    assert {"role": "assistant", "content": "> robot.pick_up(blue block)\ndone()"} in messages
    roles = [m["role"] for m in messages[1:]]
    assert all(a != b for a, b in itertools.pairwise(roles))  # user and assistant alternate
    swapped = tmp_path / "mine.txt"
    swapped.write_text("Preamble only.\n")
    assert PromptTemplate.load(swapped).completion(transcript).startswith("Preamble only.\n\nHuman:")
    with pytest.raises(FileNotFoundError, match=r"missing\.txt"):
        PromptTemplate.load(tmp_path / "missing.txt")


def test_instruction_material_is_read_or_refused() -> None:
    assert instructed_material("pick up the fibre block") == "fibre"
    with pytest.raises(ValueError, match="not of the form"):
        instructed_material("bring me a coffee")

"""The chat loop, prompt rendering and replay agent, with a fake environment (unit tests of the loop)."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest

from pipeline.agent.backends.replay import ReplayBackend
from pipeline.agent.base import EpisodeContext
from pipeline.agent.commands import StrictCommands
from pipeline.agent.llm_agent import LLMAgent
from pipeline.agent.loop import ActionReport, ChatSession, run_chat
from pipeline.agent.prompt import PromptTemplate
from pipeline.agent.rules import ChatRules, chat_turns
from pipeline.agent.transcript import Transcript, instructed_material
from pipeline.params import ExtendedProtocolParams
from pipeline.protocols.extended import ExtendedChat
from pipeline.protocols.paper import PaperChat
from pipeline.types import EndReason, LLMCall, Skill, Turn

NAMES = ("yellow block", "blue block", "green block")
FEEDBACK = {"weigh": "It weighs light.", "knock_on": "It sounds tinkling.", "touch": "It feels hard."}
EXTENDED = ExtendedChat(ExtendedProtocolParams())
PAPER = PaperChat()


class FakeEnvironment:
    """Answers every command with a fixed sentence and advances a clock."""

    def __init__(self) -> None:
        self.sim_time = 0.0
        self.executed: list[tuple[str, str]] = []

    def act(self, skill: Skill, object_name: str) -> ActionReport:
        self.executed.append((str(skill), object_name))
        self.sim_time += 1.5
        if skill == "pick_up":
            return ActionReport("It is in the container.", in_container=True)
        return ActionReport(FEEDBACK[skill])


def replay_agent(
    tmp_path: Path, lines: list[str], rules: ChatRules = EXTENDED
) -> tuple[LLMAgent, list[LLMCall]]:
    path = tmp_path / "agent.txt"
    path.write_text("\n".join(lines) + "\n")
    agent = LLMAgent("replay", ReplayBackend(path), PromptTemplate.load(), rules)
    calls: list[LLMCall] = []
    agent.start(EpisodeContext(seed=7, sound_mode="distinct", on_llm_call=calls.append))
    return agent, calls


def play(agent: LLMAgent, env: FakeEnvironment, rules: ChatRules = EXTENDED, seed: int = 7) -> tuple:
    turns: list[Turn] = []
    session = ChatSession(
        rules,
        env,
        instruction="pick up the glass block",
        names=NAMES,
        target="blue block",
        seed=seed,
        emit=turns.append,
    )
    session.open()
    return run_chat(agent, session), turns


def extended_with(**limits: int) -> ExtendedChat:
    return ExtendedChat(ExtendedProtocolParams(**limits))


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
    assert result.success and result.end_reason is EndReason.PICKED and result.picked == "blue block"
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
    result, turns = play(agent, env)
    assert result.end_reason is EndReason.MAX_INVALID and not result.success
    assert result.invalid_commands == 5 and result.rounds == 5 and env.executed == []
    assert result.command_lines == 5  # under the extended protocol every line is read as a command
    messages = [t.text for t in turns if t.speaker == "system"]
    assert "'metal block' is not an object in the scene" in messages[0]
    assert "names 2 objects" in messages[1]
    assert result.explanation == "never read"  # the 6th line answers the explanation question
    assert "did not pick up" in [t.text for t in turns if t.speaker == "human"][-1]


def test_extended_protocol_rejects_strictly() -> None:
    assert isinstance(EXTENDED.commands(seed=1), StrictCommands)
    resolution = StrictCommands().resolve("> robot.knock_on(metal block)", NAMES, 0)
    assert resolution.command is None and resolution.invalid and "not an object" in str(resolution.reply)


def test_round_limit_ends_the_episode(tmp_path: Path) -> None:
    rules = extended_with(max_rounds=3)
    agent, _ = replay_agent(tmp_path, ["> robot.touch(yellow block)"] * 3 + ["I ran out of time."], rules)
    result, _ = play(agent, FakeEnvironment(), rules)
    assert result.end_reason is EndReason.MAX_ROUNDS and result.rounds == 3 and result.actions["touch"] == 3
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
    completion = EXTENDED.completion_prompt(template.text, transcript)
    assert completion.startswith(template.text.rstrip()) and completion.endswith(
        "Feedback: It weighs light.\nAI:"
    )
    messages = template.chat(chat_turns(EXTENDED, transcript))
    assert messages[0]["role"] == "system" and "robot.knock_on()" in messages[0]["content"]
    assert messages[-1] == {"role": "user", "content": "Feedback: It weighs light."}
    assert messages[-2] == {"role": "assistant", "content": "> robot.weigh(yellow block)"}
    assert {"role": "assistant", "content": "> robot.pick_up(blue block)\ndone()"} in messages
    roles = [m["role"] for m in messages[1:]]
    assert all(a != b for a, b in itertools.pairwise(roles))  # user and assistant alternate
    swapped = tmp_path / "mine.txt"
    swapped.write_text("Preamble only.\n")
    swapped_text = PromptTemplate.load(swapped).text
    assert EXTENDED.completion_prompt(swapped_text, transcript).startswith("Preamble only.\n\nHuman:")
    with pytest.raises(FileNotFoundError, match=r"missing\.txt"):
        PromptTemplate.load(tmp_path / "missing.txt")


def test_instruction_material_is_read_or_refused() -> None:
    assert instructed_material("pick up the fibre block") == "fibre"
    with pytest.raises(ValueError, match="not of the form"):
        instructed_material("bring me a coffee")


def test_paper_lines_without_a_command_get_no_reply_and_each_command_line_counts_once(tmp_path: Path) -> None:
    """managers.py: a line without ` robot.` is followed by the model's next line and nothing else;
    a target without `)` keeps the line's newline, so it is invalid; a substitute is one command."""
    lines = [
        "Let me think.",
        " > robot.weigh(nothing)",
        " > robot.knock_on(blue block",
        "> robot.pick_up(blue block)",
    ]
    agent, calls = replay_agent(tmp_path, [*lines, " Because."], PAPER)
    env = FakeEnvironment()
    result, turns = play(agent, env, PAPER)
    speakers = [turn.speaker for turn in turns]
    assert speakers == ["human", "ai", "ai", "system", "ai", "system", "ai", "feedback", "explanation"]
    assert calls[1].prompt.endswith(
        "in the scene that contains [yellow block, blue block, green block].\nLet me think.\n"
    )
    assert (result.rounds, result.invalid_commands, result.command_lines) == (4, 2, 3)
    assert [skill for skill, _ in env.executed] == ["weigh", "knock_on", "pick_up"]


def test_a_session_takes_no_line_once_over_and_keeps_its_counts(tmp_path: Path) -> None:
    env = FakeEnvironment()
    session = ChatSession(
        EXTENDED,
        env,
        instruction="pick up the glass block",
        names=NAMES,
        target="blue block",
        seed=1,
        emit=lambda turn: None,
    )
    session.open()
    session.step("> robot.knock_on(metal block)")
    session.step("> robot.weigh(yellow block)")
    assert (session.rounds, session.invalid, session.actions["weigh"]) == (2, 1, 1) and not session.over
    reply = session.step("> robot.pick_up(blue block)")
    assert reply.text == "It is in the container." and session.over and session.success
    with pytest.raises(RuntimeError, match="the episode is over"):
        session.step("> robot.touch(blue block)")

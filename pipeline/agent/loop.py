"""The Matcha chat loop: the agent answers a line, the world executes it, feedback goes back.

`ChatSession` is one conversation, advanced one agent line at a time (`step`), so that an agent
driving it from outside (`pipeline.gym`) and `run_chat`, which asks an `Agent`, share every rule.
What a line leads to, how turns are written and when the episode gives up are the protocol's
(`pipeline.agent.rules.ChatRules`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from pipeline.agent.base import Agent
from pipeline.agent.rules import ChatRules
from pipeline.agent.transcript import Observation, Transcript
from pipeline.types import SKILLS, EndReason, Skill, Speaker, Turn


@dataclass(frozen=True)
class ActionReport:
    """What the environment tells the loop after executing one command."""

    feedback: str
    in_container: bool | None = None  # pick_up: the object ended in the container


class Environment(Protocol):
    """Executes commands on the scene's objects by display name (the world + perception)."""

    @property
    def sim_time(self) -> float: ...

    def act(self, skill: Skill, object_name: str) -> ActionReport: ...


@dataclass(frozen=True)
class ChatResult:
    """How the conversation ended."""

    success: bool
    rounds: int
    invalid_commands: int
    command_lines: int  # the agent's lines read as commands (the denominator of the invalid rate)
    actions: dict[str, int]
    picked: str | None
    end_reason: EndReason
    explanation: str | None
    transcript: Transcript


class ChatSession:
    """One conversation under `rules`: `open` says the scene, each `step` takes one agent line.

    The counts (rounds, invalid commands, actions) live here, so they survive a crash half-way.
    """

    def __init__(
        self,
        rules: ChatRules,
        environment: Environment,
        *,
        instruction: str,
        names: tuple[str, ...],
        target: str,
        seed: int,
        emit: Callable[[Turn], None],
    ) -> None:
        self.rules = rules
        self.environment = environment
        self.target = target
        self.transcript = Transcript(instruction=instruction, names=names)
        self.commands = rules.commands(seed)
        self.emit = emit
        self.rounds = 0
        self.invalid = 0
        self.command_lines = 0
        self.actions = dict.fromkeys(SKILLS, 0)
        self.picked: str | None = None
        self.success = False
        self.end_reason: EndReason | None = None
        self.explanation: str | None = None

    @property
    def over(self) -> bool:
        return self.end_reason is not None

    def say(self, speaker: Speaker, text: str) -> Turn:
        """Add a turn of this round to the transcript and emit it."""
        turn = self.transcript.add(self.rounds, speaker, text, self.environment.sim_time)
        self.emit(turn)
        return turn

    def open(self) -> Turn:
        """The human's first turn: the instruction and the scene's objects."""
        return self.say("human", self.rules.scene_text(self.transcript.instruction, self.transcript.names))

    def step(self, line: str) -> Turn | None:
        """One agent line: resolve it, execute what it leads to, say the reply; returns that reply
        (None when the line is passed over without one: the paper's line without a command)."""
        if self.over:
            raise RuntimeError(f"the episode is over ({self.end_reason}); no more lines are taken")
        self.rounds += 1
        self.say("ai", line)
        resolution = self.commands.resolve(line, self.transcript.names, self.invalid)
        self.invalid += resolution.invalid
        self.command_lines += resolution.command_line
        command = resolution.command
        reply: Turn | None = None
        if command is None:
            if resolution.reply is not None:
                reply = self.say("system", resolution.reply)
            if resolution.invalid and self.invalid >= self.rules.limits.max_invalid:
                self.end_reason = EndReason.MAX_INVALID
        else:
            skill = Skill(command.skill)
            report = self.environment.act(skill, command.object_name)
            self.actions[skill] += 1
            self.transcript.observations.append(Observation(command, report.feedback))
            note = f"{resolution.note} " if resolution.note else ""
            # a line that counted invalid is answered by the loop ("system"), in every protocol, so
            # that a recording cut short still shows how many there were
            reply = self.say("system" if resolution.invalid else "feedback", note + report.feedback)
            if skill is Skill.PICK_UP:
                self.picked = command.object_name
                self.success = self.picked == self.target and report.in_container is True
                self.end_reason = EndReason.FORCED_PICK if resolution.forced else EndReason.PICKED
        if not self.over and self.rounds >= self.rules.limits.max_rounds:
            self.end_reason = EndReason.MAX_ROUNDS
        return reply

    def ask_explanation(self) -> Turn | None:
        """The protocol's closing question, once the episode is over (None when it asks none)."""
        question = self.rules.closing_question(self.picked)
        return None if question is None else self.say("human", question)

    def finish(self, explanation: str) -> ChatResult:
        """Record the agent's explanation and the result."""
        self.explanation = explanation
        self.say("explanation", explanation)
        return self.result()

    def result(self) -> ChatResult:
        """How the conversation stands (complete once `over`)."""
        return ChatResult(
            success=self.success,
            rounds=self.rounds,
            invalid_commands=self.invalid,
            command_lines=self.command_lines,
            actions=dict(self.actions),
            picked=self.picked,
            end_reason=self.end_reason or EndReason.ERROR,
            explanation=self.explanation,
            transcript=self.transcript,
        )


def run_chat(agent: Agent, session: ChatSession) -> ChatResult:
    """Run an opened conversation to its end, asking `agent` for every line and the explanation."""
    while not session.over:
        session.step(agent.next(session.transcript))
    session.ask_explanation()
    return session.finish(agent.explain(session.transcript))

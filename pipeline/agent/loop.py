"""The Matcha chat loop: the agent answers a line, the world executes it, feedback goes back.

What happens to a line that is not one executable command depends on the protocol
(pipeline.agent.commands): rejected (extended) or replaced as the paper's code does (paper).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

from pipeline.agent.base import Agent
from pipeline.agent.commands import CommandReader, StrictCommands
from pipeline.agent.transcript import Observation, Transcript, scene_line
from pipeline.types import SKILLS, Turn


@dataclass(frozen=True)
class ChatLimits:
    """When an episode gives up: after `max_rounds` agent turns or `max_invalid` invalid commands."""

    max_rounds: int
    max_invalid: int


@dataclass(frozen=True)
class ActionReport:
    """What the environment tells the loop after executing one command."""

    feedback: str
    in_container: bool | None = None  # pick_up: the object ended in the container


class Environment(Protocol):
    """Executes commands on the scene's objects by display name (the world + perception)."""

    @property
    def sim_time(self) -> float: ...

    def act(self, skill: str, object_name: str) -> ActionReport: ...


@dataclass(frozen=True)
class ChatResult:
    """How the conversation ended."""

    success: bool
    rounds: int
    invalid_commands: int
    actions: dict[str, int]
    picked: str | None
    end_reason: str  # 'picked', 'forced_pick' (paper: after max_invalid), 'max_rounds', 'max_invalid'
    explanation: str
    transcript: Transcript


def explanation_question(picked: str | None) -> str:
    """What the human asks once the episode is over."""
    if picked is None:
        return "You did not pick up any object. Explain in one sentence what you found out."
    return f"Explain in one sentence why you picked up the {picked}."


def run_chat(
    agent: Agent,
    environment: Environment,
    *,
    instruction: str,
    names: tuple[str, ...],
    target: str,
    limits: ChatLimits,
    emit: Callable[[Turn], None],
    commands: CommandReader | None = None,
) -> ChatResult:
    """Run one conversation to its end; every turn goes to `emit` as it happens.

    `commands` decides what a line leads to (default: strict rejection, the extended protocol).
    """
    commands = commands or StrictCommands()
    transcript = Transcript(instruction=instruction, names=names)

    def say(round_: int, speaker: str, text: str) -> None:
        emit(transcript.add(round_, speaker, text, environment.sim_time))  # type: ignore[arg-type]

    say(0, "human", scene_line(instruction, names))
    rounds = invalid = 0
    actions = dict.fromkeys(SKILLS, 0)
    picked: str | None = None
    success = False
    end_reason = ""
    while not end_reason:
        if rounds >= limits.max_rounds:
            end_reason = "max_rounds"
            break
        rounds += 1
        line = agent.next(transcript)
        say(rounds, "ai", line.strip())
        resolution = commands.resolve(line, names, invalid)
        invalid += resolution.invalid
        command = resolution.command
        if command is None:
            say(rounds, "system", str(resolution.message))
            if invalid >= limits.max_invalid:
                end_reason = "max_invalid"
            continue
        report = environment.act(command.skill, command.object_name)
        actions[command.skill] += 1
        transcript.observations.append(Observation(command, report.feedback))
        note = f"{resolution.message} " if resolution.message else ""
        say(rounds, "feedback", note + report.feedback)
        if command.skill == "pick_up":
            picked = command.object_name
            success = picked == target and report.in_container is not False
            end_reason = "forced_pick" if resolution.forced else "picked"
    say(rounds, "human", explanation_question(picked))
    explanation = agent.explain(transcript).strip()
    say(rounds, "explanation", explanation)
    return ChatResult(success, rounds, invalid, actions, picked, end_reason, explanation, transcript)

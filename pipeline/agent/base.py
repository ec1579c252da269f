"""The interface shared by every agent: LLM-backed agents and the planners."""

from __future__ import annotations

import typing
from collections.abc import Callable
from dataclasses import dataclass

from pipeline.agent.transcript import Transcript
from pipeline.types import LLMCall, Protocol, SoundMode


def _ignore_call(call: LLMCall) -> None:
    """Default sink for LLM calls when nobody records them."""


@dataclass(frozen=True)
class EpisodeContext:
    """What an agent is told when an episode starts (nothing hidden: no ground truth)."""

    seed: int
    sound_mode: SoundMode
    weight_mode: str = "adjective"  # what the weigh sentences are: adjective | numeric | (paper) table1
    protocol: Protocol = Protocol.PAPER

    def __post_init__(self) -> None:
        object.__setattr__(self, "sound_mode", SoundMode(self.sound_mode))

    on_llm_call: Callable[[LLMCall], None] = _ignore_call
    sim_time: Callable[[], float] = lambda: 0.0


class Agent(typing.Protocol):
    """Reads the transcript and answers one line of text, as an LLM would.

    `spec` is the agent spec string (e.g. `bayes`, `gguf+grammar`); `model` names the model or
    planner; `prompt_text` is the few-shot prompt the agent reads ("" for planners).
    """

    spec: str
    model: str
    prompt_text: str

    def start(self, context: EpisodeContext) -> None:
        """Forget the previous episode and seed any randomness from `context.seed`."""
        ...

    def next(self, transcript: Transcript) -> str:
        """The agent's next line (normally a command such as `> robot.weigh(blue block)`)."""
        ...

    def explain(self, transcript: Transcript) -> str:
        """One line answering the explanation question that ends the transcript."""
        ...

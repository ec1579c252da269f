"""What the planners share: seeding per episode, the agent attributes, the command text."""

from __future__ import annotations

import zlib

import numpy as np

from pipeline.agent.base import EpisodeContext
from pipeline.agent.grammar import Command
from pipeline.types import SoundMode


class Planner:
    """Base of the planners: `start` reseeds `rng` from the episode seed and the planner's name."""

    def __init__(self, spec: str) -> None:
        self.spec = spec
        self.model = spec
        self.prompt_text = ""
        self.rng = np.random.default_rng(0)
        self.context = EpisodeContext(seed=0, sound_mode=SoundMode.DISTINCT)  # until `start`

    def start(self, context: EpisodeContext) -> None:
        self.context = context
        self.rng = np.random.default_rng([context.seed, zlib.crc32(self.spec.encode())])

    def choose(self, options: list[str] | tuple[str, ...]) -> str:
        """One of `options`, uniformly at random."""
        return options[int(self.rng.integers(len(options)))]

    @staticmethod
    def say(skill: str, object_name: str, note: str = "", arrow: bool = True) -> str:
        """The command line, after a short `note` if there is one (`glass? three > robot.…`). Without
        `arrow` the note runs into the command (`glass? three robot.…`), one token shorter: the paper
        protocol reads a command from its ` robot.` on, while the strict grammar ends a note at `>`."""
        command = Command(skill, object_name).text
        if not note:
            return command
        return f"{note} {command if arrow else command.removeprefix('> ')}"

"""`random`: the chance baseline - a few random actions, then it picks up a random object."""

from __future__ import annotations

from pipeline.agent.base import EpisodeContext
from pipeline.agent.planners.base import Planner
from pipeline.agent.transcript import Transcript
from pipeline.types import EXPLORING_SKILLS


class RandomPlanner(Planner):
    """Uniformly random commands: 0..`max_actions` explorations, then `pick_up` of a random object."""

    def __init__(self, spec: str = "random", max_actions: int = 2) -> None:
        super().__init__(spec)
        self.max_actions = int(max_actions)
        self.budget = 0

    def start(self, context: EpisodeContext) -> None:
        super().start(context)
        self.budget = int(self.rng.integers(self.max_actions + 1))

    def next(self, transcript: Transcript) -> str:
        if len(transcript.observations) < self.budget:
            return self.say(self.choose(EXPLORING_SKILLS), self.choose(transcript.names))
        return self.say("pick_up", self.choose(transcript.names))

    def explain(self, transcript: Transcript) -> str:
        return "I chose at random; the feedback did not influence my choice."

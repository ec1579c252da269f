"""`sound_rule`: the paper's sound-only baseline.

Knock on the objects in random order until one sounds like the target material, then pick it up;
if none does, pick up one of them at random. What a knock's sentence says about the material is the
protocol's sentence model's (`SentenceRules.materials_heard`).
"""

from __future__ import annotations

from collections.abc import Callable

from pipeline.agent.base import EpisodeContext
from pipeline.agent.planners.base import Planner
from pipeline.agent.transcript import Transcript


class SoundRulePlanner(Planner):
    """Knocks in a random order; picks the first object classified as the target material."""

    def __init__(self, materials_heard: Callable[[str], set[str]], spec: str = "sound_rule") -> None:
        super().__init__(spec)
        self.materials_heard = materials_heard
        self.order: list[str] = []
        self.reason = ""

    def start(self, context: EpisodeContext) -> None:
        super().start(context)
        self.order = []

    def next(self, transcript: Transcript) -> str:
        if not self.order:
            self.order = [transcript.names[i] for i in self.rng.permutation(len(transcript.names))]
        target = transcript.target_material
        knocked = [obs for obs in transcript.observations if obs.command.skill == "knock_on"]
        for obs in knocked:
            if target in self.materials_heard(obs.feedback):
                self.reason = f"knocking on it sounded like {target}"
                return self.say("pick_up", obs.command.object_name)
        heard = {obs.command.object_name for obs in knocked}
        remaining = [name for name in self.order if name not in heard]
        if remaining:
            return self.say("knock_on", remaining[0])
        self.reason = f"no object sounded like {target}, so I guessed"
        return self.say("pick_up", self.choose(self.order))

    def explain(self, transcript: Transcript) -> str:
        return f"I picked it because {self.reason}." if self.reason else "I did not finish knocking."

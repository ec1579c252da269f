"""`sound_rule`: the paper's sound-only baseline.

Knock on the objects in random order until one sounds like the target material, then pick it up;
if none does, pick up one of them at random. It reads the knock sentences of both protocols.
"""

from __future__ import annotations

import re

from pipeline.agent.base import EpisodeContext
from pipeline.agent.planners.base import Planner
from pipeline.agent.transcript import Transcript
from pipeline.perception.vocabulary import DESCRIPTIONS, NO_IMPACT_MATERIAL, NO_IMPACT_SENTENCE

# distinct sentences of both protocols name the most probable class first
_MADE_OF = re.compile(r"(?:^|\. )it is (?:probably )?made of (?P<material>\w+)")
_COULD_BE = re.compile(r"could be (?P<material>\w+) with")
# indistinct: 'It sounds A.' or the paper's 'It sounds A mostly and also a little bit B.'
_SOUNDS = re.compile(r"sounds (?P<words>.+?)(?: mostly and also a little bit .+?)?\.?$")


def heard_materials(sentence: str) -> set[str]:
    """The materials a knock's sentence points to: distinct, the best class; indistinct, every
    material whose Table 1 sound words contain the (first) adjective; no clear impact, the material
    without impact recordings (its words are the ones a silent knock is described with)."""
    text = " ".join(sentence.strip().lower().split())
    if text == NO_IMPACT_SENTENCE.lower():
        return {NO_IMPACT_MATERIAL}
    for pattern in (_MADE_OF, _COULD_BE):
        match = pattern.search(text)
        if match:
            return {match["material"]}
    match = _SOUNDS.search(text)
    if match is None:
        return set()
    words = match["words"].strip()
    return {name for name, table in DESCRIPTIONS.items() if words in table.sound}


class SoundRulePlanner(Planner):
    """Knocks in a random order; picks the first object classified as the target material."""

    def __init__(self, spec: str = "sound_rule") -> None:
        super().__init__(spec)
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
            if target in heard_materials(obs.feedback):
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

"""`bayes`: an information-gain planner over the objects' materials.

Hypotheses: which object is the target (it has the instructed material) and the materials of the
others (uniform, with replacement, over the remaining materials), for any number of objects. Each
feedback sentence updates the posterior with P(sentence | material) of the episode's protocol (the
calibration's counts in `models/perception.json`, or the protocol's own rules). A repeated action
counts as new evidence only where the protocol's sentence model says so. Under `paper` touch and
weight phrases are fixed per object, and a repeated knock classifies another crop of the object's
one clip: with our classifier (which re-centres on the impact) a second knock on the train clips
(through the out-of-fold models) changed the heard material of 1 object in 150 and the sentence of
3 (`benchmarks/reknock.py`, docs/protocols.md rule 22), so it is no new evidence. The next
command is the skill and object with the highest expected information gain about which object is
the target (ties go to the first object in the scene's list); the planner picks up the most
probable target once it is confident enough, when nothing more can be learnt, or when its action
budget is spent.
"""

from __future__ import annotations

from itertools import product

import numpy as np

from pipeline.agent.base import EpisodeContext
from pipeline.agent.planners.base import Planner
from pipeline.agent.planners.gist import GIST_END, evidence_gist
from pipeline.agent.planners.outcomes import (
    Likelihood,
    OutcomeTable,
    candidate_sentences,
    mixture,
    outcome_table,
)
from pipeline.agent.planners.slips import slipped_names
from pipeline.agent.transcript import Observation, Transcript
from pipeline.types import EXPLORING_SKILLS, Protocol, SoundMode


def first_best(gains: np.ndarray, tolerance: float = 1e-9) -> int:
    """The first index whose gain is the highest up to rounding: ties go to the earlier option.

    Options run in scene order (object by object, skills in table order), so among equally
    informative actions the planner takes the first object of the scene's list: a policy that is
    a function of what the transcript shows, which a fine-tuned model can imitate.
    """
    return int(np.flatnonzero(gains >= gains.max() - tolerance)[0])


# a note's count of candidates (scenes hold 2-4 objects): one token each in SmolLM2's vocabulary,
# where a digit takes two
COUNT_WORDS = ("none", "one", "two", "three", "four")


def _entropy(p: np.ndarray, axis: int = -1) -> np.ndarray:
    q = np.clip(p, 1e-300, None)
    return -(p * np.log(q)).sum(axis=axis)


class BayesPlanner(Planner):
    """Expected-information-gain planner (see module docstring)."""

    def __init__(
        self,
        likelihood: Likelihood,
        spec: str = "bayes",
        *,
        confidence: float = 0.95,
        max_actions: int = 8,
        min_gain: float = 1e-3,
        knows_sound_mode: bool = True,
        slip_rate: float = 0.0,
    ) -> None:
        super().__init__(spec)
        self.likelihood = likelihood
        self.materials = list(likelihood.materials)
        self.confidence = float(confidence)
        self.max_actions = int(max_actions)
        self.min_gain = float(min_gain)
        self.knows_sound_mode = bool(knows_sound_mode)
        self.slip_rate = float(slip_rate)
        self._slipped = False
        self._tables_by_mode: dict[tuple[str, str], dict[str, OutcomeTable]] = {}
        self.tables: dict[str, OutcomeTable] = {}
        self.target_probability = np.zeros(0)
        self._picked_reason = ""

    def start(self, context: EpisodeContext) -> None:
        super().start(context)
        self._picked_reason = ""
        self._slipped = False
        self.target_probability = np.zeros(0)
        sound_mode = context.sound_mode if self.knows_sound_mode else None
        self.tables = self._outcome_tables(sound_mode, context.weight_mode)

    def heard_sound_mode(self, transcript: Transcript) -> str | None:
        """The sound mode the knocks heard so far name: the one mode whose knock sentences include
        every knock sentence of the transcript (None before a knock, or while more than one fits)."""
        heard = {o.feedback for o in transcript.observations if o.command.skill == "knock_on"}
        if not heard:
            return None
        fitting = [
            mode
            for mode in SoundMode
            if heard <= set(candidate_sentences(self.likelihood, "knock_on", str(mode)))
        ]
        return str(fitting[0]) if len(fitting) == 1 else None

    def _outcome_tables(self, sound_mode: str | None, weight_mode: str | None) -> dict[str, OutcomeTable]:
        """The informative skills' outcome tables for these description modes (computed once).

        Without a sound mode (`knows_sound_mode: false`, before a knock has named one) a knock is
        planned as if either mode were as likely: its table mixes both modes' sentences, as an agent
        that has not heard a knock yet must (the feedback sentences name the mode, so the posterior
        is the same either way). Once a knock has been heard, `next` plans with the mode it names.
        """
        key = (str(sound_mode), str(weight_mode))
        if key not in self._tables_by_mode:
            sound_modes = [sound_mode] if sound_mode else list(SoundMode)
            modes = {"touch": [None], "weigh": [weight_mode], "knock_on": sound_modes}
            tables = {
                skill: mixture(
                    [
                        outcome_table(
                            self.likelihood,
                            skill,
                            self.materials,
                            candidate_sentences(self.likelihood, skill, mode),
                        )
                        for mode in modes[skill]
                    ]
                )
                for skill in EXPLORING_SKILLS
            }
            self._tables_by_mode[key] = {skill: t for skill, t in tables.items() if t.sentences}
        if not self._tables_by_mode[key]:
            raise ValueError(
                "the sentence likelihoods tell the materials apart for no skill; re-run calibrate"
            )
        return self._tables_by_mode[key]

    def hypotheses(self, target_material: str, n_objects: int) -> tuple[np.ndarray, np.ndarray]:
        """(H, n) material indices of each hypothesis and (H,) the index of its target object."""
        if target_material not in self.materials:
            raise ValueError(
                f"target material {target_material!r} unknown to the likelihoods: {self.materials}"
            )
        target = self.materials.index(target_material)
        others = [i for i in range(len(self.materials)) if i != target]
        rows, targets = [], []
        for t in range(n_objects):
            for rest in product(others, repeat=n_objects - 1):
                rows.append([*rest[:t], target, *rest[t:]])
                targets.append(t)
        return np.array(rows), np.array(targets)

    def posterior(self, transcript: Transcript) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Posterior weights of the hypotheses given every observation, with the hypotheses."""
        configs, targets = self.hypotheses(transcript.target_material, len(transcript.names))
        log_post = np.zeros(len(configs))
        for obs in self.evidence(transcript):
            scores = self.likelihood.likelihood(obs.command.skill, obs.feedback)
            per_material = np.log(np.array([max(float(scores[m]), 1e-300) for m in self.materials]))
            log_post += per_material[configs[:, transcript.names.index(obs.command.object_name)]]
        post = np.exp(log_post - log_post.max())
        return post / post.sum(), configs, targets

    def evidence(self, transcript: Transcript) -> list[Observation]:
        """The exploring observations that are evidence: all of them, except repeats of an action
        whose repeat the protocol does not make new evidence."""
        seen: set[tuple[str, str]] = set()
        evidence = []
        for obs in transcript.observations:
            key = (obs.command.skill, obs.command.object_name)
            if obs.command.skill not in EXPLORING_SKILLS or (
                key in seen and obs.command.skill not in self.likelihood.repeatable
            ):
                continue
            seen.add(key)
            evidence.append(obs)
        return evidence

    def _target_marginal(self, post: np.ndarray, targets: np.ndarray, n: int) -> np.ndarray:
        return np.bincount(targets, weights=post, minlength=n)

    def expected_gain(
        self, post: np.ndarray, configs: np.ndarray, targets: np.ndarray, skill: str, obj: int
    ) -> float:
        """Expected reduction of the entropy of 'which object is the target' from one action."""
        n = configs.shape[1]
        table = self.tables[skill].probability  # (S, M)
        joint = post[None, :] * table[:, configs[:, obj]]  # (S, H): P(s, h)
        p_sentence = joint.sum(axis=1)
        by_target = np.stack([joint[:, targets == t].sum(axis=1) for t in range(n)], axis=1)  # (S, n)
        conditional = by_target / np.clip(p_sentence[:, None], 1e-300, None)
        prior_entropy = _entropy(self._target_marginal(post, targets, n))
        return float(prior_entropy - (p_sentence * _entropy(conditional)).sum())

    def next(self, transcript: Transcript) -> str:
        names = transcript.names
        if not self.knows_sound_mode:
            self.tables = self._outcome_tables(self.heard_sound_mode(transcript), self.context.weight_mode)
        post, configs, targets = self.posterior(transcript)
        self.target_probability = self._target_marginal(post, targets, len(names))
        best = int(np.argmax(self.target_probability))
        explored = [o for o in transcript.observations if o.command.skill in EXPLORING_SKILLS]
        done = {(o.command.skill, o.command.object_name) for o in explored}
        note = self.note(transcript, explored, post, configs)
        if self.target_probability[best] >= self.confidence:
            self._picked_reason = "confident"
            return self.line("pick_up", best, note, names)
        if len(explored) >= self.max_actions:
            self._picked_reason = "out of budget"
            return self.line("pick_up", best, note, names)
        options = [
            (skill, i)
            for i in range(len(names))
            for skill in self.tables
            if skill in self.likelihood.repeatable or (skill, names[i]) not in done
        ]
        gains = np.array([self.expected_gain(post, configs, targets, skill, obj) for skill, obj in options])
        if not len(gains) or gains.max() < self.min_gain:  # every action taken, or none tells more
            self._picked_reason = "nothing more to learn"
            return self.line("pick_up", best, note, names)
        skill, obj = options[first_best(gains)]
        return self.line(skill, obj, note, names)

    def line(self, skill: str, obj: int, note: str, names: tuple[str, ...]) -> str:
        """The command on object `obj`. With `slip_rate`, where the scene allows a slip
        (`pipeline.agent.planners.slips`), it names that object wrongly with this probability, at
        most once an episode (the strict rules' `max_invalid` never ends a demonstration); the
        line after the rejected slip is the same command, named rightly. Under `paper` the note runs
        into the command without the `>`, so that the longest conclusion and a look-alike's pick fit
        the protocol's 16-token answers (`ceramic no one robot.pick_up(yellow block on the right)`)."""
        slips = slipped_names(names[obj], names) if self.slip_rate and not self._slipped else []
        slipping = bool(slips) and self.rng.random() < self.slip_rate
        self._slipped = self._slipped or slipping
        named = self.choose(slips) if slipping else names[obj]
        return self.say(skill, named, note, arrow=self.context.protocol != Protocol.PAPER)

    def note(
        self, transcript: Transcript, explored: list[Observation], post: np.ndarray, configs: np.ndarray
    ) -> str:
        """What the planner concluded, said before its command in a few tokens: before any
        observation the material it looks for (`glass? three`), afterwards the most probable
        material of the object observed last and whether that object is the target (`plastic no
        two`, `glass maybe three`, `glass yes one`); the closing word counts the objects that may
        still be the target. Under the extended protocol the conclusion follows the gist of the last
        observation's sentence (`pipeline.agent.planners.gist`: `light: plastic no two`, `a little
        bit heavy: glass yes one`); the paper protocol's answers get 16 tokens, which leave no room
        for it (`line`)."""
        candidates = COUNT_WORDS[int((self.target_probability > 1 - self.confidence).sum())]
        if not explored:
            return f"{transcript.target_material}? {candidates}"
        last = explored[-1]
        obj = transcript.names.index(last.command.object_name)
        material = np.bincount(configs[:, obj], weights=post, minlength=len(self.materials))
        p = self.target_probability[obj]
        verdict = "yes" if p >= self.confidence else "no" if p <= 1 - self.confidence else "maybe"
        conclusion = f"{self.materials[int(np.argmax(material))]} {verdict} {candidates}"
        gist = "" if self.context.protocol == Protocol.PAPER else evidence_gist(last.feedback)
        return f"{gist}{GIST_END} {conclusion}" if gist else conclusion

    def explain(self, transcript: Transcript) -> str:
        if not len(self.target_probability):
            return "I made no observation."
        best = int(np.argmax(self.target_probability))
        observed = sum(1 for o in transcript.observations if o.command.skill in EXPLORING_SKILLS)
        return (
            f"After {observed} observation(s) the {transcript.names[best]} is the "
            f"{transcript.target_material} block with probability {self.target_probability[best]:.2f} "
            f"({self._picked_reason or 'still exploring'})."
        )

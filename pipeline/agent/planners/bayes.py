"""`bayes`: an information-gain planner over the objects' materials.

Hypotheses: which object is the target (it has the instructed material) and the materials of the
others (uniform, with replacement, over the remaining materials), for any number of objects. Each
feedback sentence updates the posterior with P(sentence | material) of the episode's protocol from
`models/perception.json`. The next command is the skill and object with the highest expected
information gain about which object is the target; the planner picks up the most probable target
once it is confident enough, when nothing more can be learnt, or when its action budget is spent.
"""

from __future__ import annotations

from itertools import product

import numpy as np

from pipeline.agent.base import EpisodeContext
from pipeline.agent.planners.base import Planner
from pipeline.agent.planners.outcomes import Likelihood, OutcomeTable, candidate_sentences, outcome_table
from pipeline.agent.transcript import Transcript
from pipeline.types import EXPLORING_SKILLS, Protocol

REPEATABLE_SKILLS = ("knock_on",)  # a new clip each time; touch and weigh read the same again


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
    ) -> None:
        super().__init__(spec)
        self.likelihood = likelihood
        self.materials = list(likelihood.materials)
        self.confidence = float(confidence)
        self.max_actions = int(max_actions)
        self.min_gain = float(min_gain)
        self._tables_by_mode: dict[tuple[str, str], dict[str, OutcomeTable]] = {}
        self.tables: dict[str, OutcomeTable] = {}
        self.target_probability = np.zeros(0)
        self._picked_reason = ""

    def start(self, context: EpisodeContext) -> None:
        super().start(context)
        self._picked_reason = ""
        self.target_probability = np.zeros(0)
        # the paper's weigh sentences are Table 1 words and numbers whatever the weight mode
        weight_mode = context.weight_mode if context.protocol is Protocol.EXTENDED else None
        self.tables = self._outcome_tables(context.sound_mode, weight_mode)

    def _outcome_tables(self, sound_mode: str, weight_mode: str | None) -> dict[str, OutcomeTable]:
        """The informative skills' outcome tables for these description modes (computed once)."""
        key = (sound_mode, str(weight_mode))
        if key not in self._tables_by_mode:
            modes = {"knock_on": sound_mode, "touch": None, "weigh": weight_mode}
            tables = {
                skill: outcome_table(
                    self.likelihood,
                    skill,
                    self.materials,
                    candidate_sentences(self.likelihood, skill, modes[skill]),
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
        for obs in transcript.observations:
            if obs.command.skill not in EXPLORING_SKILLS:
                continue
            scores = self.likelihood.likelihood(obs.command.skill, obs.feedback)
            per_material = np.log(np.array([max(float(scores[m]), 1e-300) for m in self.materials]))
            log_post += per_material[configs[:, transcript.names.index(obs.command.object_name)]]
        post = np.exp(log_post - log_post.max())
        return post / post.sum(), configs, targets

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
        post, configs, targets = self.posterior(transcript)
        self.target_probability = self._target_marginal(post, targets, len(names))
        best = int(np.argmax(self.target_probability))
        explored = [o for o in transcript.observations if o.command.skill in EXPLORING_SKILLS]
        done = {(o.command.skill, o.command.object_name) for o in explored}
        if self.target_probability[best] >= self.confidence:
            self._picked_reason = "confident"
            return self.say("pick_up", names[best])
        if len(explored) >= self.max_actions:
            self._picked_reason = "out of budget"
            return self.say("pick_up", names[best])
        options = [
            (skill, i)
            for skill in self.tables
            for i in range(len(names))
            if skill in REPEATABLE_SKILLS or (skill, names[i]) not in done
        ]
        shuffled = [options[k] for k in self.rng.permutation(len(options))]  # random tie-breaking
        gains = [self.expected_gain(post, configs, targets, skill, obj) for skill, obj in shuffled]
        top = int(np.argmax(gains))
        if gains[top] < self.min_gain:
            self._picked_reason = "nothing more to learn"
            return self.say("pick_up", names[best])
        skill, obj = shuffled[top]
        return self.say(skill, names[obj])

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

"""Recipe selection inside the cross-validation (nested CV), at the cost of one plain CV per pair.

A recipe chosen because it scored best on the same clips is scored optimistically. Nested CV puts
the choice inside: for each outer fold i, the candidates are compared on the other folds only (an
inner CV whose fold j model is trained on every fold but i and j), the winner's model trained on
every fold but i scores fold i, and fold i never influenced the choice. The models of the inner
CVs are shared between outer folds (the model without folds i and j serves outer fold i and outer
fold j), so a candidate costs one ensemble per fold and one per pair of folds; the per-fold models
are exactly the plain cross-validation's first repeat (same folds and member seeds), so the same run
gives every candidate's plain CV and session-shift figures too.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations
from typing import Any

import numpy as np

from pipeline.params import TrainParams
from training.data import ClipSet
from training.evaluation import accuracy_interval, predicted_names
from training.features import FeatureConfig
from training.fitting import member_seed
from training.folds import stratified_group_folds
from training.recipe import FitJob, Fitted, fit_classifiers
from training.shift import SESSION, ShiftedClips

PAIR_KEY = 2**31 - 3  # seed key of the inner models (the outer ones are the CV's repeat 0)
CRITERIA = ("cv", "shift")  # choose by the held-out accuracy, or by its session-shift twin


@dataclass(frozen=True)
class Selection:
    """A way of choosing a recipe: by `criterion` among the candidates `among` (by name)."""

    criterion: str
    among: tuple[str, ...]

    def __post_init__(self) -> None:
        if self.criterion not in CRITERIA:
            raise ValueError(f"a selection criterion is one of {', '.join(CRITERIA)}, not {self.criterion!r}")


@dataclass(frozen=True)
class Candidate:
    """A recipe: its name, its clips and copies (augmentation is part of a recipe) and its training."""

    name: str
    data: ClipSet
    features: FeatureConfig
    train: TrainParams


@dataclass(frozen=True)
class Scores:
    """A model's share right on each clip of one fold, as it is and under the session shift."""

    plain: np.ndarray
    shift: np.ndarray

    def of(self, criterion: str) -> np.ndarray:
        return self.plain if criterion == "cv" else self.shift


def score(fitted: Fitted, data: ClipSet, rows: np.ndarray, shifted: ShiftedClips) -> Scores:
    materials = data.materials(rows)
    plain = np.array(predicted_names(fitted.classifier, [data.clips[i] for i in rows])) == np.array(materials)
    session = ShiftedClips({SESSION: shifted.versions[SESSION]}).accuracy(fitted.classifier, rows, materials)
    return Scores(plain.astype(float), session[SESSION])


def candidate_jobs(candidate: Candidate, assignment: np.ndarray, folds: int, seed: int) -> list[FitJob]:
    """One job per fold (every fold but it) then one per pair of folds (every fold but the two)."""
    jobs = []
    for left_out in job_keys(folds):
        kept = np.flatnonzero(~np.isin(assignment, left_out))
        keys = (0, left_out[0]) if len(left_out) == 1 else (PAIR_KEY, *left_out)
        seeds = [member_seed(seed, *keys, member) for member in range(candidate.train.ensemble)]
        name = "+".join(str(f + 1) for f in left_out)
        jobs.append(
            FitJob(
                candidate.data, candidate.features, candidate.train, kept, seeds, f"{candidate.name} -{name}"
            )
        )
    return jobs


def nested_cross_validate(
    candidates: list[Candidate],
    classes: list[str],
    shifted: ShiftedClips,
    folds: int,
    seed: int,
    workers: int,
    selections: dict[str, Selection],
) -> dict[str, Any]:
    """Every candidate's plain and session-shift CV, and the nested CV of each selection (ties go
    to the candidate listed last in `among`: the newer recipe, as the project chose)."""
    manifest = candidates[0].data.manifest
    assignment = stratified_group_folds(list(manifest["material"]), list(manifest["group"]), folds, [seed, 0])
    held = [np.flatnonzero(assignment == fold) for fold in range(folds)]
    jobs = [job for candidate in candidates for job in candidate_jobs(candidate, assignment, folds, seed)]
    fitted = fit_classifiers(jobs, classes, workers, "nested CV: ensembles")
    per_candidate = len(jobs) // len(candidates)
    outer, inner = {}, {}
    for index, candidate in enumerate(candidates):
        models = dict(
            zip(job_keys(folds), fitted[index * per_candidate : (index + 1) * per_candidate], strict=True)
        )
        outer[candidate.name] = [score(models[(i,)], candidate.data, held[i], shifted) for i in range(folds)]
        inner[candidate.name] = {
            (i, j): score(models[tuple(sorted((i, j)))], candidate.data, held[j], shifted)
            for i in range(folds)
            for j in range(folds)
            if i != j
        }
    n_clips = len(manifest)
    report: dict[str, Any] = {"folds": folds, "n_clips": n_clips, "fold_sizes": [len(h) for h in held]}
    report["candidates"] = {
        name: {
            **{
                kind: figure(np.concatenate([getattr(s, kind) for s in scores]), n_clips)
                for kind in ("plain", "shift")
            },
            "fold_plain": [float(s.plain.mean()) for s in scores],
            "fold_shift": [float(s.shift.mean()) for s in scores],
        }
        for name, scores in outer.items()
    }
    report["nested"] = {}
    for label, selection in selections.items():
        inner_scores = [
            {
                name: float(
                    np.mean(
                        np.concatenate(
                            [inner[name][(i, j)].of(selection.criterion) for j in range(folds) if j != i]
                        )
                    )
                )
                for name in selection.among
            }
            for i in range(folds)
        ]
        chosen = [max(reversed(selection.among), key=scores.__getitem__) for scores in inner_scores]
        report["nested"][label] = {
            "criterion": selection.criterion,
            "among": list(selection.among),
            "chosen": chosen,
            "inner": inner_scores,
            "plain": figure(np.concatenate([outer[name][i].plain for i, name in enumerate(chosen)]), n_clips),
            "shift": figure(np.concatenate([outer[name][i].shift for i, name in enumerate(chosen)]), n_clips),
        }
    return report


def job_keys(folds: int) -> list[tuple[int, ...]]:
    """The folds each job leaves out: every single fold, then every pair."""
    return [(i,) for i in range(folds)] + list(combinations(range(folds), 2))


def figure(shares: np.ndarray, n_clips: int) -> dict[str, float]:
    accuracy = float(np.mean(shares))
    low, high = accuracy_interval(accuracy, n_clips)
    return {"accuracy": accuracy, "ci_low": low, "ci_high": high}

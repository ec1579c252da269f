"""Benchmark of the sound part: stage wall times, cross-validated and session-shift accuracy,
predict latency, the old / current / new recipe comparison (nested CV included), ablation, and the
final model's test clips per split seed.

    python -m benchmarks.sound                         # the params.yaml recipe, split seed from params
    python -m benchmarks.sound --compare               # old, current and new recipe side by side
    python -m benchmarks.sound --compare --split-seeds 1 2   # ... with final models of fewer split seeds
    python -m benchmarks.sound --ablation              # what each part of the recipe buys (CV only)
    python -m benchmarks.sound --latency models/sound.pt   # predict latency of a trained model only
    python -m benchmarks.sound --test-seeds 1 2 3 4 5  # params.yaml's final model per split seed: k of
                                                       # the test clips, the clips it missed (no CV)

Works in a temporary folder; nothing in the repository is touched. Prints one line per figure.

Scoring the test clips (the release's 15 under `split.test: release`) is a measurement only:
nothing may be chosen on it — no recipe, epoch count, seed or checkpoint. `--test-seeds` says how
much the k of 15 of one recipe moves with the split and training seed, nothing more.
"""

from __future__ import annotations

import argparse
import copy
import tempfile
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
import yaml

from benchmarks.common import measure, timed
from pipeline.audio.augment import augment_dataset
from pipeline.audio.manifest import MANIFEST_FILE, load_decoded, read_manifest
from pipeline.audio.prepare import prepare_dataset
from pipeline.audio.sources import SourceFolders
from pipeline.params import Params, load_params, params_from_mapping
from pipeline.paths import DATASET_DIR
from training.crossval import cross_validate
from training.data import class_order, load_clip_set
from training.features import FeatureConfig
from training.final_evaluation import PAPER_TEST_CLIPS, PAPER_TEST_CORRECT, score_test_split
from training.nested import Candidate, Selection, nested_cross_validate
from training.predict import SoundClassifier
from training.recipe import Fitted, fit_classifiers
from training.shift import SESSION, ShiftedClips
from training.train import final_job, run_training, trained_on

SPEC_AUGMENT = {"p": 0.8, "freq_masks": 2, "max_bands": 8, "time_masks": 2, "max_frames": 6}
# The recipes compared, as changes to params.yaml (which holds the new one). "current" is the
# recipe of commit 09a6579 (hop 320, SpecAugment, mixup, 2 networks), "old" the one before it
# (a5490e8: hop 160, 40 epochs, 1 network); both trained before the session-shift augmentations
# and the input changes (mel bands from 150 Hz, window kept at the impact, per-clip floor) existed.
BEFORE_ISSUE_20 = {
    "augment": {"reverb": None, "equaliser": None, "background": None},
    "train": {"f_min_hz": 0.0, "window": "inside", "top_db": 80.0, "floor": "batch"},
}
RECIPES: dict[str, dict[str, Any]] = {
    "old": {
        "augment": BEFORE_ISSUE_20["augment"],
        "train": {
            **BEFORE_ISSUE_20["train"],
            "hop_length": 160,
            "epochs": 40,
            "ensemble": 1,
            "spec_augment": None,
            "mixup": None,
        },
    },
    "current": {
        "augment": BEFORE_ISSUE_20["augment"],
        "train": {
            **BEFORE_ISSUE_20["train"],
            "hop_length": 320,
            "epochs": 30,
            "ensemble": 2,
            "spec_augment": SPEC_AUGMENT,
            "mixup": {"p": 0.5, "alpha": 0.4},
        },
    },
    "new": {},
}
# How each recipe was chosen, redone inside the CV: the current one by plain CV over itself and the
# old one (ties to the newer), the new one by the session-shift figure over all three.
SELECTIONS = {
    "current": Selection("cv", ("old", "current")),
    "new": Selection("shift", ("old", "current", "new")),
}
# Cumulative steps from the current recipe to the new one (changes to params.yaml, like RECIPES).
ABLATION: list[tuple[str, dict[str, Any]]] = [
    ("current recipe (hop 320)", RECIPES["current"]),
    ("+ hop 160", {**RECIPES["current"], "train": {**RECIPES["current"]["train"], "hop_length": 160}}),
    (
        "+ window at the impact, per-clip floor, session augmentations",
        {"train": {"f_min_hz": 0.0}},
    ),
    ("+ mel bands from 150 Hz (params.yaml: the new recipe)", {}),
]


def with_changes(params_path: Path, changes: dict[str, dict[str, Any]], seed: int) -> Params:
    """params.yaml with `changes` ({section: {key: value}}) and `seed` as the split (and every other) seed."""
    document = yaml.safe_load(params_path.read_text(encoding="utf-8"))
    for section, values in changes.items():
        for key, value in values.items():
            document[section][key] = copy.deepcopy(value)
    document["seed"] = seed
    return params_from_mapping(document, source=f"{params_path} with {changes}")


def recipe_params(params_path: Path, name: str, seed: int) -> Params:
    """params.yaml with the changes of recipe `name` (RECIPES)."""
    return with_changes(params_path, RECIPES[name], seed)


def predict_latency_ms(model_path: Path, clips: list[np.ndarray], repeats: int) -> tuple[float, float, float]:
    """Mean and 95th-percentile wall milliseconds of one `predict` call after the model is loaded, and
    the mean CPU milliseconds (what the call costs when other processes share the cores)."""
    classifier = SoundClassifier.load(model_path)
    for clip in clips[:3]:
        classifier.predict(clip)
    samples, cpu_started = [], time.process_time()
    for _ in range(repeats):
        for clip in clips:
            started = time.perf_counter()
            classifier.predict(clip)
            samples.append(1000 * (time.perf_counter() - started))
    cpu_ms = 1000 * (time.process_time() - cpu_started) / len(samples)
    return float(np.mean(samples)), float(np.percentile(samples, 95)), cpu_ms


def prepared(params: Params, root: Path, label: str = "") -> tuple[Path, pd.DataFrame]:
    """Prepare and augment the clips with `params` (its seed is the split seed) into `root`."""
    dataset = root / f"dataset-{params.seed}{label}"
    test_source = params.audio.test_source if params.split.test == "release" else None
    sources = SourceFolders(params.audio.source, test_source)
    manifest = prepare_dataset(sources, dataset, params.audio, params.split, params.seed, False).manifest
    augment_dataset(manifest, dataset, params.augment, params.audio.sample_rate, params.seed)
    return dataset, manifest


def run_once(params: Params, root: Path) -> None:
    """The whole train stage with params.yaml, timed, with its figures and predict's latency."""
    dataset, manifest = timed("prepare + augment time", lambda: prepared(params, root))
    model = root / "sound.pt"
    run = run_training(dataset, model, root / "folds.pt", root / "metrics.json", root / "plots", params)
    seconds = ", ".join(f"{name} {value:.1f}" for name, value in run.seconds.items())
    print(
        f"train time (train.workers={params.train.workers}, threads={params.train.threads}): "
        f"{sum(run.seconds.values()):.1f} s ({seconds})"
    )
    metrics, cv = run.metrics, run.metrics["cv"]
    print(
        f"cross-validated accuracy: {cv['accuracy']:.4f} [{cv['ci_low']:.4f}, {cv['ci_high']:.4f}] "
        f"({cv['folds']}-fold x {cv['repeats']})"
    )
    print(
        f"session-shift accuracy: {metrics['shift_accuracy']:.4f} "
        f"[{metrics['shift_ci_low']:.4f}, {metrics['shift_ci_high']:.4f}]"
    )
    for condition, figures in metrics["shift"]["conditions"].items():
        print(f"  {condition}: {figures['accuracy']:.4f}")
    tested = score_test_split(run.final.classifier, manifest, dataset)
    print(
        f"final model test accuracy: {tested['test_correct']}/{tested['test_clips']} = "
        f"{tested['test_accuracy']:.4f} (the paper: 14/15)"
    )
    print_latency(model, dataset)


def print_latency(model: Path, dataset: Path) -> None:
    """Time `predict` on the test clips of `dataset`, one thread, one clip per call."""
    torch.set_num_threads(1)
    manifest = read_manifest(dataset / MANIFEST_FILE)
    test_clips = [load_decoded(dataset, c) for c in manifest.loc[manifest["split"] == "test", "clip_id"]]
    mean_ms, p95_ms, cpu_ms = predict_latency_ms(model, test_clips, repeats=20)
    print(
        f"predict: {mean_ms:.2f} ms/clip mean, {p95_ms:.2f} ms p95, {cpu_ms:.2f} ms CPU "
        "(after load, 1 clip per call, 1 thread)"
    )


def shifted_clips(data: Any, params: Params) -> ShiftedClips:
    manifest = data.manifest
    return ShiftedClips.of(
        data.clips,
        list(manifest["material"]),
        list(manifest["clip_id"]),
        params.audio.sample_rate,
        params.shift,
        params.seed,
    )


def candidate_of(name: str, params: Params, dataset: Path, manifest: pd.DataFrame) -> Candidate:
    """Recipe `name` (trained with `params`) on the train and val clips of `dataset` and their copies."""
    classes = class_order(manifest, list(params.audio.materials))
    features = FeatureConfig.from_params(params.audio.sample_rate, params.train)
    data = load_clip_set(trained_on(manifest), dataset, classes, features, use_augmented=True)
    return Candidate(name, data, features, params.train)


def candidates_for(params_path: Path, seed: int, root: Path) -> list[tuple[Candidate, Path, pd.DataFrame]]:
    """Each recipe with its own train and val clips and copies for split seed `seed`, and the dataset
    folder and clip manifest they come from (the test clips: read only to score a final model)."""
    candidates, datasets = [], {}
    for name in RECIPES:
        params = recipe_params(params_path, name, seed)
        key = repr(params.augment)
        if key not in datasets:
            datasets[key] = prepared(params, root, f"-{len(datasets)}")
        dataset, manifest = datasets[key]
        candidates.append((candidate_of(name, params, dataset, manifest), dataset, manifest))
    return candidates


@dataclass(frozen=True)
class FinalModel:
    """A recipe's final model of one split seed and its score on its dataset's test clips."""

    candidate: Candidate
    fitted: Fitted
    tested: dict[str, Any]  # score_test_split: test_correct, test_clips, clips (each clip's answer), ...


def final_models(
    seeded: list[tuple[Candidate, Path, pd.DataFrame]], classes: list[str], seed: int, workers: int
) -> list[FinalModel]:
    """Each candidate's final model for split seed `seed` (its train split only: no cross-validation,
    no out-of-fold model), scored on the test clips of the dataset it came from."""
    jobs = [final_job(c.data, c.features, c.train, seed) for c, _, _ in seeded]
    fitted = fit_classifiers(jobs, classes, workers, f"split seed {seed}: final models")
    return [
        FinalModel(candidate, result, score_test_split(result.classifier, manifest, dataset))
        for (candidate, dataset, manifest), result in zip(seeded, fitted, strict=True)
    ]


def percent(figure: dict[str, float]) -> str:
    return f"{100 * figure['accuracy']:.1f}% [{100 * figure['ci_low']:.1f}, {100 * figure['ci_high']:.1f}]"


def run_compare(params_path: Path, params: Params, split_seeds: list[int], root: Path, workers: int) -> None:
    """The old, current and new recipes: plain CV, session-shift CV and nested CV on the split seed
    of params.yaml, then each recipe's final model per split seed under the session shift."""
    torch.set_num_threads(params.train.threads)
    candidates = [candidate for candidate, _, _ in candidates_for(params_path, params.seed, root)]
    classes = class_order(candidates[0].data.manifest, list(params.audio.materials))
    shifted = shifted_clips(candidates[0].data, params)
    report = timed(
        f"nested CV time ({len(candidates)} recipes, {workers} workers)",
        lambda: nested_cross_validate(
            candidates, classes, shifted, params.train.cv.folds, params.seed, workers, SELECTIONS
        ),
    )
    nested = report["nested"]
    print(
        f"\n{report['folds']}-fold CV over {report['n_clips']} clips, split and fold seed {params.seed}; "
        "intervals Wilson 95%, one count per clip"
    )
    print("| recipe | plain CV | nested CV (how it is chosen) | session-shift CV |")
    print("|---|---|---|---|")
    for name, figures in report["candidates"].items():
        chose = nested.get(name)
        nested_text = (
            "= plain CV (chosen among no others)"
            if chose is None
            else f"{percent(chose['plain'])}, shift {percent(chose['shift'])} (by {chose['criterion']} among "
            f"{' / '.join(chose['among'])}; chose {', '.join(chose['chosen'])})"
        )
        print(f"| {name} | {percent(figures['plain'])} | {nested_text} | {percent(figures['shift'])} |")
    if not split_seeds:
        return
    print(
        "\nfinal models (train split only) per split seed: session-shift accuracy on the val clips "
        f"({params.shift.versions} shifted versions each), plain test accuracy"
    )
    rows = {name: [] for name in RECIPES}
    for seed in split_seeds:
        seeded = candidates_for(params_path, seed, root / f"split-{seed}")
        seed_params = recipe_params(params_path, "new", seed)
        held_shift = shifted_clips(seeded[0][0].data, seed_params)
        for final in final_models(seeded, classes, seed, workers):
            data, tested = final.candidate.data, final.tested
            held = data.rows("val")
            share = held_shift.accuracy(final.fitted.classifier, held, data.materials(held))[SESSION]
            row = (seed, float(share.mean()), len(held), tested["test_accuracy"], tested["test_clips"])
            rows[final.candidate.name].append(row)
    print("| recipe | " + " | ".join(f"seed {s}" for s in split_seeds) + " | mean | worst |")
    print("|---|" + "---|" * (len(split_seeds) + 2))
    for name, values in rows.items():
        shares = [v[1] for v in values]
        cells = [f"{100 * v[1]:.1f}% (test {100 * v[3]:.0f}%)" for v in values]
        print(
            f"| {name} | "
            + " | ".join(cells)
            + f" | {100 * np.mean(shares):.1f}% | {100 * min(shares):.1f}% |"
        )


def run_ablation(params_path: Path, params: Params, root: Path) -> None:
    """The cross-validated and session-shift accuracy of each step of ABLATION (no final model)."""
    torch.set_num_threads(params.train.threads)
    rows = []
    for label, changes in ABLATION:
        step = with_changes(params_path, changes, params.seed)
        dataset, manifest = prepared(step, root, f"-{len(rows)}")
        classes = class_order(manifest, list(step.audio.materials))
        recipe = candidate_of(label, step, dataset, manifest)
        data, features = recipe.data, recipe.features
        shifted = shifted_clips(data, step)
        run = measure(partial(cross_validate, data, classes, features, step.train, step.seed, shifted))
        cv = run.value
        rows.append((label, cv.summary(classes), cv.shift_summary(classes)[SESSION], run.wall_s))
    print("| step | CV accuracy [95% CI] | session-shift accuracy [95% CI] | CV time |")
    print("|---|---|---|---|")
    for label, cv, shift, seconds in rows:
        print(f"| {label} | {percent(cv)} | {percent(shift)} | {seconds:.0f} s |")


@dataclass(frozen=True)
class SeedScore:
    """The params.yaml recipe's final model of one split seed on the test clips, and what it cost."""

    seed: int
    correct: int
    clips: int
    missed: list[dict[str, str]]  # each test clip answered wrong: clip_id, material (true), predicted
    wall_s: float  # prepare + augment + load + fit + score, this seed alone
    cpu_s: float


def score_seed(params_path: Path, seed: int, root: Path) -> SeedScore:
    """Prepare and augment the clips with split seed `seed`, fit the final model of params.yaml's recipe
    (one ensemble, nothing else) and score it on the test clips; timed."""
    params = with_changes(params_path, {}, seed)

    def fit_and_score() -> FinalModel:
        dataset, manifest = prepared(params, root)
        candidate = candidate_of("params.yaml", params, dataset, manifest)
        classes = class_order(candidate.data.manifest, list(params.audio.materials))
        (final,) = final_models([(candidate, dataset, manifest)], classes, seed, workers=1)
        return final

    run = measure(fit_and_score)
    tested = run.value.tested
    missed = [
        {key: clip[key] for key in ("clip_id", "material", "predicted")}
        for clip in tested["clips"]
        if clip["material"] != clip["predicted"]
    ]
    return SeedScore(seed, tested["test_correct"], tested["test_clips"], missed, run.wall_s, run.cpu_s)


def score_seeds(params_path: Path, seeds: list[int], root: Path) -> list[SeedScore]:
    """`score_seed` of each split seed in turn, each printed as it ends (a measurement only)."""
    torch.set_num_threads(load_params(params_path).train.threads)
    scores = []
    for seed in seeds:
        scored = score_seed(params_path, seed, root)
        print_seed_score(scored)
        scores.append(scored)
    return scores


def print_seed_score(scored: SeedScore) -> None:
    print(
        f"split seed {scored.seed}: {scored.correct}/{scored.clips} test clips "
        f"({scored.wall_s:.1f} s wall, {scored.cpu_s:.1f} s CPU: prepare, augment, final model, score)"
    )
    for clip in scored.missed:
        print(f"  missed {clip['clip_id']}: true {clip['material']}, predicted {clip['predicted']}")


def seeds_summary(scores: list[SeedScore]) -> str:
    """One line: the seeds, k per seed, the worst k, the mean accuracy, and the paper's 14/15 beside."""
    counts = ", ".join(f"{s.correct}/{s.clips}" for s in scores)
    worst = min(scores, key=lambda s: s.correct / s.clips)
    mean = np.mean([s.correct / s.clips for s in scores])
    return (
        f"split seeds {' '.join(str(s.seed) for s in scores)}: {counts} test clips; "
        f"min {worst.correct}/{worst.clips}, mean accuracy {mean:.4f} "
        f"(the paper: {PAPER_TEST_CORRECT}/{PAPER_TEST_CLIPS} = {PAPER_TEST_CORRECT / PAPER_TEST_CLIPS:.4f})"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", type=Path, default=Path("params.yaml"))
    modes = parser.add_mutually_exclusive_group()
    modes.add_argument("--compare", action="store_true", help="old / current / new recipe table")
    parser.add_argument(
        "--split-seeds",
        type=int,
        nargs="*",
        default=[1, 2, 3, 4, 5],
        help="split seeds of --compare's final models",
    )
    modes.add_argument("--ablation", action="store_true", help="only the ablation table (cross-validation)")
    modes.add_argument("--latency", type=Path, metavar="MODEL", help="only time predict with this checkpoint")
    modes.add_argument(
        "--test-seeds",
        type=int,
        nargs="+",
        metavar="SEED",
        help="only params.yaml's final model per split seed, scored on the test clips (no CV)",
    )
    args = parser.parse_args()
    params = load_params(args.params)
    if args.latency:
        print_latency(args.latency, DATASET_DIR)
        return
    with tempfile.TemporaryDirectory(prefix="matcha-sound-bench-") as folder:
        if args.compare:
            run_compare(args.params, params, args.split_seeds, Path(folder), params.train.workers)
        elif args.ablation:
            run_ablation(args.params, params, Path(folder))
        elif args.test_seeds:
            print(seeds_summary(score_seeds(args.params, args.test_seeds, Path(folder))))
        else:
            run_once(params, Path(folder))


if __name__ == "__main__":
    main()

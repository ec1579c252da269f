"""Stage `test-sound`: the final model scored on the test split, the sound module's headline.

Under `split.test: release` the test split is the release's 15 test clips (`audio.test_source`),
the clips the authors scored their classifier on (14 of 15). Nothing is chosen on them: the recipe,
its epochs, the gate and the checkpoint come from the train and val clips (stage `train`, which
never reads a test clip); this stage reads them once the model is fixed, and writes
`metrics/sound.json`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pandas as pd

from pipeline.audio.manifest import MANIFEST_FILE, load_decoded, manifest_hash, read_manifest
from pipeline.stats import wilson_interval
from training.evaluation import predicted_names, score
from training.predict import SoundClassifier

PAPER_TEST_CORRECT, PAPER_TEST_CLIPS = 14, 15  # the authors' classifier on the release's test clips


def evaluate_final_model(model_path: Path, dataset_dir: Path, sample_rate: int) -> dict[str, Any]:
    """The final model at `model_path` scored on the test split of `dataset_dir`; a model trained on
    another manifest is refused (ValueError naming it)."""
    manifest = read_manifest(dataset_dir / MANIFEST_FILE)
    expect = {"manifest_hash": manifest_hash(manifest), "sample_rate": sample_rate}
    return score_test_split(SoundClassifier.load(model_path, expect=expect), manifest, dataset_dir)


def score_test_split(
    classifier: SoundClassifier, manifest: pd.DataFrame, dataset_dir: Path
) -> dict[str, Any]:
    """`metrics/sound.json`: accuracy on the test clips (k of n, Wilson 95%) beside the paper's 14
    of 15 first, then per-class scores, the confusion matrix and every test clip's answer."""
    rows = manifest[manifest["split"] == "test"]
    if rows.empty:
        raise ValueError(f"clip manifest {dataset_dir / MANIFEST_FILE} holds no test clip")
    actual = list(rows["material"])
    predicted = predicted_names(classifier, [load_decoded(dataset_dir, clip) for clip in rows["clip_id"]])
    classes = [*classifier.classes, *sorted(set(actual) - set(classifier.classes))]
    scored = score(actual, predicted, classes)
    correct = sum(truth == guess for truth, guess in zip(actual, predicted, strict=True))
    low, high = wilson_interval(correct, len(actual))
    answers = rows[["clip_id", "source", "source_path", "sha256", "material"]].assign(predicted=predicted)
    return {
        "test_accuracy": correct / len(actual),
        "test_ci_low": low,
        "test_ci_high": high,
        "test_correct": correct,
        "test_clips": len(actual),
        "interval": "Wilson 95%, one count per clip",
        "paper_test_accuracy": PAPER_TEST_CORRECT / PAPER_TEST_CLIPS,
        "paper_test_correct": PAPER_TEST_CORRECT,
        "paper_test_clips": PAPER_TEST_CLIPS,
        "per_class_recall": {name: scored["per_class"][name]["recall"] for name in classes},
        "macro_f1": scored["macro_f1"],
        "per_class": scored["per_class"],
        "confusion": scored["confusion"],
        "clips": answers.to_dict(orient="records"),
    }

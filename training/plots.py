"""Plot files of the train stage: CSVs for `dvc plots show` and PNGs for people."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pipeline.atomic import write_atomically
from training.crossval import CrossValidation

CURVES_CSV = "sound_curves.csv"
CONFUSION_CSV = "sound_confusion.csv"
CURVES_PNG = "sound_curves.png"
CONFUSION_PNG = "sound_confusion.png"
SHIFT_CSV = "sound_shift.csv"
SHIFT_PNG = "sound_shift.png"


def write_plots(plot_dir: Path, curves: pd.DataFrame, cv: CrossValidation, confusion: dict[str, Any]) -> None:
    """The final model's curves (epoch, train_loss, val_loss, val_accuracy) and the confusion matrix
    of the cross-validation, pooled over folds and repeats.

    `confusion` is the {"labels", "matrix"} entry of `training.evaluation.score` for the pooled
    predictions; the CSV holds one (actual, predicted) row per held-out prediction.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    write_atomically(plot_dir / CURVES_CSV, curves.to_csv(index=False))
    pairs = pd.DataFrame({"actual": cv.actual, "predicted": cv.predicted})
    write_atomically(plot_dir / CONFUSION_CSV, pairs.to_csv(index=False))

    figure, loss_axis = plt.subplots(figsize=(6, 4))
    loss_axis.plot(curves["epoch"], curves["train_loss"], label="train loss")
    loss_axis.plot(curves["epoch"], curves["val_loss"], label="val loss")
    loss_axis.set_xlabel("epoch")
    loss_axis.set_ylabel("cross-entropy")
    accuracy_axis = loss_axis.twinx()
    accuracy_axis.plot(curves["epoch"], curves["val_accuracy"], color="tab:green", label="val accuracy")
    accuracy_axis.set_ylabel("val accuracy")
    accuracy_axis.set_ylim(0, 1.05)
    figure.legend(loc="upper right")
    figure.tight_layout()
    save_png(figure, plot_dir / CURVES_PNG)

    labels, matrix = confusion["labels"], np.asarray(confusion["matrix"])
    figure, axis = plt.subplots(figsize=(5, 4.5))
    axis.imshow(matrix, cmap="Blues")
    axis.set_xticks(range(len(labels)), labels, rotation=30)
    axis.set_yticks(range(len(labels)), labels)
    axis.set_xlabel("predicted")
    axis.set_ylabel("actual")
    axis.set_title(f"Sound classifier, {cv.folds}-fold CV × {cv.repeats} (pooled)")
    for row in range(len(labels)):
        for column in range(len(labels)):
            axis.text(column, row, str(matrix[row, column]), ha="center", va="center")
    figure.tight_layout()
    save_png(figure, plot_dir / CONFUSION_PNG)


def write_shift_plots(plot_dir: Path, plain: dict[str, Any], conditions: dict[str, dict[str, Any]]) -> None:
    """Held-out accuracy as the clips are (`plain`: the CV summary) and under each session shift
    (`conditions`: the shift summary), with their 95% intervals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [
        {"condition": "none (plain CV)", **plain},
        *({"condition": c, **f} for c, f in conditions.items()),
    ]
    table = pd.DataFrame(rows)[["condition", "accuracy", "ci_low", "ci_high"]]
    write_atomically(plot_dir / SHIFT_CSV, table.to_csv(index=False))
    figure, axis = plt.subplots(figsize=(6, 3.5))
    positions = np.arange(len(table))[::-1]
    errors = [table["accuracy"] - table["ci_low"], table["ci_high"] - table["accuracy"]]
    axis.barh(positions, table["accuracy"], xerr=errors, color="tab:blue", capsize=3)
    axis.set_yticks(positions, table["condition"])
    axis.set_xlim(0, 1)
    axis.set_xlabel("held-out accuracy (Wilson 95%)")
    axis.set_title("Sound classifier under session shifts (CV folds)")
    figure.tight_layout()
    save_png(figure, plot_dir / SHIFT_PNG)


def save_png(figure: Any, path: Path) -> None:
    """The figure as a PNG without a time stamp or version, written atomically; closes the figure."""
    import io

    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=100, metadata={"Software": None})
    plt.close(figure)
    write_atomically(path, buffer.getvalue())

"""Plot files of the train stage: CSVs for `dvc plots show` and PNGs for people."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

CURVES_CSV = "sound_curves.csv"
CONFUSION_CSV = "sound_confusion.csv"
CURVES_PNG = "sound_curves.png"
CONFUSION_PNG = "sound_confusion.png"


def write_plots(
    plot_dir: Path, curves: pd.DataFrame, actual: list[str], predicted: list[str], confusion: dict[str, Any]
) -> None:
    """Training curves (epoch, train_loss, val_loss, val_accuracy) and the test confusion matrix.

    `confusion` is the {"labels", "matrix"} entry of `training.evaluation.score`.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plot_dir.mkdir(parents=True, exist_ok=True)
    curves.to_csv(plot_dir / CURVES_CSV, index=False)
    pd.DataFrame({"actual": actual, "predicted": predicted}).to_csv(plot_dir / CONFUSION_CSV, index=False)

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
    figure.savefig(plot_dir / CURVES_PNG, dpi=100, metadata={"Software": None})
    plt.close(figure)

    labels, matrix = confusion["labels"], np.asarray(confusion["matrix"])
    figure, axis = plt.subplots(figsize=(5, 4.5))
    axis.imshow(matrix, cmap="Blues")
    axis.set_xticks(range(len(labels)), labels, rotation=30)
    axis.set_yticks(range(len(labels)), labels)
    axis.set_xlabel("predicted")
    axis.set_ylabel("actual")
    axis.set_title("Sound classifier, test split")
    for row in range(len(labels)):
        for column in range(len(labels)):
            axis.text(column, row, str(matrix[row, column]), ha="center", va="center")
    figure.tight_layout()
    figure.savefig(plot_dir / CONFUSION_PNG, dpi=100, metadata={"Software": None})
    plt.close(figure)

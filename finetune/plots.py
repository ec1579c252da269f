"""The loss curve of a fine-tune: `finetune_loss.csv` (dvc plots) and `finetune_loss.png`."""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd

from pipeline.atomic import write_atomically

LOSS_CSV = "finetune_loss.csv"
LOSS_PNG = "finetune_loss.png"


def write_loss_plot(curve: list[dict[str, float]], plots_dir: Path) -> None:
    """Per-step training loss (and its 10-step running mean) as CSV and PNG."""
    frame = pd.DataFrame(curve, columns=["step", "epoch", "train_loss", "tokens"])
    frame["train_loss_mean10"] = frame["train_loss"].rolling(10, min_periods=1).mean()
    write_atomically(plots_dir / LOSS_CSV, frame.to_csv(index=False))
    figure, axes = plt.subplots(figsize=(6, 3.5), dpi=120)
    axes.plot(frame["step"], frame["train_loss"], alpha=0.35, label="train loss (step)")
    axes.plot(frame["step"], frame["train_loss_mean10"], label="train loss (10-step mean)")
    axes.set_xlabel("step")
    axes.set_ylabel("cross-entropy (assistant tokens)")
    axes.set_yscale("log")
    axes.set_title("Fine-tune of the LLM agent")
    axes.legend()
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    plt.close(figure)
    write_atomically(plots_dir / LOSS_PNG, buffer.getvalue())

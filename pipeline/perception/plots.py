"""The calibration plot: every reading per material with the fitted thresholds."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from pipeline.perception.calibration import Calibration

PANELS = (
    ("stiffness", "stiffness (N/m, log)", True, ("soft", "rigid", "flexible", "tough")),
    ("temperature_drop_c", "fingertip temperature drop (°C)", False, ("cold",)),
    ("friction", "friction coefficient", False, ("smooth",)),
    ("mass_g", "weighed mass (g, log)", True, ()),
)


def plot_readings(table: pd.DataFrame, calibration: Calibration, path: Path) -> None:
    """Strip plot of each reading by material, thresholds as lines; saved as PNG at `path`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    materials = calibration.materials
    fig, axes = plt.subplots(1, len(PANELS), figsize=(4.2 * len(PANELS), 3.6))
    for ax, (reading, label, log, words) in zip(axes, PANELS, strict=True):
        for i, material in enumerate(materials):
            rows = table[table["material"] == material]
            colours = ["tab:orange" if soft else "tab:blue" for soft in rows["soft"]]
            ax.scatter([i] * len(rows), rows[reading], c=colours, s=12, alpha=0.7)
        for word in words:
            ax.axhline(calibration.haptic_thresholds[word], ls="--", lw=1, color="grey")
            ax.annotate(word, (len(materials) - 0.6, calibration.haptic_thresholds[word]), fontsize=7)
        if reading == "mass_g":
            for band in calibration.weight_bands[:-1]:
                ax.axhline(band["upper_g"], ls="--", lw=1, color="grey")
        ax.set_xticks(range(len(materials)), materials, rotation=30)
        ax.set_title(label, fontsize=9)
        if log:
            ax.set_yscale("log")
    fig.suptitle(f"Perception calibration: {calibration.objects} objects (orange = soft)", fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)

"""Plots of the scores: CSV files for `dvc plots show` and PNG figures."""

from __future__ import annotations

import io
from pathlib import Path

import pandas as pd

from eval.paper import paper_counterpart, paper_success
from eval.report import Baselines
from eval.scores import SettingScore
from pipeline.atomic import write_atomically
from pipeline.types import SKILLS


def success_frame(scores: list[SettingScore]) -> pd.DataFrame:
    """One row per setting: success rate and Wilson interval in percent, paper rate if any."""
    rows = []
    for s in scores:
        paper = paper_success(paper_counterpart(s.agent), s.sound_mode)
        rows.append(
            {
                "setting": s.setting,
                "success_rate": None if s.success_rate is None else 100 * s.success_rate,
                "ci_low": None if s.ci_low is None else 100 * s.ci_low,
                "ci_high": None if s.ci_high is None else 100 * s.ci_high,
                "paper": None if paper is None else 100 * paper,
                "episodes": s.complete,
            }
        )
    return pd.DataFrame(rows, columns=["setting", "success_rate", "ci_low", "ci_high", "paper", "episodes"])


def actions_frame(scores: list[SettingScore]) -> pd.DataFrame:
    """One row per setting: mean uses of each skill per episode and their total."""
    rows = []
    for s in scores:
        row = {"setting": s.setting, **{skill: s.mean_actions[skill] for skill in SKILLS}}
        row["actions"] = sum(s.mean_actions.values())
        rows.append(row)
    return pd.DataFrame(rows, columns=["setting", *SKILLS, "actions"])


def _write_csv(path: Path, frame: pd.DataFrame) -> None:
    write_atomically(path, frame.to_csv(index=False, float_format="%.4f"))


def _save_figure(figure, path: Path) -> None:
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=120, bbox_inches="tight")
    write_atomically(path, buffer.getvalue())


def success_png(path: Path, frame: pd.DataFrame, baselines: Baselines) -> None:
    """Horizontal bars of success per setting with Wilson intervals, paper marks and baselines."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    known = frame.dropna(subset=["success_rate"])
    figure, axes = plt.subplots(figsize=(8, 0.45 * max(len(frame), 2) + 1.5))
    positions = range(len(known))
    errors = [known["success_rate"] - known["ci_low"], known["ci_high"] - known["success_rate"]]
    axes.barh(list(positions), known["success_rate"], xerr=errors, capsize=3, color="tab:blue", label="ours")
    paper = known["paper"].notna()
    axes.scatter(
        known["paper"][paper],
        [p for p, has in zip(positions, paper, strict=True) if has],
        marker="D",
        color="tab:red",
        zorder=3,
        label="paper",
    )
    axes.axvline(100 * baselines.chance, color="grey", linestyle=":", label="chance 1/3")
    if baselines.sound_only is not None:
        axes.axvline(100 * baselines.sound_only, color="tab:green", linestyle="--", label="sound-only theory")
    axes.set_yticks(list(positions), known["setting"])
    axes.invert_yaxis()
    axes.set_xlim(0, 100)
    axes.set_xlabel("success rate (%), Wilson 95% interval")
    axes.legend(loc="upper left", bbox_to_anchor=(1.01, 1), fontsize="small")
    _save_figure(figure, path)
    plt.close(figure)


def actions_png(path: Path, frame: pd.DataFrame) -> None:
    """Stacked horizontal bars: mean actions per episode by skill, per setting."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    figure, axes = plt.subplots(figsize=(8, 0.45 * max(len(frame), 2) + 1.5))
    left = pd.Series(0.0, index=frame.index)
    for skill in SKILLS:
        axes.barh(frame["setting"], frame[skill], left=left, label=skill)
        left = left + frame[skill]
    axes.invert_yaxis()
    axes.set_xlabel("actions per episode (mean)")
    axes.legend(loc="upper left", bbox_to_anchor=(1.01, 1), fontsize="small")
    _save_figure(figure, path)
    plt.close(figure)


def write_plots(plots_dir: Path, scores: list[SettingScore], baselines: Baselines) -> list[Path]:
    """Write success.csv, actions.csv, success.png and actions.png; return their paths."""
    success, actions = success_frame(scores), actions_frame(scores)
    paths = [plots_dir / name for name in ("success.csv", "actions.csv", "success.png", "actions.png")]
    _write_csv(paths[0], success)
    _write_csv(paths[1], actions)
    success_png(paths[2], success, baselines)
    actions_png(paths[3], actions)
    return paths

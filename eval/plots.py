"""Plots of the scores: CSV files for `dvc plots show` and PNG figures."""

from __future__ import annotations

import io
import math
from pathlib import Path

import pandas as pd

from eval.paper import PAPER_ROWS, base_agent
from eval.report import Baselines, own_setup
from eval.scores import SettingScore
from pipeline.atomic import write_atomically
from pipeline.stats import wilson_interval
from pipeline.types import SKILLS, Protocol

SUCCESS_COLUMNS = ["setting", "protocol", "source", "success_rate", "ci_low", "ci_high", "episodes"]
PAPER_SOURCE = "paper (reported)"


def _percent(value: float | None) -> float | None:
    return None if value is None or math.isnan(value) else 100 * value


def source_of(score: SettingScore) -> str:
    """Where a row of ours stands beside the paper's."""
    if base_agent(score.agent) == "bayes":
        return "information limit"
    return "ours, own set-up" if own_setup(score) else "ours"


def success_frame(scores: list[SettingScore]) -> pd.DataFrame:
    """One row per setting (success rate and Wilson interval in percent), and the paper's reported
    rows as rows of their own (protocol `paper`, source 'paper (reported)', at the fewest episodes
    their printed rate implies: the widest interval)."""
    rows = []
    for paper in PAPER_ROWS:
        for mode in paper.rates:
            successes, trials = paper.counts(mode)[0]
            low, high = wilson_interval(successes, trials)
            rows.append(
                {
                    "setting": f"paper: {paper.model}-{mode}",
                    "protocol": str(Protocol.PAPER),
                    "source": PAPER_SOURCE,
                    "success_rate": 100 * successes / trials,
                    "ci_low": 100 * low,
                    "ci_high": 100 * high,
                    "episodes": trials,
                }
            )
    for s in scores:
        rows.append(
            {
                "setting": s.setting,
                "protocol": s.protocol,
                "source": source_of(s),
                "success_rate": _percent(s.success_rate),
                "ci_low": _percent(s.ci_low),
                "ci_high": _percent(s.ci_high),
                "episodes": s.complete,
            }
        )
    return pd.DataFrame(rows, columns=SUCCESS_COLUMNS)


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


BAR_STYLE = {
    PAPER_SOURCE: {"color": "lightgrey", "hatch": "//", "label": "paper (reported, implied n)"},
    "information limit": {"color": "tab:purple", "label": "bayes: information limit (not an LLM)"},
    "ours": {"color": "tab:blue", "label": "ours"},
}


def success_png(path: Path, frame: pd.DataFrame, baselines: Baselines) -> None:
    """One panel per protocol: horizontal bars of success per setting with Wilson intervals, the
    paper's reported rows as bars of their own (paper protocol), and the baselines."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    known = frame.dropna(subset=["success_rate"])
    protocols = [str(p) for p in Protocol if str(p) in set(known["protocol"])] or [str(Protocol.PAPER)]
    heights = [max(int((known["protocol"] == p).sum()), 2) for p in protocols]
    figure, panels = plt.subplots(
        len(protocols),
        1,
        figsize=(8, 0.4 * sum(heights) + 1.5 * len(protocols)),
        gridspec_kw={"height_ratios": heights},
        squeeze=False,
    )
    for axes, protocol in zip(panels[:, 0], protocols, strict=True):
        rows = known[known["protocol"] == protocol].reset_index(drop=True)
        for source, style in BAR_STYLE.items():
            part = rows[rows["source"] == source]
            if part.empty:
                continue
            errors = [part["success_rate"] - part["ci_low"], part["ci_high"] - part["success_rate"]]
            axes.barh(list(part.index), part["success_rate"], xerr=errors, capsize=3, **style)
        axes.axvline(100 * baselines.chance, color="grey", linestyle=":", label="chance 1/3")
        if baselines.sound_only is not None:
            axes.axvline(
                100 * baselines.sound_only, color="tab:green", linestyle="--", label="sound-only theory"
            )
        axes.set_yticks(list(rows.index), rows["setting"])
        axes.invert_yaxis()
        axes.set_xlim(0, 100)
        axes.set_title(f"{protocol} protocol", fontsize="medium")
        axes.legend(loc="upper left", bbox_to_anchor=(1.01, 1), fontsize="small")
    panels[-1, 0].set_xlabel("success rate (%), Wilson 95% interval")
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

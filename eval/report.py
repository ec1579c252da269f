"""`reports/table.md` (the paper's Table 2 beside ours) and `metrics/episodes.json`."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from eval.paper import (
    CHANCE_ROW,
    PAPER_CHANCE,
    PAPER_EPISODES_PER_SETTING,
    PAPER_SOUND_ACCURACY,
    PAPER_SOUND_ONLY,
    SOUND_ONLY_ROW,
    paper_counterpart,
    paper_success,
)
from eval.scores import SettingScore
from eval.stats import CHANCE_SUCCESS, sound_only_success
from pipeline.atomic import write_atomically
from pipeline.types import SKILLS, SoundMode


@dataclass(frozen=True)
class Baselines:
    """The two reference rates; the sound-only theory needs the classifier's test accuracy."""

    sound_accuracy: float | None  # test accuracy p of our classifier, None when unknown

    @property
    def chance(self) -> float:
        return CHANCE_SUCCESS

    @property
    def sound_only(self) -> float | None:
        return None if self.sound_accuracy is None else sound_only_success(self.sound_accuracy)


def _percent(value: float | None) -> str:
    return "—" if value is None or math.isnan(value) else f"{100 * value:.2f}%"


def _ours(score: SettingScore | None) -> str:
    if score is None or score.success_rate is None:
        return "—"
    interval = f"[{100 * score.ci_low:.1f}, {100 * score.ci_high:.1f}]"
    return f"{_percent(score.success_rate)} {interval} (n={score.complete})"


def _row(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def _sound_modes(scores: list[SettingScore]) -> list[str]:
    present = list(dict.fromkeys(score.sound_mode for score in scores))
    known = [str(mode) for mode in SoundMode]
    return [m for m in known if m in present] + [m for m in present if m not in known]


def success_table(scores: list[SettingScore], baselines: Baselines) -> list[str]:
    """Table 2 layout: one row per agent, ours and the paper's success rate per sound mode."""
    modes = _sound_modes(scores)
    by_key = {(s.agent, s.sound_mode): s for s in scores}
    header = ["Agent", "Paper row compared"]
    for mode in modes:
        header += [f"{mode}: ours (95% CI)", f"{mode}: paper"]
    lines = [_row(header), _row(["---"] * len(header))]
    for agent in dict.fromkeys(s.agent for s in scores):
        counterpart = paper_counterpart(agent)
        cells = [f"`{agent}`", counterpart or "—"]
        for mode in modes:
            cells += [_ours(by_key.get((agent, mode))), _percent(paper_success(counterpart, mode))]
        lines.append(_row(cells))
    theory = baselines.sound_only
    p_text = "unknown p" if baselines.sound_accuracy is None else f"p = {_percent(baselines.sound_accuracy)}"
    cells = [f"{SOUND_ONLY_ROW}: 1/3·p + 2/3·p² ({p_text}; paper p = {_percent(PAPER_SOUND_ACCURACY)})", "—"]
    for mode in modes:
        cells += [_percent(theory), _percent(PAPER_SOUND_ONLY if mode == "distinct" else None)]
    lines.append(_row(cells))
    cells = [f"{CHANCE_ROW}: 1/3", "—"]
    for _mode in modes:
        cells += [_percent(baselines.chance), _percent(PAPER_CHANCE)]
    lines.append(_row(cells))
    return lines


def statistics_table(scores: list[SettingScore]) -> list[str]:
    """Per-setting details: episodes, rounds, actions per skill, invalid commands, end reasons."""
    header = ["Setting", "Complete / recorded", "Success", "Mean rounds"]
    header += [f"{skill} / ep." for skill in SKILLS] + ["Invalid command rate", "End reasons"]
    lines = [_row(header), _row(["---"] * len(header))]
    for s in scores:
        reasons = ", ".join(f"{reason} {count}" for reason, count in s.end_reasons.items())
        rounds = "—" if s.mean_rounds is None else f"{s.mean_rounds:.2f}"
        cells = [f"`{s.setting}`", f"{s.complete} / {s.episodes}", f"{s.successes}", rounds]
        cells += [f"{s.mean_actions[skill]:.2f}" for skill in SKILLS]
        cells += [_percent(s.invalid_command_rate), reasons]
        lines.append(_row(cells))
    return lines


def confusion_table(confusion: pd.DataFrame) -> list[str]:
    """Failures per setting: the target's material → the material of what was picked instead."""
    if confusion.empty:
        return ["No failed complete episodes."]
    lines = [_row(["Setting", "Failures", "Target → picked instead (episodes)"]), _row(["---"] * 3)]
    for setting, rows in confusion.groupby("setting", sort=False):
        pairs = ", ".join(
            f"{r.target_material} → {r.picked_material} ({r.episodes})" for r in rows.itertuples()
        )
        lines.append(_row([f"`{setting}`", str(rows["episodes"].sum()), pairs]))
    return lines


def render_report(
    scores: list[SettingScore], confusion: pd.DataFrame, baselines: Baselines, source: str
) -> str:
    """The whole markdown report."""
    incomplete = sum(s.incomplete for s in scores)
    parts = [
        "# Results",
        "",
        f"Scored from `{source}`. Success rates count complete episodes; intervals are Wilson 95%.",
        f"The paper ran {PAPER_EPISODES_PER_SETTING} episodes per setting with text-davinci-003 and"
        " text-ada-001; each of our agents is set beside the paper row it answers.",
        "",
        "## Success rate (the paper's Table 2 and ours)",
        "",
        *success_table(scores, baselines),
        "",
        "## Episodes per setting",
        "",
        *statistics_table(scores),
        "",
        "## Failures: target against picked material",
        "",
        *confusion_table(confusion),
        "",
    ]
    if incomplete:
        parts += [
            f"{incomplete} incomplete episode(s) are left out of the rates; re-run generate to resume.",
            "",
        ]
    return "\n".join(parts)


def _number(value: float | None) -> float | None:
    return None if value is None or math.isnan(value) else round(float(value), 6)


def metrics_document(scores: list[SettingScore], baselines: Baselines) -> dict[str, Any]:
    """The JSON document for `dvc metrics show` (no NaN: unknown values are null)."""
    settings = {}
    for s in scores:
        settings[s.setting] = {
            "success_rate": _number(s.success_rate),
            "ci_low": _number(s.ci_low),
            "ci_high": _number(s.ci_high),
            "episodes": s.episodes,
            "complete": s.complete,
            "mean_rounds": _number(s.mean_rounds),
            "invalid_command_rate": _number(s.invalid_command_rate),
            **{f"actions_{skill}": _number(s.mean_actions[skill]) for skill in SKILLS},
        }
    return {
        "baselines": {
            "chance": _number(baselines.chance),
            "sound_only_theory": _number(baselines.sound_only),
            "sound_test_accuracy": _number(baselines.sound_accuracy),
        },
        "settings": settings,
    }


def write_metrics(path: Path, scores: list[SettingScore], baselines: Baselines) -> None:
    """Write metrics/episodes.json."""
    write_atomically(path, json.dumps(metrics_document(scores, baselines), indent=2) + "\n")

"""`reports/table.md` (one success table per protocol, the paper's rows beside the paper protocol's,
bits per action) and `metrics/episodes.json`."""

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
    PAPER_ROWS,
    PAPER_SOUND_ACCURACY,
    PAPER_SOUND_ONLY,
    SOUND_ONLY_ROW,
    agent_label,
)
from eval.scores import SettingScore
from eval.stats import CHANCE_SUCCESS, SoundAccuracy
from pipeline.atomic import write_atomically
from pipeline.perception.calibration import Calibration
from pipeline.perception.information import ACTION_ROWS, mutual_information, table_bits, word_model_table
from pipeline.perception.vocabulary import DESCRIPTIONS
from pipeline.stats import wilson_interval
from pipeline.types import SKILLS, Protocol, SoundMode

PROTOCOL_TITLES = {
    Protocol.PAPER: "Paper protocol: a reproduction under the paper's conditions",
    Protocol.EXTENDED: "Extended protocol: the project's extension (not comparable with the paper's rows)",
}
PROTOCOL_NOTES = {
    Protocol.PAPER: (
        "Each object is given one Table 1 phrase per modality (weight numbers included) of the material"
        " its measured readings indicate; knocks are phrased as the paper's code does; invalid commands"
        " are replaced, not rejected. The paper's own rows are marked *paper (reported)*, with the"
        " episode counts their rates imply."
    ),
    Protocol.EXTENDED: (
        "Sentences say what the readings measure (the most specific Table 1 phrase that holds), our"
        " prompt, and invalid commands are rejected: an episode can end without a pick."
    ),
}


@dataclass(frozen=True)
class Baselines:
    """The two reference rates; the sound-only theory needs the classifier's cross-validated accuracy."""

    sound_accuracy: SoundAccuracy | None  # cross-validated p of our classifier, None when unknown

    @property
    def chance(self) -> float:
        return CHANCE_SUCCESS

    @property
    def sound_only(self) -> float | None:
        return None if self.sound_accuracy is None else self.sound_accuracy.sound_only()[0]


@dataclass(frozen=True)
class BitsRow:
    """Mutual information between material and sentence for one skill (and knock mode)."""

    label: str
    by_protocol: dict[str, float | None]  # protocol → bits measured in calibration
    word_model: float | None  # the paper's word model (Table 1 phrases drawn uniformly)


def _percent(value: float | None) -> str:
    return "—" if value is None or math.isnan(value) else f"{100 * value:.2f}%"


def _with_interval(successes: int, trials: int) -> str:
    low, high = wilson_interval(successes, trials)
    return f"{_percent(successes / trials)} [{100 * low:.1f}, {100 * high:.1f}] ({successes}/{trials})"


def _ours(score: SettingScore | None) -> str:
    if score is None or score.success_rate is None:
        return "—"
    return _with_interval(score.successes, score.complete)


def _row(cells: list[str]) -> str:
    return "| " + " | ".join(cells) + " |"


def _sound_modes(scores: list[SettingScore]) -> list[str]:
    present = list(dict.fromkeys(score.sound_mode for score in scores))
    known = [str(mode) for mode in SoundMode]
    return [m for m in known if m in present] + [m for m in present if m not in known]


def _protocols(scores: list[SettingScore]) -> list[str]:
    present = {score.protocol for score in scores}
    return [str(p) for p in Protocol if p in present] + sorted(present - {str(p) for p in Protocol})


def paper_rows(modes: list[str]) -> list[list[str]]:
    """The paper's Table 2 as rows of their own: LLMs with implied counts, the sound-only theory, chance."""
    rows = []
    for paper in PAPER_ROWS:
        cells = [f"paper: {paper.model}", "paper (reported)", "LLM (OpenAI), as the paper ran it"]
        for mode in modes:
            counts = paper.counts.get(mode)
            cells.append(_with_interval(*counts) if counts else "—")
        rows.append(cells)
    theory = f"1/3·p + 2/3·p² at the paper's p = {_percent(PAPER_SOUND_ACCURACY)}"
    rows.append(
        [f"paper: {SOUND_ONLY_ROW}", "paper (theory)", theory]
        + [_percent(PAPER_SOUND_ONLY if mode == "distinct" else None) for mode in modes]
    )
    rows.append([f"paper: {CHANCE_ROW}", "paper (theory)", "1/3"] + [_percent(PAPER_CHANCE) for _ in modes])
    return rows


def protocol_table(
    protocol: str, scores: list[SettingScore], baselines: Baselines, modes: list[str]
) -> list[str]:
    """One protocol's success table: our agents (and, for the paper protocol, the paper's rows)."""
    header = ["Row", "Source", "What it is", *(f"{mode} (95% CI, successes/n)" for mode in modes)]
    lines = [_row(header), _row(["---"] * len(header))]
    if protocol == Protocol.PAPER:
        lines += [_row(cells) for cells in paper_rows(modes)]
    ours = [s for s in scores if s.protocol == protocol]
    by_key = {(s.agent, s.sound_mode): s for s in ours}
    source = f"ours, {protocol} protocol"
    for agent in dict.fromkeys(s.agent for s in ours):
        cells = [f"`{agent}`", source, agent_label(agent)]
        lines.append(_row(cells + [_ours(by_key.get((agent, mode))) for mode in modes]))
    accuracy = baselines.sound_accuracy
    if accuracy is None:
        p_text, theory = "unknown p", _percent(None)
    else:
        rate, low, high = accuracy.sound_only()
        p_text = (
            f"cross-validated p = {_percent(accuracy.p)} "
            f"[{100 * accuracy.ci_low:.1f}, {100 * accuracy.ci_high:.1f}]"
        )
        theory = f"{_percent(rate)} [{100 * low:.1f}, {100 * high:.1f}]"
    lines.append(
        _row(
            [SOUND_ONLY_ROW, "ours (theory)", f"1/3·p + 2/3·p² at our classifier's {p_text}"]
            + [theory if mode == "distinct" else _percent(None) for mode in modes]
        )
    )
    lines.append(_row([CHANCE_ROW, "theory", "1/3"] + [_percent(baselines.chance) for _ in modes]))
    return lines


def bits_rows(calibration: Calibration | None) -> list[BitsRow]:
    """Bits per action for each skill (and knock mode), per protocol, from the calibration's counts
    (None: no calibration, only the paper's word model)."""
    sentences = calibration.sentences if calibration is not None else {}
    materials = calibration.materials if calibration is not None else list(DESCRIPTIONS)
    rows = []
    for skill, table, modality in ACTION_ROWS:
        label = f"{skill} ({table})" if table else skill
        measured = {str(p): table_bits(sentences.get(str(p), {}), materials, skill, table) for p in Protocol}
        theory = (
            None if modality is None else mutual_information(word_model_table(modality), list(DESCRIPTIONS))
        )
        rows.append(BitsRow(label, measured, theory))
    return rows


def _bits(value: float | None) -> str:
    return "—" if value is None else f"{value:.2f}"


def bits_table(rows: list[BitsRow]) -> list[str]:
    """Mutual information material ↔ sentence per skill: both protocols and the paper's word model."""
    header = ["Action", *(f"{p} protocol (bits)" for p in Protocol), "paper's word model, Table 1 (bits)"]
    lines = [_row(header), _row(["---"] * len(header))]
    for row in rows:
        cells = [row.label, *(_bits(row.by_protocol.get(str(p))) for p in Protocol), _bits(row.word_model)]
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
    scores: list[SettingScore],
    confusion: pd.DataFrame,
    baselines: Baselines,
    source: str,
    bits: list[BitsRow],
) -> str:
    """The whole markdown report."""
    incomplete = sum(s.incomplete for s in scores)
    modes = _sound_modes(scores)
    parts = [
        "# Results",
        "",
        f"Scored from `{source}`. Success rates count complete episodes; intervals are Wilson 95%.",
        f"The paper ran {PAPER_EPISODES_PER_SETTING} scenarios per setting with text-davinci-003 and"
        " text-ada-001; its rates imply the counts shown. Every row says what it is: the paper's"
        " reported rows, our agents under the paper's protocol, and our agents under the project's"
        " extended protocol (docs/protocols.md).",
        "",
    ]
    for protocol in _protocols(scores):
        parts += [f"## {PROTOCOL_TITLES.get(Protocol(protocol), protocol)}", ""]
        parts += [PROTOCOL_NOTES[Protocol(protocol)], ""]
        parts += [*protocol_table(protocol, scores, baselines, modes), ""]
    parts += [
        "## Bits per action",
        "",
        "Mutual information between an object's material and the sentence one action says about it"
        f" (uniform prior over the materials; at most log2 5 = {math.log2(5):.2f} bits), from the"
        " calibration's sentence counts (`models/perception.json`), beside the paper's word model.",
        "",
        *bits_table(bits),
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


def metrics_document(scores: list[SettingScore], baselines: Baselines, bits: list[BitsRow]) -> dict[str, Any]:
    """The JSON document for `dvc metrics show` (no NaN: unknown values are null)."""
    settings = {}
    for s in scores:
        settings[s.setting] = {
            "protocol": s.protocol,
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
            "sound_cv_accuracy": _number(baselines.sound_accuracy.p if baselines.sound_accuracy else None),
            "sound_cv_ci_low": _number(baselines.sound_accuracy.ci_low if baselines.sound_accuracy else None),
            "sound_cv_ci_high": _number(
                baselines.sound_accuracy.ci_high if baselines.sound_accuracy else None
            ),
        },
        "bits_per_action": {
            row.label: {
                **{p: _number(v) for p, v in row.by_protocol.items()},
                "word_model": _number(row.word_model),
            }
            for row in bits
        },
        "settings": settings,
    }


def write_metrics(path: Path, scores: list[SettingScore], baselines: Baselines, bits: list[BitsRow]) -> None:
    """Write metrics/episodes.json."""
    write_atomically(path, json.dumps(metrics_document(scores, baselines, bits), indent=2) + "\n")

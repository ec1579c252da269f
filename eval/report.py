"""`reports/table.md` (one success table per protocol, the paper's rows beside the paper protocol's,
bits per action) and `metrics/episodes.json`."""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from eval.paper import (
    CHANCE_ROW,
    IMPLIED_EPISODES,
    PAPER_CHANCE,
    PAPER_EPISODES_PER_SETTING,
    PAPER_ROWS,
    PAPER_SOUND_ACCURACY,
    PAPER_SOUND_ONLY,
    SOUND_ONLY_ROW,
    agent_label,
    base_agent,
)
from eval.scores import SettingScore
from eval.stats import CHANCE_SUCCESS, SoundAccuracy
from eval.wording import WordingUse
from pipeline.agent.prompt import PromptTemplate
from pipeline.atomic import write_atomically
from pipeline.params import ProtocolsParams
from pipeline.perception.calibration import Calibration
from pipeline.perception.information import ACTION_ROWS, mutual_information, word_model_table
from pipeline.perception.likelihood import SentenceLikelihood
from pipeline.perception.vocabulary import DESCRIPTIONS
from pipeline.protocols import protocol_rules
from pipeline.protocols.paper import OFFICIAL_PROMPT
from pipeline.stats import wilson_interval
from pipeline.types import SKILLS, PaperSoundWords, Protocol, SoundMode

NO_PROMPT = hashlib.sha256(b"").hexdigest()  # what a planner (which reads no prompt) records
COMPLETION = "completion"  # the code's set-up: the prompt as completion text (openai.Completion)
OWN_SETUP_TITLE = "Under the paper's environment rules, in a set-up of our own (an extension)"
OWN_SETUP_NOTE = (
    "These agents run under the paper protocol's rules (lines, command handling, sentences, clips) but"
    " do not read the official prompt as completion text, as the code's agents do: an agent in chat"
    " mode reads it as chat messages (the mode is in its label); a fine-tuned agent reads the one-line"
    " system message it was trained with, in ChatML, and was trained on our own logs (successful"
    " `bayes` demonstrations). They are not a reproduction of the paper's rows."
)
SOUND_RULE_EXTENSION = "our extension"  # the paper defines its sound-only rule for distinct sentences only
INVALID_RATE_NOTE = (
    "Invalid command rate: invalid lines ÷ command lines, over complete episodes. A command line is an"
    " agent line the protocol reads as a command. Under `paper` that is a line with ` robot.` (a line"
    " without it is passed over, not counted), and it is invalid when its target names no object (it is"
    " then run on a random one; the forced pick after five is not counted). Under `extended` and the"
    " held-out wording every line is a command line, invalid when it is rejected."
)


@dataclass(frozen=True)
class Baselines:
    """The two reference rates; the sound-only theory needs the classifier's test accuracy."""

    sound_accuracy: SoundAccuracy | None  # p of our classifier on the test clips, None when unknown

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


def _implied(counts: list[tuple[int, int]]) -> str:
    """A printed rate with the interval of the fewest episodes that give it, and its other counts."""
    if not counts:
        return "—"
    (successes, trials), *others = counts
    low, high = wilson_interval(successes, trials)
    also = f"; also {', '.join(f'{k}/{n}' for k, n in others)}" if others else ""
    interval = f"[{100 * low:.1f}, {100 * high:.1f}]"
    return f"{_percent(successes / trials)} {interval} ({successes}/{trials} inferred{also})"


def paper_rows(modes: list[str]) -> list[list[str]]:
    """The paper's Table 2 as rows of their own: LLMs with inferred counts, the sound-only theory, chance."""
    rows = []
    for paper in PAPER_ROWS:
        cells = [f"paper: {paper.model}", "paper (reported)", "LLM (OpenAI), as the paper ran it"]
        cells += [_implied(paper.counts(mode)) for mode in modes]
        rows.append(cells)
    theory = f"1/3·p + 2/3·p² at the paper's p = {_percent(PAPER_SOUND_ACCURACY)}"
    rows.append(
        [f"paper: {SOUND_ONLY_ROW}", "paper (theory)", theory]
        + [_percent(PAPER_SOUND_ONLY if mode == "distinct" else None) for mode in modes]
    )
    rows.append([f"paper: {CHANCE_ROW}", "paper (theory)", "1/3"] + [_percent(PAPER_CHANCE) for _ in modes])
    return rows


def official_prompt_hash() -> str:
    """The sha256 the paper protocol's official prompt (prompts.txt verbatim) is recorded with."""
    return PromptTemplate.load(OFFICIAL_PROMPT).sha256


def reads_no_prompt(score: SettingScore) -> bool:
    """A planner's row (or one indexed before prompts were recorded)."""
    return score.prompt_hash in ("", NO_PROMPT)


def own_setup(score: SettingScore) -> bool:
    """A paper-protocol agent not in the paper's set-up: one that read another prompt than the official
    one, or read it otherwise than as completion text (planners read none, and are in it)."""
    if score.protocol != Protocol.PAPER or reads_no_prompt(score):
        return False
    return score.prompt_hash != official_prompt_hash() or score.llm_mode != COMPLETION


def setup_label(score: SettingScore) -> str:
    """How an own-set-up row read its prompt: 'official prompt, chat mode' or 'chat mode'."""
    mode = f"{score.llm_mode or 'unrecorded'} mode"
    return f"official prompt, {mode}" if score.prompt_hash == official_prompt_hash() else mode


def _header(modes: list[str]) -> list[str]:
    header = ["Row", "Source", "What it is", *(f"{mode} (95% CI, successes/n)" for mode in modes)]
    return [_row(header), _row(["---"] * len(header))]


def _cell(score: SettingScore | None) -> str:
    """A row's cell; the sound-only rule's indistinct cell under the paper protocol says it is ours."""
    cell = _ours(score)
    extension = (
        score is not None
        and score.protocol == Protocol.PAPER
        and base_agent(score.agent) == "sound_rule"
        and score.sound_mode == SoundMode.INDISTINCT
    )
    return f"{cell}, {SOUND_RULE_EXTENSION}" if extension and cell != "—" else cell


def _agent_rows(ours: list[SettingScore], source: str, modes: list[str], fine_tuned: str | None) -> list[str]:
    by_key = {(s.agent, s.sound_mode): s for s in ours}
    lines = []
    for agent in dict.fromkeys(s.agent for s in ours):
        label = agent_label(agent, fine_tuned)
        rows = [s for s in ours if s.agent == agent]
        if any(s.sound_words == PaperSoundWords.TABLE1 for s in rows):
            label += "; knock adjectives of the paper's Table 1 (an option, not the code's)"
        if any(own_setup(s) for s in rows):
            label += "; " + ", ".join(dict.fromkeys(setup_label(s) for s in rows))
        lines.append(
            _row([f"`{agent}`", source, label] + [_cell(by_key.get((agent, mode))) for mode in modes])
        )
    return lines


def own_setup_table(scores: list[SettingScore], modes: list[str], fine_tuned: str | None) -> list[str]:
    """The paper protocol's agents in a set-up of their own (`own_setup`), in a table of their own."""
    ours = [s for s in scores if own_setup(s)]
    if not ours:
        return []
    return _header(modes) + _agent_rows(ours, "ours, paper environment rules, own set-up", modes, fine_tuned)


def protocol_table(
    protocol: str,
    scores: list[SettingScore],
    baselines: Baselines,
    modes: list[str],
    fine_tuned: str | None,
) -> list[str]:
    """One protocol's success table: our agents (and, for the paper protocol, the paper's rows; its
    agents in a set-up of their own are left to `own_setup_table`). `fine_tuned`: how the
    `finetuned` agent was trained (`eval.paper.fine_tuned_training`)."""
    lines = _header(modes)
    if protocol == Protocol.PAPER:
        lines += [_row(cells) for cells in paper_rows(modes)]
    ours = [s for s in scores if s.protocol == protocol and not own_setup(s)]
    lines += _agent_rows(ours, f"ours, {protocol} protocol", modes, fine_tuned)
    accuracy = baselines.sound_accuracy
    if accuracy is None:
        p_text, theory = "unknown p", _percent(None)
    else:
        rate, low, high = accuracy.sound_only()
        p_text = (
            f"p on the test clips = {_percent(accuracy.p)} ({accuracy.correct}/{accuracy.clips}) "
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


def _likelihoods(calibration: Calibration | None) -> dict[str, SentenceLikelihood | None]:
    """Each protocol's sentence likelihood from the calibration (None where it counts none); a protocol
    with no sentences of its own to count (`paraphrased`: the extended ones reworded) has none."""
    found: dict[str, SentenceLikelihood | None] = {}
    for protocol in Protocol:
        rules = protocol_rules(protocol, ProtocolsParams())
        if not rules.sentences.counted_tables:
            continue
        try:
            found[str(protocol)] = (
                None
                if calibration is None
                else SentenceLikelihood.of_protocol(calibration, protocol, rules.sentences)
            )
        except ValueError:  # a calibration made before the protocol existed
            found[str(protocol)] = None
    return found


def _table_bits(likelihood: SentenceLikelihood | None, skill: str, table: str | None) -> float | None:
    """Bits of one skill's table (`table` None: the skill's only table); None when there is none."""
    if likelihood is None:
        return None
    tables = likelihood.tables.get(skill, {})
    chosen = tables.get(table) if table else (next(iter(tables.values())) if len(tables) == 1 else None)
    return None if chosen is None else mutual_information(chosen, likelihood.materials)


def bits_rows(calibration: Calibration | None) -> list[BitsRow]:
    """Bits per action for each skill (and knock mode), per protocol: from the calibration's counts,
    or the protocol's own rules where it fixes the sentences (None: no calibration, only the paper's
    word model)."""
    likelihoods = _likelihoods(calibration)
    rows = []
    for skill, table, modality in ACTION_ROWS:
        label = f"{skill} ({table})" if table else skill
        measured = {name: _table_bits(likelihood, skill, table) for name, likelihood in likelihoods.items()}
        theory = (
            None if modality is None else mutual_information(word_model_table(modality), list(DESCRIPTIONS))
        )
        rows.append(BitsRow(label, measured, theory))
    return rows


def _bits(value: float | None) -> str:
    return "—" if value is None else f"{value:.2f}"


def bits_table(rows: list[BitsRow]) -> list[str]:
    """Mutual information material ↔ sentence per skill: each protocol with sentences of its own, and
    the paper's word model."""
    protocols = list(dict.fromkeys(p for row in rows for p in row.by_protocol))
    header = ["Action", *(f"{p} protocol (bits)" for p in protocols), "paper's word model, Table 1 (bits)"]
    lines = [_row(header), _row(["---"] * len(header))]
    for row in rows:
        cells = [row.label, *(_bits(row.by_protocol.get(p)) for p in protocols), _bits(row.word_model)]
        lines.append(_row(cells))
    return lines


def statistics_table(scores: list[SettingScore]) -> list[str]:
    """Per-setting details: episodes, rounds, actions per skill, invalid commands, end reasons."""
    header = ["Setting", "Complete / recorded", "Success", "Mean rounds"]
    header += [f"{skill} / ep." for skill in SKILLS] + ["Invalid lines / command lines", "End reasons"]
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
    fine_tuned: str | None = None,
    wording: list[WordingUse] | None = None,
    duplicates: int = 0,
) -> str:
    """The whole markdown report; `fine_tuned` says how the `finetuned` agent was trained, `wording`
    which paraphrase tables the held-out-wording episodes were reworded by, `duplicates` how many
    recordings repeated an episode id and were left out."""
    incomplete = sum(s.incomplete for s in scores)
    modes = _sound_modes(scores)
    parts = [
        "# Results",
        "",
        f"Scored from `{source}`. Success rates count complete episodes; intervals are Wilson 95%.",
        f"The paper ran {PAPER_EPISODES_PER_SETTING} scenarios per setting with text-davinci-003 and"
        " text-ada-001. Every row says what it is: the paper's reported rows, our agents under the"
        " paper protocol in the paper's set-up, agents in a set-up of our own under its environment"
        " rules, our agents under the project's extended protocol, and under the extended protocol in"
        " held-out wording, paraphrased sentences no agent was trained on (docs/protocols.md).",
        "",
    ]
    for protocol in _protocols(scores):
        rules = protocol_rules(protocol, ProtocolsParams())
        parts += [f"## {rules.title}", "", rules.summary, ""]
        parts += [*protocol_table(protocol, scores, baselines, modes, fine_tuned), ""]
        if protocol == Protocol.PARAPHRASED:
            parts += [use.sentence() for use in wording or []] + ([""] if wording else [])
        if protocol == Protocol.PAPER:
            parts += [
                "The paper prints rates, not counts: the counts of its rows are inferred (every k/n with"
                f" {IMPLIED_EPISODES[0]} to {IMPLIED_EPISODES[1]} episodes that gives the printed rate; the"
                " interval is that of the fewest episodes, the widest). 48/53 exceeds the"
                f" {PAPER_EPISODES_PER_SETTING} scenarios per setting the paper says it ran.",
                "",
            ]
            own = own_setup_table(scores, modes, fine_tuned)
            if own:
                parts += [f"### {OWN_SETUP_TITLE}", "", OWN_SETUP_NOTE, "", *own, ""]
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
        INVALID_RATE_NOTE,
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
    if duplicates:
        parts += [
            f"{duplicates} recording(s) repeat the episode id of one already counted (a copy under"
            " another name) and are left out: each episode counts once.",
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
    accuracy = baselines.sound_accuracy
    return {
        "baselines": {
            "chance": _number(baselines.chance),
            "sound_only_theory": _number(baselines.sound_only),
            "sound_test_accuracy": _number(accuracy.p if accuracy else None),
            "sound_test_ci_low": _number(accuracy.ci_low if accuracy else None),
            "sound_test_ci_high": _number(accuracy.ci_high if accuracy else None),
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

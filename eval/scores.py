"""Per-setting scores computed from the episode index (one row per recorded episode)."""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from pipeline.stats import wilson_interval
from pipeline.types import SKILLS, EpisodeOutcome

ACTION_COLUMNS = tuple(f"actions_{skill}" for skill in SKILLS)
REQUIRED_COLUMNS = (
    "episode_id",
    "setting",
    "agent",
    "sound_mode",
    "seed",
    "success",
    "complete",
    "rounds",
    "invalid_commands",
    "target_material",
    "picked_material",
    "end_reason",
    "error",
    *ACTION_COLUMNS,
)
NOTHING_PICKED = "nothing"
UNLABELLED_PROTOCOL = "extended"  # recordings from before protocols existed ran today's extended one


@dataclass(frozen=True)
class SettingScore:
    """Scores of one setting (protocol × agent × sound mode); rates count complete episodes only."""

    setting: str
    protocol: str
    agent: str
    sound_mode: str
    episodes: int  # recorded, complete or not
    complete: int
    successes: int
    success_rate: float | None  # None when no episode completed
    ci_low: float | None
    ci_high: float | None
    mean_rounds: float | None
    mean_actions: dict[str, float]  # skill → mean uses per complete episode
    invalid_commands: int
    command_lines: int | None  # the agent's lines read as commands (None: some were not counted)
    end_reasons: dict[str, int]
    prompt_hash: str = ""  # sha256 of the prompt the agent read ("" when the index predates it)
    sound_words: str = ""  # the paper protocol's knock adjectives (official | table1)
    llm_mode: str = ""  # how an LLM agent read its prompt: completion | chat ("": a planner, or not recorded)

    @property
    def incomplete(self) -> int:
        return self.episodes - self.complete

    @property
    def invalid_command_rate(self) -> float | None:
        """Invalid lines ÷ command lines: the share of the agent's lines read as commands (executed,
        substituted or rejected; not the paper protocol's lines without ` robot.`) whose command was
        invalid, over complete episodes (None when there is none or they were not counted)."""
        return self.invalid_commands / self.command_lines if self.command_lines else None


def check_index(episodes: pd.DataFrame, source: str) -> None:
    """Refuse an index that lacks a column the scores need, naming the source and the columns."""
    missing = [column for column in REQUIRED_COLUMNS if column not in episodes.columns]
    if missing:
        raise ValueError(f"episode index {source} lacks column(s) {', '.join(missing)}")


def score_setting(rows: pd.DataFrame) -> SettingScore:
    """Scores of the rows of one setting."""
    complete = rows[rows["complete"].astype(bool)]
    successes = int(complete["success"].astype(bool).sum())
    trials = len(complete)
    low, high = wilson_interval(successes, trials) if trials else (None, None)
    invalid = int(complete["invalid_commands"].sum())
    lines = complete.get("command_lines")  # an older index lacks it
    command_lines = None if lines is None or lines.isna().any() else int(lines.sum())
    first = rows.iloc[0]
    return SettingScore(
        setting=str(first["setting"]),
        protocol=str(first["protocol"]) if "protocol" in rows else UNLABELLED_PROTOCOL,
        agent=str(first["agent"]),
        sound_mode=str(first["sound_mode"]),
        episodes=len(rows),
        complete=trials,
        successes=successes,
        success_rate=successes / trials if trials else None,
        ci_low=low,
        ci_high=high,
        mean_rounds=float(complete["rounds"].mean()) if trials else None,
        mean_actions={
            skill: float(complete[f"actions_{skill}"].mean()) if trials else 0.0 for skill in SKILLS
        },
        invalid_commands=invalid,
        command_lines=command_lines,
        end_reasons={str(k): int(v) for k, v in rows["end_reason"].value_counts().sort_index().items()},
        prompt_hash=str(first.get("prompt_hash", "") or ""),
        sound_words=str(first.get("sound_words", "") or ""),
        llm_mode=str(first.get("llm_mode", "") or ""),
    )


def score_outcomes(
    setting: str, protocol: str, agent: str, sound_mode: str, outcomes: list[EpisodeOutcome]
) -> SettingScore:
    """The scores of one setting's outcomes before any was recorded, counted as the report counts
    the recordings (complete episodes only; benchmarks use this)."""
    rows = [
        {
            "episode_id": f"{setting}-{index}",
            "setting": setting,
            "protocol": protocol,
            "agent": agent,
            "sound_mode": sound_mode,
            "seed": index,
            "success": outcome.success,
            "complete": outcome.complete,
            "rounds": outcome.rounds,
            "invalid_commands": outcome.invalid_commands,
            "command_lines": outcome.command_lines,
            "end_reason": str(outcome.end_reason),
            "error": outcome.error,
            **{f"actions_{skill}": outcome.actions.get(skill, 0) for skill in SKILLS},
        }
        for index, outcome in enumerate(outcomes)
    ]
    return score_setting(pd.DataFrame(rows))


def score_settings(episodes: pd.DataFrame, order: list[str] | None = None) -> list[SettingScore]:
    """One score per setting, in `order` where given (others after it, sorted by name)."""
    names = list(dict.fromkeys(str(s) for s in episodes["setting"]))
    rank = {name: i for i, name in enumerate(order or [])}
    names.sort(key=lambda name: (rank.get(name, len(rank)), name))
    return [score_setting(episodes[episodes["setting"] == name]) for name in names]


def failure_confusion(episodes: pd.DataFrame) -> pd.DataFrame:
    """What was picked instead of the target on failed complete episodes.

    Columns: setting, target_material, picked_material ('nothing' when no object was picked),
    episodes (count), sorted by setting then count.
    """
    failed = episodes[episodes["complete"].astype(bool) & ~episodes["success"].astype(bool)]
    picked = failed["picked_material"].where(failed["picked_material"].notna(), NOTHING_PICKED)
    table = (
        failed.assign(picked_material=picked)
        .groupby(["setting", "target_material", "picked_material"], sort=True)
        .size()
        .rename("episodes")
        .reset_index()
    )
    return table.sort_values(["setting", "episodes"], ascending=[True, False], kind="stable").reset_index(
        drop=True
    )

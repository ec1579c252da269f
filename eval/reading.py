"""What the agent read: the gist its notes give of each feedback sentence, against the gist of the
sentence it stands for.

Under the extended protocol `bayes`, and an agent fine-tuned on it, write before each command the
gist of the last sentence in canonical words (`pipeline.agent.planners.gist`: `light: plastic no
two > robot.…`). In a `paraphrased` episode that sentence was a table's paraphrase of a canonical
one, so the note shows whether the agent read wording it never saw, apart from what it then
decided. A reading is right when its gist is the canonical sentence's, or names the same materials
(fibre's `lightweight` and `underweight`).

    .venv/bin/python -m eval.reading [--index index]   # per sentence: read right / read
"""

from __future__ import annotations

import argparse
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from pipeline.agent.planners.gist import evidence_gist, gist_materials, note_gist
from pipeline.digests import file_sha256
from pipeline.protocols.paraphrased import Paraphrases
from pipeline.types import Protocol


@dataclass(frozen=True)
class Reading:
    """One feedback sentence and the gist the agent's next line gave of it."""

    said: str  # the sentence as the agent read it
    meant: str  # the gist of the canonical sentence it stands for
    read: str  # the gist of the agent's note ("": its line gave none)

    @property
    def right(self) -> bool:
        named = gist_materials(self.meant)
        return self.read == self.meant or (bool(named) and gist_materials(self.read) == named)


def episode_readings(turns: Iterable[tuple[str, str]], canonical: Callable[[str], str]) -> list[Reading]:
    """The readings of one episode's `(speaker, text)` turns, in order: each feedback sentence with a
    gist, and the agent line that follows it. `canonical` gives the sentence a feedback stands for."""
    readings = []
    previous: tuple[str, str] | None = None
    for speaker, text in turns:
        if previous is not None and previous[0] == "feedback" and speaker == "ai":
            meant = evidence_gist(canonical(previous[1]))
            if meant:
                readings.append(Reading(previous[1], meant, note_gist(text)))
        previous = (speaker, text)
    return readings


TablesRead = dict[tuple[str, str], Paraphrases | None]  # (path, sha256) → the table read backwards


def canonical_of(episode: pd.Series, tables: TablesRead) -> Callable[[str], str] | None:
    """How to turn the feedback of a recorded `episode` back into the canonical wording: the identity
    under the extended protocol, its paraphrase table read backwards under `paraphrased` (None when
    that file has gone or no longer has the bytes the episode was reworded by, or the protocol is
    another). `tables` keeps each table read once."""
    if episode["protocol"] == str(Protocol.EXTENDED):
        return lambda sentence: sentence
    if episode["protocol"] != str(Protocol.PARAPHRASED):
        return None
    key = (str(episode.get("wording_table") or ""), str(episode["wording_table_sha256"]))
    if key not in tables:
        path = Path(key[0])
        same = bool(key[0]) and path.is_file() and file_sha256(path) == key[1]
        tables[key] = Paraphrases.load(path).inverted() if same else None
    backwards = tables[key]
    return None if backwards is None else backwards.paraphrase


def setting_readings(episodes: pd.DataFrame, turns: pd.DataFrame) -> dict[str, list[Reading]]:
    """Every setting's readings: the settings whose agent writes gists (not a planner without notes)
    and whose wording can be traced back."""
    found: dict[str, list[Reading]] = {}
    tables: TablesRead = {}
    by_episode = {episode_id: group for episode_id, group in turns.groupby("episode_id", sort=False)}
    for _, episode in episodes.iterrows():
        canonical = canonical_of(episode, tables)
        group = by_episode.get(episode["episode_id"])
        if canonical is None or group is None:
            continue
        ordered = group.sort_values(["round", "sim_time"], kind="stable")
        readings = episode_readings(zip(ordered["speaker"], ordered["text"], strict=True), canonical)
        found.setdefault(episode["setting"], []).extend(readings)
    return {setting: readings for setting, readings in found.items() if any(r.read for r in readings)}


def reading_rows(readings: list[Reading]) -> list[str]:
    """A markdown table: per sentence said, how often it was read right, and the wrong gists."""
    rows = ["| sentence read | stands for | read right | wrong readings |", "|---|---|---|---|"]
    by_said: dict[str, list[Reading]] = {}
    for reading in readings:
        by_said.setdefault(reading.said, []).append(reading)
    for said, group in sorted(by_said.items()):
        wrong = Counter(r.read or "(no gist)" for r in group if not r.right)
        shown = ", ".join(f"`{gist}` {count}" for gist, count in wrong.most_common())
        right = sum(r.right for r in group)
        rows.append(f"| {said} | `{group[0].meant}` | {right}/{len(group)} | {shown or '—'} |")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--index", type=Path, default=Path("index"), help="the `matcha index` tables' folder")
    args = parser.parse_args()
    tables = [args.index / "episodes.parquet", args.index / "turns.parquet"]
    for table in tables:
        if not table.is_file():
            raise SystemExit(f"{table} not found: `matcha index` writes it (stage index)")
    episodes, turns = map(pd.read_parquet, tables)
    found = setting_readings(episodes, turns)
    if not found:
        raise SystemExit(f"{args.index}: no extended or paraphrased episode with gist notes")
    for setting, readings in sorted(found.items()):
        right = sum(r.right for r in readings)
        print(f"\n{setting}: {right} of {len(readings)} sentences read right\n")
        print("\n".join(reading_rows(readings)))


if __name__ == "__main__":
    main()

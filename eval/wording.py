"""Which paraphrase table the held-out-wording episodes were reworded by, and how much of it they said.

Every `paraphrased` recording names its table and the file's sha256 (`wording_table` in the
episode metadata, and in the index); the index lists the distinct feedback sentences each episode
said (`feedback_said`). Where the table is still the file the episodes read (same sha256), those
sentences are matched back to its rows.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from pipeline.digests import file_sha256
from pipeline.protocols.paraphrased import Paraphrases
from pipeline.types import Protocol

SHOWN_DIGEST = 12  # hex digits of a table's sha256 shown in the report


@dataclass(frozen=True)
class WordingUse:
    """One paraphrase table as the `paraphrased` episodes of `settings` used it."""

    table: str  # its path, as recorded
    sha256: str
    settings: tuple[str, ...]
    sentences_said: int  # distinct feedback sentences (numbers included)
    rows: int | None = None  # rows of the table; None: the file is gone or changed since
    rows_said: int | None = None  # rows whose paraphrase the episodes said

    def sentence(self) -> str:
        """What the report says of it under the held-out-wording table."""
        digest = self.sha256[:SHOWN_DIGEST]
        settings = ", ".join(f"`{setting}`" for setting in self.settings)
        if self.rows is None:
            return (
                f"Reworded by `{self.table}` (sha256 `{digest}…`; the file has changed or gone since): "
                f"{settings} said {self.sentences_said} distinct sentences."
            )
        return (
            f"Reworded by `{self.table}` (sha256 `{digest}…`): {settings} said {self.rows_said} of its"
            f" {self.rows} sentences ({self.sentences_said} distinct sentences, numbers included)."
        )


def wording_uses(episodes: pd.DataFrame) -> list[WordingUse]:
    """The paraphrase tables of the `paraphrased` episodes (none in an index made before they were
    recorded), with what the episodes said of each."""
    if "wording_table" not in episodes.columns:
        return []
    reworded = episodes[
        (episodes["protocol"] == str(Protocol.PARAPHRASED)) & (episodes["wording_table"] != "")
    ]
    uses = []
    for (table, sha256), group in reworded.groupby(["wording_table", "wording_table_sha256"], sort=True):
        said = {text for texts in group["feedback_said"] for text in texts}
        settings = tuple(dict.fromkeys(group["setting"]))
        path = Path(table)
        if not path.is_file() or file_sha256(path) != sha256:
            uses.append(WordingUse(table, sha256, settings, len(said)))
            continue
        wording = Paraphrases.load(path)
        uses.append(
            WordingUse(table, sha256, settings, len(said), len(wording.rows), len(wording.rows_said(said)))
        )
    return uses

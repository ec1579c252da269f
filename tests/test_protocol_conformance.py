"""docs/protocols.md's conformance table of the paper protocol: every rule has a status and names
tests that exist, and the report's paper table claims "the authors' code, rule by rule" only while
no rule differs from the code."""

from __future__ import annotations

import re
from pathlib import Path

from pipeline.protocols import PAPER_TITLE

DOCS = Path(__file__).resolve().parent.parent / "docs" / "protocols.md"
TESTS = Path(__file__).resolve().parent
TABLE_HEADING = "## `paper`: the authors' code, rule by rule"
HEADER = "| # | rule | reference | project | test (`tests/…`) | status |"
KEPT = ("holds", "ours", "deviation")  # statuses under which the code's rules are kept (see the table)
CLAIM = "rule by rule"


def conformance_rows() -> list[dict[str, str]]:
    """The rows of the conformance table, by column."""
    text = DOCS.read_text(encoding="utf-8")
    table = text[text.index(HEADER, text.index(TABLE_HEADING)) :].split("\n\n", 1)[0].splitlines()
    columns = [c.strip() for c in table[0].strip("|").split(" | ")]
    rows = []
    for line in table[2:]:
        cells = [
            c.strip() for c in re.split(r"(?<!\\) \| ", line.strip().removeprefix("| ").removesuffix(" |"))
        ]
        assert len(cells) == len(columns), f"docs/protocols.md: row {cells[0]} has {len(cells)} cells"
        rows.append(dict(zip(columns, cells, strict=True)))
    return rows


def named_tests(cell: str) -> list[tuple[str, str | None]]:
    """(test file, test function or None) for each `file.py::name`, `::name` (of the file named last)
    and `file.py` a test cell names."""
    named, current = [], None
    for reference in re.findall(r"`([^`]+)`", cell):
        file, _, function = reference.partition("::")
        current = file or current
        named.append((str(current), function or None))
    return named


def test_every_rule_has_a_status_and_names_tests_that_exist() -> None:
    rows = conformance_rows()
    assert [row["#"] for row in rows] == [str(n) for n in range(1, len(rows) + 1)]
    for row in rows:
        assert row["status"].split(":")[0] in (*KEPT, "differs"), f"rule {row['#']}: status {row['status']!r}"
        tests = named_tests(row["test (`tests/…`)"])
        assert tests, f"rule {row['#']} names no test"
        for file, function in tests:
            source = (TESTS / file).read_text(encoding="utf-8")
            assert function is None or f"def {function}(" in source, f"rule {row['#']}: {file}::{function}"


def test_the_paper_title_claims_the_codes_rules_only_while_no_rule_differs() -> None:
    differing = [row["#"] for row in conformance_rows() if row["status"].split(":")[0] not in KEPT]
    assert (CLAIM in PAPER_TITLE) == (not differing), f"rules {differing} differ; title {PAPER_TITLE!r}"

"""Regenerate the results tables in the README from `reports/table.md`.

    python -m eval.readme [--readme README.md] [--report reports/table.md]

Everything between the lines `<!-- results:begin -->` and `<!-- results:end -->` is replaced by the
report, without its title and with its headings moved one level down (under `## Results`); the
prose around the markers stays as written.
"""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from pipeline.atomic import write_atomically
from pipeline.paths import REPORT

BEGIN = "<!-- results:begin -->"
END = "<!-- results:end -->"


def demoted(report: str) -> str:
    """The report without its `# ` title, every other heading one level deeper."""
    lines = report.strip().splitlines()
    if lines and lines[0].startswith("# "):
        lines = lines[1:]
    return "\n".join(re.sub(r"^(#+) ", r"#\1 ", line) for line in lines).strip()


def with_results(readme: str, report: str, source: str = "README") -> str:
    """`readme` with the text between the result markers replaced by `report`."""
    start, end = readme.find(BEGIN), readme.find(END)
    if start < 0 or end < start:
        raise ValueError(
            f"{source} has no '{BEGIN}' ... '{END}' block; add the two lines where the tables go"
        )
    return readme[: start + len(BEGIN)] + "\n" + demoted(report) + "\n" + readme[end:]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Rebuild the README's results tables from the report.")
    parser.add_argument("--readme", type=Path, default=Path("README.md"))
    parser.add_argument("--report", type=Path, default=REPORT)
    args = parser.parse_args(argv)
    for path in (args.readme, args.report):
        if not path.is_file():
            parser.error(f"{path} not found")
    try:
        text = with_results(args.readme.read_text(), args.report.read_text(), str(args.readme))
    except ValueError as error:
        parser.error(str(error))
    write_atomically(args.readme, text)
    print(f"rebuilt the results in {args.readme} from {args.report}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

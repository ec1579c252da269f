"""What the agent reads from one sentence, in a minute: its next note in fixed opening contexts.

    python -m benchmarks.reading_check                                 # models/agent; the three tables
    python -m benchmarks.reading_check --agent DIR --contexts 10 --table my_table.tsv

Each sentence is put after the opening command of fixed validation conversations of the export
(`datasets/demonstrations/val.jsonl`, the first ones whose opening command weighs, touches or
knocks as the sentence needs), and the agent's merged `agent.gguf` writes its next line greedily
through the `finetuned` agent's llama.cpp backend, as in an episode:
- a table's paraphrases, in the extended protocol's contexts: read right when the note's gist is
  the canonical sentence's, or names the same materials (`eval.reading.Reading`, as `python -m eval.reading`
  scores episodes);
- the paper protocol's own weight and touch sentences (Table 1's words and numbers) that name one
  material, in its contexts: read right when the note, which under the paper rules is the
  conclusion (`ceramic no two robot.…`), starts with that material.
The benchmark's episodes take minutes per cell; this takes about two minutes an agent, so variants
of a fine-tune can be compared on what they read before their episodes are run. Nothing is written.
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from eval.reading import Reading
from pipeline.agent.backends.base import CompletionRequest
from pipeline.agent.backends.gguf import GGUFChatBackend
from pipeline.agent.planners.gist import NOTE_END, evidence_gist, note_gist
from pipeline.perception.vocabulary import DESCRIPTIONS
from pipeline.protocols.paper import ACTION_TOKENS
from pipeline.protocols.paraphrased import PARAPHRASES, Paraphrases

REPO_ROOT = Path(__file__).resolve().parent.parent
DATA = REPO_ROOT / "benchmarks" / "data"
TABLES = (PARAPHRASES, DATA / "paraphrases_b.tsv", DATA / "paraphrases_c.tsv")
SKILL_OF = {"It weighs": "weigh", "It feels": "touch"}  # any other sentence follows a knock
Message = dict[str, str]


@dataclass(frozen=True)
class Probe:
    """One sentence to read: where it comes from, under which protocol's contexts, after which
    skill, and what it stands for (a canonical gist, or under the paper rules a material)."""

    source: str  # a table's file name, or "paper"
    paper: bool
    skill: str
    said: str
    meant: str


def skill_of(sentence: str) -> str:
    """The skill whose feedback `sentence` is."""
    return next((skill for start, skill in SKILL_OF.items() if sentence.startswith(f"{start} ")), "knock_on")


def table_probes(table: Paraphrases) -> list[Probe]:
    """A table's paraphrases of the sentences that have a gist, but for patterns (`It weighs {grams}g.`:
    a weight in grams is read by its digits)."""
    return [
        Probe(table.source.name, False, skill_of(row.original), row.paraphrase, gist)
        for row in table.rows
        if not row.fields and (gist := evidence_gist(row.original))
    ]


def paper_probes() -> list[Probe]:
    """The paper protocol's weight sentences, and its touch sentences that name one material."""
    felt = Counter(word for words in DESCRIPTIONS.values() for word in words.haptics)
    return [
        *(
            Probe("paper", True, "weigh", f"It weighs {word}.", m)
            for m, d in DESCRIPTIONS.items()
            for word in d.paper_weight
        ),
        *(
            Probe("paper", True, "touch", f"It feels {word}.", m)
            for m, d in DESCRIPTIONS.items()
            for word in d.haptics
            if felt[word] == 1
        ),
    ]


@dataclass(frozen=True)
class Context:
    """The opening of a validation conversation: its messages up to the first command, and how its
    feedback messages start (`Feedback: `, or `Human: ` under the paper rules)."""

    messages: tuple[Message, ...]
    feedback_prefix: str


def opening_contexts(
    conversations: Iterable[Sequence[Message]], paper: bool, skill: str, limit: int
) -> list[Context]:
    """The first `limit` conversations of one protocol (a paper-rules note has no `>`) whose opening
    command is `skill`, cut after that command."""
    found = []
    for messages in conversations:
        first = next((i for i, m in enumerate(messages) if m["role"] == "assistant"), None)
        if first is None or first + 1 >= len(messages):
            continue
        opening = str(messages[first]["content"])
        if (NOTE_END not in opening) == paper and f"robot.{skill}(" in opening:
            prefix = str(messages[first + 1]["content"]).partition(": ")[0] + ": "
            found.append(Context(tuple(messages[: first + 1]), prefix))
        if len(found) == limit:
            break
    return found


def reading_of(probe: Probe, line: str) -> str:
    """What `line` read: the paper note's first word, or the note's gist ("" for none)."""
    return (line.split(maxsplit=1) or [""])[0] if probe.paper else note_gist(line)


def read_right(probe: Probe, line: str) -> bool:
    """Whether the agent's `line` after `probe`'s sentence read it as it stands."""
    read = reading_of(probe, line)
    return read == probe.meant if probe.paper else Reading(probe.said, probe.meant, read).right


def next_line(backend: GGUFChatBackend, context: Context, sentence: str) -> str:
    """The agent's line after `sentence` said in `context`."""
    messages = [*context.messages, {"role": "user", "content": context.feedback_prefix + sentence}]
    return backend.complete(CompletionRequest(prompt=messages, max_tokens=ACTION_TOKENS)).text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--agent", type=Path, default=REPO_ROOT / "models" / "agent", help="agent folder")
    parser.add_argument(
        "--dataset", type=Path, default=REPO_ROOT / "datasets" / "demonstrations", help="export folder"
    )
    parser.add_argument("--contexts", type=int, default=10, help="contexts per sentence (default 10)")
    parser.add_argument(
        "--table", type=Path, action="append", help="paraphrase table (default: the three held-out ones)"
    )
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args(argv)
    if args.contexts < 1:
        parser.error("--contexts must be at least 1")
    val = args.dataset / "val.jsonl"
    if not val.is_file():
        parser.error(f"{val} not found: `matcha export` writes it (stage export)")
    conversations = [json.loads(line)["messages"] for line in val.read_text().splitlines() if line.strip()]
    probes = [
        p for table in args.table or TABLES for p in table_probes(Paraphrases.load(table))
    ] + paper_probes()
    backend = GGUFChatBackend(args.agent, n_ctx=2048, n_threads=args.threads)
    right: Counter[str] = Counter()
    total: Counter[str] = Counter()
    wrong: dict[tuple[str, str], Counter[str]] = {}
    unread: list[Probe] = []
    openings = {
        (paper, skill): opening_contexts(conversations, paper, skill, args.contexts)
        for paper, skill in {(probe.paper, probe.skill) for probe in probes}
    }
    for probe in tqdm(probes, desc="reading check", unit="sentence"):
        contexts = openings[(probe.paper, probe.skill)]
        if not contexts:
            unread.append(probe)
        for context in contexts:
            line = next_line(backend, context, probe.said)
            total[probe.source] += 1
            if read_right(probe, line):
                right[probe.source] += 1
            else:
                wrong.setdefault((probe.source, probe.said), Counter())[
                    reading_of(probe, line) or "(none)"
                ] += 1
    for source in total:
        print(f"{source}: {right[source]} of {total[source]} readings right")
    for (source, said), readings in wrong.items():
        print(f"  {source}: {said!r} read as " + ", ".join(f"{r!r} {n}" for r, n in readings.most_common()))
    for (source, skill), count in Counter((probe.source, probe.skill) for probe in unread).items():
        print(f"  {source}: {count} sentence(s) not read: no validation conversation opens with {skill}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Subcommand `matcha export`: recorded episodes → a chat-format training set."""

from __future__ import annotations

import argparse
import functools
import sys
from pathlib import Path

from pipeline.episodes.cli import non_negative
from pipeline.params import Params
from pipeline.types import SoundMode

DEFAULT_TEMPLATE = "finetuned"  # the short preamble the fine-tuned agent reads (no examples)
FORMATS = ("chat", "hf")


def seed_range(text: str) -> tuple[int, int]:
    """argparse type: `A-B` (inclusive), `A-` (from A) or `A` (one seed)."""
    low, dash, high = text.partition("-")
    try:
        first = int(low)
        last = int(high) if high else (-1 if dash else first)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected A-B, A- or A (seeds), got {text!r}") from None
    if last != -1 and last < first:
        raise argparse.ArgumentTypeError(f"seed range {text!r} ends before it starts")
    return first, last


def register(sub: argparse._SubParsersAction) -> None:
    """Add `export` to the `matcha` parser."""
    export = sub.add_parser(
        "export",
        help="turn recorded episodes into a chat-format training set (JSON Lines + parquet) or a "
        "Hugging Face dataset",
        description="Read episode recordings (.mcap files, folders of them, or an episode index "
        "parquet) and write DIR/{train,val}.jsonl (chat format), their parquet twins, DIR/dataset.json "
        "and a dataset card DIR/README.md; with --format hf, a Hugging Face dataset (configurations "
        "`conversations` and `actions`, with camera frames and impact audio) that "
        "datasets.load_dataset(DIR, CONFIG) loads. Incomplete episodes are skipped and counted.",
    )
    export.add_argument("sources", nargs="+", type=Path, metavar="EPISODES")
    export.add_argument("--out", type=Path, required=True, help="output folder (new, or an earlier export)")
    export.add_argument(
        "--format",
        choices=FORMATS,
        default="chat",
        help="chat: JSON Lines + parquet (default); hf: a Hugging Face dataset written with `datasets`",
    )
    export.add_argument("--setting", action="append", default=[], help="keep this setting (repeatable)")
    export.add_argument("--agent", action="append", default=[], help="keep this agent spec (repeatable)")
    export.add_argument("--protocol", action="append", default=[], help="keep this protocol (repeatable)")
    export.add_argument(
        "--sound-mode", action="append", default=[], choices=[str(m) for m in SoundMode], help="repeatable"
    )
    export.add_argument("--successful-only", action="store_true", help="keep only successful episodes")
    export.add_argument("--seeds", type=seed_range, help="keep seeds in A-B (inclusive), A- or A")
    export.add_argument(
        "--val-fraction", type=float, default=0.1, help="share of the seeds held out for validation (0.1)"
    )
    export.add_argument(
        "--prompt",
        default=DEFAULT_TEMPLATE,
        help=f"prompt template whose preamble is the system message (default: {DEFAULT_TEMPLATE})",
    )
    export.add_argument(
        "--reword",
        type=share,
        default=0.0,
        metavar="SHARE",
        help="re-word the feedback of this share of the extended-protocol episodes, every sentence drawn "
        "from the surface forms of pipeline/export/surface_forms.yaml, seeded per episode (default 0: "
        "as recorded; the paper protocol's episodes always keep the official wording)",
    )
    export.add_argument(
        "--reword-seed",
        type=int,
        default=0,
        help="seed of the re-wording's draws (with --reword or --drills; 0)",
    )
    export.add_argument(
        "--drills",
        type=non_negative,
        default=0,
        metavar="N",
        help="reading drills per extended-protocol training episode: the episode once more with every "
        "feedback sentence re-worded by a draw of its own, cut after one of its lines that answer a reading "
        "in words, not a weight in grams (pipeline/export/drills.py; default 0)",
    )
    export.set_defaults(handler=run_export, needs_params=False)


def share(text: str) -> float:
    """argparse type: a number in [0, 1]."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a share in [0, 1], got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"expected a share in [0, 1], got {text!r}")
    return value


def run_export(args: argparse.Namespace, params: Params | None) -> int:
    """Handler of `matcha export`: 1 when no episode was selected."""
    from pipeline.agent.prompt import PromptTemplate
    from pipeline.export.dataset import (
        ExportFilter,
        collect_files,
        episode_files,
        split_by_seed,
        write_dataset,
    )
    from pipeline.export.wording import Rewording, SurfaceForms
    from pipeline.params import ProtocolsParams
    from pipeline.protocols import protocol_rules

    first, last = args.seeds if args.seeds else (None, None)
    selection = ExportFilter(
        settings=tuple(args.setting),
        agents=tuple(args.agent),
        protocols=tuple(args.protocol),
        sound_modes=tuple(args.sound_mode),
        successful_only=args.successful_only,
        seed_min=first,
        seed_max=None if last == -1 else last,
    )
    if (args.reword or args.drills) and args.format == "hf":
        raise ValueError("--reword and --drills write the chat format only: leave out --format hf")
    template = PromptTemplate.load(args.prompt)
    protocols = params.protocols if params is not None else ProtocolsParams()
    rewording = (
        Rewording(SurfaceForms.load(), args.reword, args.reword_seed, args.drills)
        if args.reword or args.drills
        else None
    )

    @functools.cache  # one protocol's rules (its paraphrase table read once), not one per file
    def chat_rules(name: str):
        return protocol_rules(name, protocols).chat

    pairs, incomplete = collect_files(
        episode_files(args.sources), template, selection, chat_rules, rewording=rewording
    )
    if not pairs:
        print(
            f"matcha export: no episode of {', '.join(map(str, args.sources))} passes the filters",
            file=sys.stderr,
        )
        return 1
    files = {id(conversation): path for path, conversation in pairs}
    splits = split_by_seed([conversation for _, conversation in pairs], args.val_fraction)
    written = {
        "sources": [str(source) for source in args.sources],
        "selection": selection,
        "val_fraction": args.val_fraction,
        "incomplete": incomplete,
        "template": template,
    }
    if args.format == "hf":
        from pipeline.export.hf import write_hf_dataset

        manifest = write_hf_dataset(
            args.out,
            {name: [(files[id(c)], c) for c in conversations] for name, conversations in splits.items()},
            chat_rules=chat_rules,
            **written,
        )
    else:
        manifest = write_dataset(args.out, splits, rewording=rewording, **written)
    counts = ", ".join(f"{name} {summary['episodes']}" for name, summary in manifest["splits"].items())
    print(
        f"matcha export: {counts} episode(s) into {args.out} ({incomplete} incomplete skipped)",
        file=sys.stderr,
    )
    return 0

"""`matcha evaluate`: score episodes from an index (or a folder of recordings) into reports."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pipeline.params import Params
from pipeline.paths import (
    EPISODE_INDEX,
    EPISODE_METRICS,
    PERCEPTION_CALIBRATION,
    PLOTS_DIR,
    REPORT,
    SOUND_METRICS,
)


def register(sub: argparse._SubParsersAction) -> None:
    """Add `evaluate` to the `matcha` parser."""
    parser = sub.add_parser(
        "evaluate",
        help="score episodes: success with Wilson intervals, baselines, Table 2, metrics and plots",
        description="Score recorded episodes. SOURCE is an episode index parquet (default "
        f"{EPISODE_INDEX}) or any folder of .mcap recordings, which is indexed first.",
    )
    parser.add_argument("source", nargs="?", type=Path, default=EPISODE_INDEX, help="index parquet or folder")
    parser.add_argument("--index", dest="source", type=Path, help="same as SOURCE")
    parser.add_argument(
        "--sound-metrics",
        type=Path,
        default=SOUND_METRICS,
        help="classifier metrics with the accuracy on the test clips (test_accuracy, test_correct, "
        "test_clips: `matcha test-sound`) for the sound-only baseline",
    )
    parser.add_argument(
        "--calibration",
        type=Path,
        default=PERCEPTION_CALIBRATION,
        help="perception calibration whose sentence counts give the bits-per-action table",
    )
    parser.add_argument(
        "--agent-folder",
        type=Path,
        help="the `finetuned` agent's folder; its manifest says how it was trained "
        "(default: agent.hf.model_dir)",
    )
    parser.add_argument("--report", type=Path, default=REPORT)
    parser.add_argument("--metrics", type=Path, default=EPISODE_METRICS)
    parser.add_argument("--plots-dir", type=Path, default=PLOTS_DIR)
    parser.set_defaults(handler=run_evaluate, needs_params=False)


def _setting_order(params: Params | None) -> list[str]:
    """Settings in the order params.yaml lists them (protocols × agents × sound modes); [] without params."""
    from pipeline.episodes.spec import setting_name

    if params is None:
        return []
    return [setting_name(p, a, m) for p, a, m in params.generate.settings()]


def fine_tuned_description(folder: Path | None) -> str | None:
    """How the agent in `folder` was trained, in words (None: no agent folder, or an older one that
    does not say)."""
    from eval.paper import fine_tuned_training
    from pipeline.agent.agent_folder import is_agent_folder, read_manifest

    if folder is None or not is_agent_folder(folder):
        return None
    trained_on = read_manifest(folder).get("trained_on")
    return fine_tuned_training(trained_on) if trained_on else None


def run_evaluate(args: argparse.Namespace, params: Params | None) -> int:
    """Handler of `matcha evaluate`."""
    from eval.plots import write_plots
    from eval.report import Baselines, bits_rows, render_report, write_metrics
    from eval.scores import failure_confusion, score_settings
    from eval.source import load_episodes, read_sound_accuracy
    from eval.wording import wording_uses
    from pipeline.atomic import write_atomically
    from pipeline.perception.calibration import Calibration
    from pipeline.printable import printable

    episodes, duplicates = load_episodes(args.source)
    for duplicate in duplicates:
        print(printable(f"matcha evaluate: {duplicate}"), file=sys.stderr)
    baselines = Baselines(sound_accuracy=read_sound_accuracy(args.sound_metrics))
    if baselines.sound_accuracy is None:
        print(
            f"matcha evaluate: note: {args.sound_metrics} not found; sound-only baseline left out",
            file=sys.stderr,
        )
    calibration = Calibration.load(args.calibration) if args.calibration.is_file() else None
    if calibration is None:
        print(
            f"matcha evaluate: note: {args.calibration} not found; bits per action left out", file=sys.stderr
        )
    bits = bits_rows(calibration)
    scores = score_settings(episodes, order=_setting_order(params))
    folder = args.agent_folder or (params.agent.hf.model_dir if params else None)
    report = render_report(
        scores,
        failure_confusion(episodes),
        baselines,
        str(args.source),
        bits,
        fine_tuned_description(folder),
        wording_uses(episodes),
        duplicates=len(duplicates),
    )
    write_atomically(args.report, report)
    write_metrics(args.metrics, scores, baselines, bits)
    written = write_plots(args.plots_dir, scores, baselines)
    for s in scores:
        rate = "—" if s.success_rate is None else f"{100 * s.success_rate:.1f}%"
        print(f"{s.setting:40s} success {rate:>7s} ({s.successes}/{s.complete}, {s.incomplete} incomplete)")
    print(f"wrote {args.report}, {args.metrics}, " + ", ".join(str(p) for p in written))
    return 0

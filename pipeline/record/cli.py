"""Subcommands of the record part: browse, show, index (registered by pipeline.cli)."""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import rerun as rr
    import rerun.blueprint as rrb

    from pipeline.record.rerun_view import EpisodeView


def register(sub: argparse._SubParsersAction) -> None:
    """Add `browse`, `show` and `index` to the `matcha` parser."""
    browse = sub.add_parser("browse", help="open episode MCAP files in Rerun with the project's blueprint")
    browse.add_argument("episodes", nargs="+", type=Path, metavar="EPISODE.mcap")
    browse.add_argument(
        "--save", type=Path, metavar="OUT.rrd", help="write an .rrd file instead of opening a viewer"
    )
    browse.add_argument(
        "--serve", action="store_true", help="serve the recording to a web viewer (Ctrl-C stops)"
    )
    browse.set_defaults(handler=browse_command, needs_params=False)

    show = sub.add_parser("show", help="print an episode's transcript, metadata and outcome")
    show.add_argument("episode", type=Path, metavar="EPISODE.mcap")
    show.set_defaults(handler=show_command, needs_params=False)

    index = sub.add_parser("index", help="index episode MCAP files into episodes and turns tables (parquet)")
    index.add_argument("directory", type=Path, metavar="DIR")
    index.add_argument("--out", type=Path, help="episodes table (default: DIR/index.parquet)")
    index.add_argument("--turns", type=Path, help="turns table (default: turns.parquet beside --out)")
    index.set_defaults(handler=index_command, needs_params=False)


def _check_files(paths: list[Path]) -> None:
    """Refuse a missing path, a folder, a FIFO or a device among `paths`, naming it (none is read)."""
    from pipeline.record.reader import open_episode_file

    for path in paths:
        open_episode_file(path).close()


def browse_command(args: argparse.Namespace, params: object) -> int:
    """Handler of `matcha browse` (no parameters needed).

    Every file is read before anything is written (a bad one is named); `--save` writes under
    a temporary name and renames the .rrd when it is complete.
    """
    import rerun as rr

    from pipeline.record import rerun_view

    _check_files(args.episodes)
    if (
        not args.save
        and not args.serve
        and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    ):
        raise RuntimeError("no display to open a viewer on: pass --save OUT.rrd or --serve")
    views = rerun_view.episode_views(args.episodes)
    layout = rerun_view.blueprint(views)
    rec = rr.RecordingStream(rerun_view.APPLICATION_ID, recording_id=rerun_view.recording_id(views))
    if args.save:
        _save(rec, views, layout, args.save)
        return 0
    if args.serve:
        url = rec.serve_grpc(default_blueprint=layout)
        rr.serve_web_viewer(connect_to=url, open_browser=False)
        print(f"serving {len(views)} episode(s) at {url} (web viewer on http://localhost:9090); Ctrl-C stops")
    else:
        rec.spawn(default_blueprint=layout)
    _send(rec, views)
    if args.serve:
        try:
            while True:
                time.sleep(1)
        except KeyboardInterrupt:
            pass
    return 0


def _send(rec: rr.RecordingStream, views: list[EpisodeView]) -> None:
    from pipeline.record import rerun_view

    for title in rerun_view.send_episodes(rec, views):
        print(f"loaded {title}")
    rec.flush()


def _save(rec: rr.RecordingStream, views: list[EpisodeView], layout: rrb.Blueprint, out: Path) -> None:
    """Send the episodes into `out`, written under a temporary name until complete."""
    from pipeline.atomic import written_atomically

    with written_atomically(out) as temporary:
        rec.save(temporary, default_blueprint=layout)
        try:
            _send(rec, views)
        finally:
            rec.disconnect()
    print(f"wrote {out}")


def show_command(args: argparse.Namespace, params: object) -> int:
    """Handler of `matcha show` (no parameters needed)."""
    from pipeline.record.show import show_episode

    _check_files([args.episode])
    show_episode(args.episode)
    return 0


def index_command(args: argparse.Namespace, params: object) -> int:
    """Handler of `matcha index` (no parameters needed)."""
    from pipeline.record.index import build_index, turns_path_for

    out = args.out or args.directory / "index.parquet"
    turns_out = args.turns or turns_path_for(out)
    start = time.perf_counter()
    episodes, turns = build_index(args.directory, out, turns_out)
    elapsed = time.perf_counter() - start
    print(f"indexed {len(episodes)} episodes ({len(turns)} turns) in {elapsed:.2f} s → {out}, {turns_out}")
    return 0

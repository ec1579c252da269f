"""The authors' release served from 127.0.0.1: a copy of the real clips laid out as the repository
is at the pinned commit (`<commit>/Sound/resources/<material>/{train,test}/Clip_N.wav`), with faults
to order.

    with serve_release(release_copy(tmp_path / "www", release, shared_clips, shared_test_clips)) as server:
        server.corrupt.add(path); server.drops[path] = 1   # path: f"{commit}/{clip.release}"
        fetch = FetchParams(base_url=server.url, cache=tmp_path / "cache", retries=0)
"""

from __future__ import annotations

import shutil
import threading
from collections import Counter
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import unquote, urlsplit

from pipeline.audio.release import Release, ReleaseClip


def release_copy(root: Path, release: Release, clips_folder: Path, test_folder: Path) -> Path:
    """`root` holding the train clips of `clips_folder` and the test clips of `test_folder` (laid
    out as `prepare` reads them) where the release keeps them: `<commit>/<release path>`."""
    for folder, clips in ((clips_folder, release.clips), (test_folder, release.test_clips)):
        for clip in clips:
            target = root / served_path(release, clip)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(folder / clip.path, target)
    return root


def served_path(release: Release, clip: ReleaseClip) -> str:
    """The path of `clip` below the server's root (and below `server.url`)."""
    return f"{release.commit}/{clip.release}"


@dataclass
class ReleaseServer:
    url: str  # what audio.fetch.base_url points at
    root: Path
    requests: Counter[str] = field(default_factory=Counter)  # GET requests per served path
    corrupt: set[str] = field(default_factory=set)  # served with one byte changed
    drops: Counter[str] = field(default_factory=Counter)  # times left to drop the connection mid-file


class ReleaseHandler(BaseHTTPRequestHandler):
    server: ThreadingHTTPServer

    def do_GET(self) -> None:
        state: ReleaseServer = self.server.release  # type: ignore[attr-defined]
        path = unquote(urlsplit(self.path).path).lstrip("/")
        state.requests[path] += 1
        file = state.root / path
        if not file.is_file():
            self.send_error(404, "Not Found")
            return
        data = bytearray(file.read_bytes())
        if path in state.corrupt:
            data[len(data) // 2] ^= 0xFF
        self.send_response(200)
        self.send_header("Content-Type", "audio/wav")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        if state.drops[path] > 0:
            state.drops[path] -= 1
            self.wfile.write(data[: len(data) // 2])  # then the connection closes: half a file
            self.close_connection = True
            return
        self.wfile.write(data)

    def log_message(self, format: str, *args: object) -> None:
        """Quiet: the tests count requests instead."""


@contextmanager
def serve_release(root: Path) -> Iterator[ReleaseServer]:
    """Serve `root` on a free port of 127.0.0.1 for the duration of the block."""
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), ReleaseHandler)
    state = ReleaseServer(url=f"http://127.0.0.1:{httpd.server_address[1]}", root=root)
    httpd.release = state  # type: ignore[attr-defined]
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield state
    finally:
        httpd.shutdown()
        httpd.server_close()
        thread.join()

"""The authors' release served from 127.0.0.1: a copy of the real clips laid out as the repository
is at the pinned commit (`<commit>/Sound/resources/<material>/{train,test}/Clip_N.wav`), with faults
to order.

    with serve_release(release_copy(tmp_path / "www", release, shared_clips, shared_test_clips)) as server:
        server.corrupt.add(path); server.drops[path] = 1   # path: f"{commit}/{clip.release}"
        server.endless.add(path); server.trickles.add(path)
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

ENDLESS_GIVES_UP_BYTES = 64 * 2**20  # an endless file ends here, so that a client that reads it all ends too
TRICKLE_INTERVAL_S = 0.05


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
    endless: set[str] = field(default_factory=set)  # the file, then zeros until the client hangs up
    trickles: set[str] = field(default_factory=set)  # the file one byte per TRICKLE_INTERVAL_S
    sent: Counter[str] = field(default_factory=Counter)  # bytes written per served path
    stopped: threading.Event = field(default_factory=threading.Event)  # set when the server stops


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
        if path not in state.endless:  # else the body ends when the connection does (HTTP/1.0)
            self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        try:
            if state.drops[path] > 0:
                state.drops[path] -= 1
                self.send(state, path, data[: len(data) // 2])  # then the connection closes: half a file
            elif path in state.endless:
                self.send(state, path, data)
                while state.sent[path] < ENDLESS_GIVES_UP_BYTES and not state.stopped.is_set():
                    self.send(state, path, bytes(2**16))
            elif path in state.trickles:
                for byte in data:
                    if state.stopped.wait(TRICKLE_INTERVAL_S):
                        break
                    self.send(state, path, bytes([byte]))
            else:
                self.send(state, path, data)
        except (BrokenPipeError, ConnectionResetError):
            pass  # the client hung up
        self.close_connection = True

    def send(self, state: ReleaseServer, path: str, data: bytes) -> None:
        self.wfile.write(data)
        self.wfile.flush()
        state.sent[path] += len(data)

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
        state.stopped.set()  # ends the endless and trickling answers
        httpd.shutdown()
        httpd.server_close()
        thread.join()

"""A real OpenAI-compatible HTTP server on 127.0.0.1 with scripted replies (a test double).

with scripted_server() as (url, script):
    script.replies.append((200, completion_reply("ok"), 0.0))
"""

from __future__ import annotations

import contextlib
import json
import socket
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any


@dataclass
class Script:
    """Replies the server gives in order: (status, body, delay seconds), then `default` for every
    further request; and the requests it saw: (path, body, headers). A body is sent as JSON, or as it
    is when it is bytes."""

    replies: list[tuple[int, Any, float]] = field(default_factory=list)
    default: tuple[int, Any, float] | None = None
    requests: list[tuple[str, dict, dict]] = field(default_factory=list)


class ScriptedServer(ThreadingHTTPServer):
    daemon_threads = True
    script: Script


class Handler(BaseHTTPRequestHandler):
    server: ScriptedServer

    def do_POST(self) -> None:
        script = self.server.script
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        script.requests.append((self.path, body, dict(self.headers)))
        reply = script.replies.pop(0) if script.replies else script.default
        assert reply is not None, f"the scripted server has no reply left for {self.path}"
        status, payload, delay = reply
        time.sleep(delay)
        data = payload if isinstance(payload, bytes) else json.dumps(payload).encode()
        try:
            self.send_response(status)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(data)))
            self.end_headers()
            self.wfile.write(data)
        except (BrokenPipeError, ConnectionResetError):
            pass

    def log_message(self, *args: object) -> None:
        """Keep the test output quiet."""


@contextmanager
def scripted_server() -> Iterator[tuple[str, Script]]:
    """A running server: its base URL (`http://127.0.0.1:<port>/v1`) and its script."""
    httpd = ScriptedServer(("127.0.0.1", 0), Handler)
    httpd.script = Script()
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{httpd.server_address[1]}/v1", httpd.script
    finally:
        httpd.shutdown()
        httpd.server_close()


def completion_reply(text: str) -> dict:
    """A `/completions` answer with usage counts."""
    return {"choices": [{"text": text}], "usage": {"prompt_tokens": 11, "completion_tokens": 4}}


@contextmanager
def raw_server(answer: Callable[[socket.socket, threading.Event], None]) -> Iterator[str]:
    """A server on 127.0.0.1 that calls `answer(connection, stop)` in a thread of its own for every
    connection, after reading the request (small: one JSON body). Yields its base URL; on exit `stop`
    is set, which `answer` must heed, and the server stops."""
    listener = socket.create_server(("127.0.0.1", 0))
    stop = threading.Event()

    def handle(connection: socket.socket) -> None:
        with connection, contextlib.suppress(OSError):  # OSError: the client gave up
            connection.recv(65536)
            answer(connection, stop)

    def serve() -> None:
        listener.settimeout(0.1)
        while not stop.is_set():
            try:
                connection, _ = listener.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            threading.Thread(target=handle, args=(connection,), daemon=True).start()

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{listener.getsockname()[1]}/v1"
    finally:
        stop.set()
        thread.join()
        listener.close()


@contextmanager
def trickling_server(part: str = "headers", interval_s: float = 1.0) -> Iterator[str]:
    """A hostile server on 127.0.0.1 that answers every request one byte per `interval_s`, for ever:
    its status line and headers (`part="headers"`) or, after them, its body (`part="body"`).
    Yields its base URL; the server stops (closing every connection) on exit."""
    head = b"HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nContent-Length: 1000000\r\n\r\n"

    def answer(connection: socket.socket, stop: threading.Event) -> None:
        if part == "body":
            connection.sendall(head)
        while not stop.wait(interval_s):
            connection.sendall(b"H" if part == "headers" else b" ")

    with raw_server(answer) as url:
        yield url


GIB = 2**30


@dataclass
class Flood:
    """What a flooding server sent: bytes of body per connection, in order."""

    sent: list[int] = field(default_factory=list)


@contextmanager
def flooding_server(gives_up_after: int = 32 * 2**20) -> Iterator[tuple[str, Flood]]:
    """A server that ignores max_tokens: every reply claims a 1 GiB completion (`Content-Length`) and
    sends its text as fast as the client reads, until the client hangs up or `gives_up_after` bytes
    (then it closes the connection, so that a client reading it all ends too)."""
    flood = Flood()
    prefix = b'{"choices": [{"text": "'
    head = f"HTTP/1.1 200 OK\r\nContent-Type: application/json\r\nContent-Length: {GIB}\r\n\r\n"

    def answer(connection: socket.socket, stop: threading.Event) -> None:
        flood.sent.append(0)
        connection.sendall(head.encode() + prefix)
        flood.sent[-1] = len(prefix)
        while flood.sent[-1] < gives_up_after and not stop.is_set():
            connection.sendall(b"a" * 2**16)
            flood.sent[-1] += 2**16

    with raw_server(answer) as url:
        yield url, flood

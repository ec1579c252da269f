"""A real `python -m llama_cpp.server` on 127.0.0.1, started the way the README serves an agent folder
(the model named by its path, `--last_n_tokens_size 0`: no repeat penalty), for the serving
benchmark and test.

    with served(Path("models/agent/agent.gguf"), log=Path("server.log")) as base_url:
        ...  # base_url is http://127.0.0.1:<port>/v1
"""

from __future__ import annotations

import socket
import subprocess
import sys
import time
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

START_S = 120.0  # how long the server may take to answer /v1/models
STOP_S = 10.0  # how long it may take to exit once terminated, before it is killed


def free_port() -> int:
    """A port on 127.0.0.1 that nobody listens on now."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def wait_until_up(process: subprocess.Popen, url: str, log: Path, start_s: float) -> None:
    """Return once the server at `url` lists its models; a server that exits or stays silent for
    `start_s` seconds is a RuntimeError quoting its log."""
    no_proxy = urllib.request.build_opener(urllib.request.ProxyHandler({}))
    deadline = time.monotonic() + start_s
    while True:
        if process.poll() is not None:
            raise RuntimeError(f"llama_cpp.server exited: {log.read_text()[-2000:]}")
        if time.monotonic() >= deadline:
            raise RuntimeError(f"llama_cpp.server did not answer: {log.read_text()}")
        try:
            with no_proxy.open(f"{url}/models", timeout=2) as response:
                if response.status == 200:
                    return
        except OSError:
            time.sleep(0.5)


@contextmanager
def served(
    model: Path, log: Path, n_ctx: int = 2048, threads: int = 1, start_s: float = START_S
) -> Iterator[str]:
    """`python -m llama_cpp.server` serving the GGUF file `model` (named by its path) on a free port,
    its output written to `log`; yields its base URL once it answers, and stops it on exit."""
    port = free_port()
    command = [
        *(sys.executable, "-m", "llama_cpp.server", "--model", str(model)),
        *("--host", "127.0.0.1", "--port", str(port), "--n_ctx", str(n_ctx), "--n_threads", str(threads)),
        *("--last_n_tokens_size", "0", "--n_threads_batch", str(threads), "--verbose", "False"),
    ]
    url = f"http://127.0.0.1:{port}/v1"
    with log.open("w") as output:
        process = subprocess.Popen(command, stdout=output, stderr=subprocess.STDOUT)
    try:
        wait_until_up(process, url, log, start_s)
        yield url
    finally:
        process.terminate()
        try:
            process.wait(timeout=STOP_S)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()

"""HTTP with one deadline for the whole request (connecting, sending, the headers and the body) and a
bound on the body's length.

A per-read timeout never fires on a server that trickles its answer a byte at a time. Here every
network operation of a request gets at most the time left until the request's deadline, so a
request ends by then whatever the server does; and the body is read only up to the caller's bound,
so a server that sends without end costs no more memory than that. httpcore (the transport under
httpx) with a network backend that enforces the deadline; proxies come from the environment as
httpx takes them. Used by the LLM client and the fetch of the release's clips.
"""

from __future__ import annotations

import json
import ssl
import time
import urllib.parse
import urllib.request
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

import httpcore

TIMEOUT_KEYS = ("connect", "read", "write", "pool")
# what a request that got no complete answer raises: no connection, a cut or malformed exchange
NO_ANSWER_ERRORS = (
    httpcore.NetworkError,
    httpcore.ProtocolError,
    httpcore.ProxyError,
    httpcore.UnsupportedProtocol,
)


class _Deadline:
    """The monotonic time by which the request in progress must end (None: no request)."""

    def __init__(self) -> None:
        self.at: float | None = None

    def left(self, timeout: float | None, expired: type[Exception]) -> float | None:
        """`timeout` cut to the time left; raises `expired` once the deadline has passed."""
        if self.at is None:
            return timeout
        left = self.at - time.monotonic()
        if left <= 0:
            raise expired("the request's deadline passed")
        return left if timeout is None else min(timeout, left)


class _DeadlineStream(httpcore.NetworkStream):
    def __init__(self, inner: httpcore.NetworkStream, deadline: _Deadline) -> None:
        self._inner = inner
        self._deadline = deadline

    def read(self, max_bytes: int, timeout: float | None = None) -> bytes:
        return self._inner.read(max_bytes, self._deadline.left(timeout, httpcore.ReadTimeout))

    def write(self, buffer: bytes, timeout: float | None = None) -> None:
        self._inner.write(buffer, self._deadline.left(timeout, httpcore.WriteTimeout))

    def close(self) -> None:
        self._inner.close()

    def start_tls(
        self, ssl_context: ssl.SSLContext, server_hostname: str | None = None, timeout: float | None = None
    ) -> httpcore.NetworkStream:
        left = self._deadline.left(timeout, httpcore.ConnectTimeout)
        return _DeadlineStream(self._inner.start_tls(ssl_context, server_hostname, left), self._deadline)

    def get_extra_info(self, info: str) -> Any:
        return self._inner.get_extra_info(info)


class _DeadlineBackend(httpcore.NetworkBackend):
    def __init__(self, deadline: _Deadline) -> None:
        self._inner = httpcore.SyncBackend()
        self._deadline = deadline

    def connect_tcp(
        self,
        host: str,
        port: int,
        timeout: float | None = None,
        local_address: str | None = None,
        socket_options: Iterable[httpcore.SOCKET_OPTION] | None = None,
    ) -> httpcore.NetworkStream:
        left = self._deadline.left(timeout, httpcore.ConnectTimeout)
        return _DeadlineStream(
            self._inner.connect_tcp(host, port, left, local_address, socket_options), self._deadline
        )

    def connect_unix_socket(
        self,
        path: str,
        timeout: float | None = None,
        socket_options: Iterable[httpcore.SOCKET_OPTION] | None = None,
    ) -> httpcore.NetworkStream:
        left = self._deadline.left(timeout, httpcore.ConnectTimeout)
        return _DeadlineStream(self._inner.connect_unix_socket(path, left, socket_options), self._deadline)

    def sleep(self, seconds: float) -> None:
        self._inner.sleep(seconds)


def environment_proxy(url: str) -> httpcore.Proxy | None:
    """The proxy the environment names for `url` (HTTP_PROXY, HTTPS_PROXY, ALL_PROXY, NO_PROXY)."""
    parts = urllib.parse.urlsplit(url)
    proxies = urllib.request.getproxies_environment()
    proxy = proxies.get(parts.scheme) or proxies.get("all")
    if not proxy or urllib.request.proxy_bypass_environment(parts.hostname or "", proxies):
        return None
    return httpcore.Proxy(proxy if "://" in proxy else f"http://{proxy}")


class ResponseTooLarge(Exception):
    """A response whose body is longer than the caller's bound: reading stopped there (the connection
    is closed, nothing more is read)."""

    def __init__(self, status: int, max_bytes: int) -> None:
        super().__init__(f"the body of the HTTP {status} response is longer than {max_bytes} bytes")
        self.status = status
        self.max_bytes = max_bytes


@dataclass(frozen=True)
class BoundedResponse:
    """A whole response whose body was at most the bound it was read with."""

    status: int
    reason: str
    headers: list[tuple[bytes, bytes]]
    content: bytes


def _read_at_most(chunks: Iterator[bytes], max_bytes: int, status: int) -> bytes:
    """The body of `chunks`; ResponseTooLarge as soon as it exceeds `max_bytes` (one chunk past it
    at most is held)."""
    body = bytearray()
    for chunk in chunks:
        body += chunk
        if len(body) > max_bytes:
            raise ResponseTooLarge(status, max_bytes)
    return bytes(body)


class DeadlineClient:
    """Requests to one server; each ends within its `seconds` and reads at most its `max_bytes` of
    body, whatever the server does."""

    def __init__(self, base_url: str, headers: dict[str, str]) -> None:
        self._deadline = _Deadline()
        self._headers = headers
        self._pool = httpcore.ConnectionPool(
            network_backend=_DeadlineBackend(self._deadline), proxy=environment_proxy(base_url)
        )

    def close(self) -> None:
        """Close the connections to the server."""
        self._pool.close()

    def __enter__(self) -> DeadlineClient:
        return self

    def __exit__(self, *_: object) -> None:
        self.close()

    def post_json(self, url: str, body: Any, seconds: float, max_bytes: int) -> BoundedResponse:
        """The server's whole response to the JSON `body`, within `seconds` (see `request`)."""
        headers = {"Content-Type": "application/json"}
        return self.request("POST", url, seconds, max_bytes, json.dumps(body).encode(), headers)

    def request(
        self,
        method: str,
        url: str,
        seconds: float,
        max_bytes: int,
        content: bytes | None = None,
        headers: dict[str, str] | None = None,
    ) -> BoundedResponse:
        """The server's whole response (status, headers, body), within `seconds`.

        Raises httpcore.TimeoutException when the deadline passes first, NO_ANSWER_ERRORS when no
        complete answer came, ResponseTooLarge when the body is longer than `max_bytes`.
        """
        self._deadline.at = time.monotonic() + seconds
        try:
            with self._pool.stream(
                method,
                url,
                headers={**self._headers, **(headers or {})},
                content=content,
                extensions={"timeout": dict.fromkeys(TIMEOUT_KEYS, seconds)},
            ) as response:
                body = _read_at_most(response.iter_stream(), max_bytes, response.status)
                reason = response.extensions.get("reason_phrase", b"").decode("ascii", errors="replace")
                return BoundedResponse(response.status, reason, list(response.headers), body)
        finally:
            self._deadline.at = None

"""HTTP with one deadline for the whole request: connecting, sending, the headers and the body.

A per-read timeout never fires on a server that trickles its answer a byte at a time. Here every
network operation of a request gets at most the time left until the request's deadline, so a
request ends by then whatever the server does. httpcore (the transport under httpx) with a network
backend that enforces the deadline; proxies come from the environment as httpx takes them.
"""

from __future__ import annotations

import json
import ssl
import time
import urllib.parse
import urllib.request
from collections.abc import Iterable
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


class DeadlineClient:
    """POSTs JSON to one server; each request ends within its `seconds`, whatever the server does."""

    def __init__(self, base_url: str, headers: dict[str, str]) -> None:
        self._deadline = _Deadline()
        self._headers = {"Content-Type": "application/json", "Accept": "application/json", **headers}
        self._pool = httpcore.ConnectionPool(
            network_backend=_DeadlineBackend(self._deadline), proxy=environment_proxy(base_url)
        )

    def post_json(self, url: str, body: Any, seconds: float) -> httpcore.Response:
        """The server's whole response (status, headers, body) to `body`, within `seconds`.

        Raises httpcore.TimeoutException when the deadline passes first, NO_ANSWER_ERRORS when no
        complete answer came.
        """
        self._deadline.at = time.monotonic() + seconds
        try:
            return self._pool.request(
                "POST",
                url,
                headers=self._headers,
                content=json.dumps(body).encode(),
                extensions={"timeout": dict.fromkeys(TIMEOUT_KEYS, seconds)},
            )
        finally:
            self._deadline.at = None

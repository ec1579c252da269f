"""The openai backend against a real HTTP server on 127.0.0.1 with scripted replies."""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from pipeline.agent.backends.base import CompletionRequest, LLMBackendError
from pipeline.agent.backends.openai_server import OpenAIBackend

SECRET = "sk-test-secret-123"


@dataclass
class Script:
    """Replies the server gives in order: (status, JSON body, delay seconds); requests it saw."""

    replies: list[tuple[int, dict, float]] = field(default_factory=list)
    requests: list[tuple[str, dict, dict]] = field(default_factory=list)


class ScriptedServer(ThreadingHTTPServer):
    daemon_threads = True
    script: Script


class Handler(BaseHTTPRequestHandler):
    server: ScriptedServer

    def do_POST(self) -> None:
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        self.server.script.requests.append((self.path, body, dict(self.headers)))
        status, reply, delay = self.server.script.replies.pop(0)
        time.sleep(delay)
        payload = json.dumps(reply).encode()
        try:
            self.send_response(status)
            self.send_header("Content-Type", "application/json")
            self.send_header("Content-Length", str(len(payload)))
            self.end_headers()
            self.wfile.write(payload)
        except (BrokenPipeError, ConnectionResetError):
            pass

    def log_message(self, *args: object) -> None:
        """Keep the test output quiet."""


@pytest.fixture()
def server() -> Iterator[tuple[str, Script]]:
    httpd = ScriptedServer(("127.0.0.1", 0), Handler)
    httpd.script = Script()
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}/v1", httpd.script
    httpd.shutdown()
    httpd.server_close()


def completion_reply(text: str) -> dict:
    return {"choices": [{"text": text}], "usage": {"prompt_tokens": 11, "completion_tokens": 4}}


REQUEST = CompletionRequest(prompt="Human: hi\nAI:", max_tokens=16, seed=3)


def backend(url: str, **kwargs: object) -> OpenAIBackend:
    options = {"api_key": SECRET, "timeout_s": 2.0, "retries": 2, "backoff_s": 0.01, **kwargs}
    return OpenAIBackend("tiny-model", base_url=url, **options)  # type: ignore[arg-type]


def test_completion_mode_sends_the_paper_parameters(server: tuple[str, Script]) -> None:
    url, script = server
    script.replies.append((200, completion_reply(" > robot.weigh(blue block)"), 0.0))
    answer = backend(url).complete(REQUEST)
    assert answer.text == " > robot.weigh(blue block)"
    assert (answer.prompt_tokens, answer.completion_tokens) == (11, 4)
    path, body, headers = script.requests[0]
    assert path == "/v1/completions"
    assert body == {
        "model": "tiny-model",
        "prompt": "Human: hi\nAI:",
        "max_tokens": 16,
        "temperature": 0.0,
        "stop": ["\n"],
        "seed": 3,
    }
    assert headers["Authorization"] == f"Bearer {SECRET}"


def test_chat_mode_and_grammar_field(server: tuple[str, Script]) -> None:
    url, script = server
    script.replies.append(
        (200, {"choices": [{"message": {"role": "assistant", "content": "> robot.touch(x)"}}]}, 0)
    )
    request = CompletionRequest(
        prompt=[{"role": "user", "content": "hi"}], max_tokens=8, grammar='root ::= "a"'
    )
    answer = backend(url, mode="chat", grammar_field="guided_grammar").complete(request)
    assert answer.text == "> robot.touch(x)" and answer.prompt_tokens is None
    path, body, _ = script.requests[0]
    assert path == "/v1/chat/completions"
    assert (
        body["messages"] == [{"role": "user", "content": "hi"}] and body["guided_grammar"] == 'root ::= "a"'
    )


def test_server_errors_are_retried_then_answered(server: tuple[str, Script]) -> None:
    url, script = server
    script.replies += [
        (500, {"error": "boom"}, 0),
        (429, {"error": "slow down"}, 0),
        (200, completion_reply("ok"), 0),
    ]
    assert backend(url).complete(REQUEST).text == "ok"
    assert len(script.requests) == 3


def test_persistent_500_is_a_clear_error_without_the_key(server: tuple[str, Script]) -> None:
    url, script = server
    script.replies += [(500, {"error": "boom"}, 0)] * 3
    client = backend(url)
    with pytest.raises(LLMBackendError, match=r"failed 3 time\(s\): HTTP 500") as caught:
        client.complete(REQUEST)
    assert SECRET not in str(caught.value) and SECRET not in repr(client)


def test_client_errors_are_not_retried(server: tuple[str, Script]) -> None:
    url, script = server
    script.replies.append((400, {"error": "unknown model"}, 0))
    with pytest.raises(LLMBackendError, match=r"HTTP 400.*unknown model"):
        backend(url).complete(REQUEST)
    assert len(script.requests) == 1


def test_a_reply_without_choices_is_an_error(server: tuple[str, Script]) -> None:
    url, script = server
    script.replies.append((200, {"nothing": True}, 0))
    with pytest.raises(LLMBackendError, match=r"without choices\[0\]\.text"):
        backend(url).complete(REQUEST)


def test_timeout_is_reported(server: tuple[str, Script]) -> None:
    url, script = server
    script.replies += [(200, completion_reply("late"), 1.0)] * 2
    with pytest.raises(LLMBackendError, match="timeout"):
        backend(url, timeout_s=0.2, retries=1).complete(REQUEST)
    assert len(script.requests) == 2


def test_connection_refused_is_reported() -> None:
    with socket.socket() as probe:  # a port nobody listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    with pytest.raises(LLMBackendError, match=rf"127\.0\.0\.1:{port}.*cannot connect.*OPENAI_BASE_URL"):
        backend(f"http://127.0.0.1:{port}/v1", retries=1).complete(REQUEST)


def test_environment_overrides_params(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_BASE_URL", "http://10.0.0.1:9/v1")
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    client = OpenAIBackend.from_params("m", {"base_url": "http://127.0.0.1:8000/v1", "mode": "chat"})
    assert client.base_url == "http://10.0.0.1:9/v1" and client.mode == "chat"
    with pytest.raises(ValueError, match=r"agent\.openai\.mode"):
        OpenAIBackend.from_params("m", {"mode": "stream"})

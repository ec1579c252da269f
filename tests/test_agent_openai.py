"""The openai backend against a real HTTP server on 127.0.0.1 with scripted replies."""

from __future__ import annotations

from collections.abc import Iterator

import pytest
from helpers_llm_server import Script, completion_reply, scripted_server

from benchmarks.llama_server import free_port
from pipeline.agent.backends.base import CompletionRequest, LLMBackendError, LLMServerDown
from pipeline.agent.backends.openai_server import OpenAIBackend
from pipeline.params import OpenAIParams

SECRET = "sk-test-secret-123"


@pytest.fixture()
def server() -> Iterator[tuple[str, Script]]:
    with scripted_server() as running:
        yield running


REQUEST = CompletionRequest(prompt="Human: hi\nAI:", max_tokens=16, seed=3)


def backend(url: str, **kwargs: object) -> OpenAIBackend:
    options = {
        "api_key": SECRET,
        "mode": "completion",
        "timeout_s": 2.0,
        "retries": 2,
        "backoff_s": 0.01,
        "grammar_field": "grammar",
        **kwargs,
    }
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
    assert not isinstance(caught.value, LLMServerDown)  # it answered: the server is up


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
    with pytest.raises(LLMServerDown, match="timeout"):
        backend(url, timeout_s=0.2, retries=1).complete(REQUEST)
    assert len(script.requests) == 2


def test_connection_refused_is_reported() -> None:
    port = free_port()
    with pytest.raises(LLMServerDown, match=rf"127\.0\.0\.1:{port}.*cannot connect.*OPENAI_BASE_URL"):
        backend(f"http://127.0.0.1:{port}/v1", retries=1).complete(REQUEST)


def test_environment_overrides_params(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("OPENAI_BASE_URL", "http://10.0.0.1:9/v1")
    monkeypatch.setenv("OPENAI_API_KEY", SECRET)
    client = OpenAIBackend.from_params("m", OpenAIParams(base_url="http://127.0.0.1:8000/v1", mode="chat"))
    assert client.server == "http://10.0.0.1:9/v1" and client.mode == "chat"  # the server it talks to
    with pytest.raises(ValueError, match=r"agent\.openai\.mode"):
        OpenAIBackend(
            "m",
            base_url="http://x/v1",
            api_key=None,
            mode="stream",
            timeout_s=1,
            retries=0,
            backoff_s=0,
            grammar_field="grammar",
        )


def test_a_proxy_from_the_environment_is_used(server: tuple[str, Script], monkeypatch) -> None:
    proxy, script = server  # the scripted server stands in for an HTTP proxy
    monkeypatch.setenv("HTTP_PROXY", proxy.removesuffix("/v1"))
    script.replies.append((200, completion_reply("via the proxy"), 0.0))
    assert backend("http://llm.example:8000/v1").complete(REQUEST).text == "via the proxy"
    assert script.requests[0][0] == "http://llm.example:8000/v1/completions"  # absolute: proxied

"""The on-disk response cache and agent spec parsing."""

from __future__ import annotations

from pathlib import Path

import pytest

from pipeline.agent.backends.base import CompletionRequest
from pipeline.agent.backends.cache import CachedBackend, cache_key
from pipeline.agent.backends.openai_server import OpenAIBackend
from pipeline.agent.backends.replay import ReplayBackend
from pipeline.agent.spec import build_agent, parse_agent_spec
from pipeline.params import AgentParams, ProtocolsParams
from pipeline.protocols import protocol_rules
from pipeline.types import Protocol


def test_cache_answers_repeats_from_disk_and_keys_on_every_parameter(tmp_path: Path) -> None:
    lines = tmp_path / "lines.txt"
    lines.write_text("first\nsecond\nthird\n")
    cached = CachedBackend(ReplayBackend(lines), tmp_path / "cache")
    request = CompletionRequest(prompt="Human: hi\nAI:", max_tokens=8, seed=1)
    assert cached.complete(request).text == "first"
    again = cached.complete(request)
    assert again.text == "first" and again.cached  # the replay file was not read again
    assert cached.complete(CompletionRequest(prompt="Human: hi\nAI:", max_tokens=8, seed=2)).text == "second"
    assert (
        cached.complete(
            CompletionRequest(prompt="Human: hi\nAI:", max_tokens=8, seed=1, temperature=0.7)
        ).text
        == "third"
    )
    assert (cached.hits, cached.misses) == (1, 3)
    # a new process (new cache object, same directory) gets the same answers for free
    fresh = CachedBackend(ReplayBackend(lines), tmp_path / "cache")
    answer = fresh.complete(request)
    assert answer.text == "first" and answer.cached and fresh.misses == 0
    assert len(list((tmp_path / "cache").rglob("*.json"))) == 3


def test_damaged_cache_entry_is_recomputed(tmp_path: Path) -> None:
    lines = tmp_path / "lines.txt"
    lines.write_text("one\ntwo\n")
    cached = CachedBackend(ReplayBackend(lines), tmp_path / "cache")
    request = CompletionRequest(prompt="p", max_tokens=4)
    cached.complete(request)
    entry = next((tmp_path / "cache").rglob("*.json"))
    entry.write_text("{not json")
    assert cached.complete(request).text == "two" and cached.complete(request).text != "one"


def openai_backend(base_url: str, model: str = "m", **settings: object) -> OpenAIBackend:
    options = {
        "mode": "completion",
        "timeout_s": 1.0,
        "retries": 0,
        "backoff_s": 0.0,
        "grammar_field": "grammar",
    }
    return OpenAIBackend(model, base_url=base_url, api_key=None, **(options | settings))  # type: ignore[arg-type]


def test_cache_key_holds_server_model_mode_and_request_settings() -> None:
    request = CompletionRequest(prompt="Human: hi\nAI:", max_tokens=8, seed=1)
    base = cache_key(openai_backend("http://a:1/v1"), request)
    assert cache_key(openai_backend("http://a:1/v1/"), request) == base  # the same server
    variants = [
        openai_backend("http://b:1/v1"),  # another server, same model name
        openai_backend("http://a:1/v1", model="m2"),
        openai_backend("http://a:1/v1", mode="chat"),
        openai_backend("http://a:1/v1", grammar_field="guided_grammar"),  # the request body differs
    ]
    keys = {cache_key(backend, request) for backend in variants}
    assert len(keys) == len(variants) and base not in keys
    assert cache_key(openai_backend("http://a:1/v1"), CompletionRequest(prompt="x", max_tokens=8)) != base


def test_cached_backend_names_its_server_and_stores_it(tmp_path: Path) -> None:
    lines = tmp_path / "lines.txt"
    lines.write_text("first\n")
    cached = CachedBackend(ReplayBackend(lines), tmp_path / "cache")
    assert cached.server == str(lines.resolve())
    cached.complete(CompletionRequest(prompt="p", max_tokens=4))
    entry = next((tmp_path / "cache").rglob("*.json")).read_text()
    assert str(lines.resolve()) in entry and '"model": "lines.txt"' in entry


@pytest.mark.parametrize(
    ("text", "kind", "argument", "grammar"),
    [
        ("bayes", "bayes", None, False),
        ("gguf", "gguf", None, False),
        ("gguf+grammar", "gguf", None, True),
        ("gguf:/models/x.gguf+grammar", "gguf", "/models/x.gguf", True),
        ("openai:gpt-3.5-turbo-instruct", "openai", "gpt-3.5-turbo-instruct", False),
        ("replay:lines.txt", "replay", "lines.txt", False),
    ],
)
def test_agent_specs_parse(text: str, kind: str, argument: str | None, grammar: bool) -> None:
    spec = parse_agent_spec(text)
    assert (spec.kind, spec.argument, spec.grammar) == (kind, argument, grammar)


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("davinci", "unknown agent 'davinci'; valid agents: bayes"),
        ("openai", "needs an argument: openai:<model>"),
        ("bayes+grammar", "cannot be grammar-constrained"),
        ("bayes:x", "takes no argument"),
        ("replay:x.txt+grammar", "cannot be grammar-constrained"),
    ],
)
def test_bad_agent_specs_are_refused(text: str, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace("+", r"\+")):
        parse_agent_spec(text)


def test_replay_spec_builds_an_uncached_llm_agent(tmp_path: Path) -> None:
    lines = tmp_path / "lines.txt"
    lines.write_text("> robot.pick_up(blue block)\n")
    agent_params = AgentParams(cache_dir=tmp_path / "c")
    paper = protocol_rules(Protocol.PAPER, ProtocolsParams())
    agent = build_agent(
        parse_agent_spec(f"replay:{lines}"), paper.agent_setup(agent_params, tmp_path / "none")
    )
    assert agent.model == "lines.txt" and "robot.knock_on()" in agent.prompt_text
    assert not isinstance(agent.backend, CachedBackend)
    with pytest.raises(FileNotFoundError, match="replay file"):
        build_agent(parse_agent_spec("replay:/nonexistent.txt"), paper.agent_setup(AgentParams(), tmp_path))

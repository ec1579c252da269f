"""LLM backends under hostile input: a model folder that asks to run its own code, a server that
trickles its answer, malformed replies and escape sequences in what a server sends back."""

from __future__ import annotations

import json
import subprocess
import sys
import tracemalloc
from pathlib import Path

import pytest
from helpers_deadline import finishes_within
from helpers_llm_server import completion_reply, flooding_server, scripted_server, trickling_server

from benchmarks.workspace import REPO_ROOT
from pipeline.agent.backends.base import CompletionRequest, LLMBackendError, LLMServerDown, ReplyTooLong
from pipeline.agent.backends.cache import CachedBackend
from pipeline.agent.backends.openai_server import MalformedAPIKey, OpenAIBackend, reply_bounds
from pipeline.cli import main
from pipeline.params import load_params

REQUEST = CompletionRequest(prompt="Human: hi\nAI:", max_tokens=16, seed=3)


def backend(url: str, **kwargs: object) -> OpenAIBackend:
    options = {
        "api_key": None,
        "mode": "completion",
        "timeout_s": 2.0,
        "retries": 0,
        "backoff_s": 0.01,
        "grammar_field": "grammar",
        **kwargs,
    }
    return OpenAIBackend("tiny-model", base_url=url, **options)  # type: ignore[arg-type]


# ---- 2. a model folder's own code is never run ----------------------------------------------------
REMOTE_CODE = """
from pathlib import Path
Path({marker!r}).write_text("the folder's code ran")
from transformers import LlamaConfig
class RemoteConfig(LlamaConfig):
    model_type = "matcha-remote-llama"
"""


def remote_code_folder(tmp_path: Path, config_file: str) -> Path:
    """A transformers model folder (a real Llama config, saved) whose `config_file` names Python code
    of the folder to load it with (`auto_map`), as a downloaded repository can. The code, if run,
    writes `tmp_path/code-was-run` (transformers runs a copy of it from its own module cache)."""
    from transformers import LlamaConfig

    folder = tmp_path / "downloaded-model"
    LlamaConfig(
        hidden_size=16, intermediate_size=32, num_hidden_layers=1, num_attention_heads=2
    ).save_pretrained(folder)
    (folder / "configuration_remote.py").write_text(REMOTE_CODE.format(marker=str(tmp_path / "code-was-run")))
    code = {
        "AutoConfig": "configuration_remote.RemoteConfig",
        "AutoModelForCausalLM": "configuration_remote.X",
    }
    path = folder / config_file
    document = json.loads(path.read_text()) if path.is_file() else {}
    document["auto_map"] = code
    if config_file == "config.json":
        document["model_type"] = (
            "matcha-remote-llama"  # unknown to transformers: only the folder's code reads it
        )
    path.write_text(json.dumps(document))
    return folder


@pytest.mark.parametrize("config_file", ["config.json", "tokenizer_config.json"])
def test_an_hf_folder_asking_to_run_its_code_is_refused_even_when_stdin_says_yes(tmp_path, config_file):
    folder = remote_code_folder(tmp_path, config_file)
    load = f"from pipeline.agent.backends.hf import HFBackend; HFBackend({str(folder)!r}, n_threads=1)"
    done = subprocess.run(
        [sys.executable, "-c", load],
        cwd=REPO_ROOT,
        input="y\n" * 20,  # `yes | matcha generate ...`
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert not (tmp_path / "code-was-run").exists(), "the model folder's own Python code was executed"
    assert done.returncode != 0
    assert f"{folder / config_file}" in done.stderr and "auto_map" in done.stderr
    assert "never runs code from a model folder" in done.stderr


# ---- 4. a whole-request deadline -----------------------------------------------------------------
@pytest.mark.parametrize("part", ["headers", "body"])
def test_a_server_that_trickles_one_byte_a_second_is_cut_at_the_request_deadline(part):
    with trickling_server(part, interval_s=0.3) as url:
        client = backend(url, timeout_s=1.5, retries=1, backoff_s=0.01)
        raised, seconds = finishes_within(20, lambda: client.complete(REQUEST))
    assert isinstance(raised, LLMServerDown), raised  # counted by generate.stop_after_failures
    assert "no complete answer within 1.5 s" in str(raised)
    assert seconds < 2 * 1.5 + 2


def test_a_silent_server_costs_the_stated_worst_case_and_the_defaults_keep_it_under_a_minute():
    with trickling_server(interval_s=3600) as url:  # accepts, then never says a thing
        client = backend(url, timeout_s=0.4, retries=2, backoff_s=0.1)
        raised, seconds = finishes_within(20, lambda: client.complete(REQUEST))
    assert isinstance(raised, LLMServerDown)
    assert client.worst_case_s == pytest.approx(3 * 0.4 + 0.1 + 0.2)
    assert client.worst_case_s <= seconds < client.worst_case_s + 1.0
    defaults = OpenAIBackend.from_params("m", load_params(REPO_ROOT / "params.yaml").agent.openai)
    assert defaults.worst_case_s < 60, "params.yaml: a silent server would cost a minute per episode"


# ---- 8. a malformed reply is a named error and never cached -----------------------------------
MALFORMED = [
    ({"choices": [{"text": 123}]}, r"choices\[0\]\.text must be text, got 123 \(int\)"),
    ({"choices": [{"message": "ok"}]}, r"without choices\[0\]\.text"),
    ({"choices": {"text": "ok"}}, r"choices must be a non-empty list"),
    ({"choices": [{"text": "ok"}], "usage": {"prompt_tokens": "many"}}, r"usage\.prompt_tokens must be"),
    ({"choices": [{"text": "ok"}], "usage": []}, r"usage must be a mapping"),
    ([1, 2], r"the reply must be a JSON object"),
]


@pytest.mark.parametrize(("reply", "message"), MALFORMED)
def test_a_malformed_reply_is_a_named_error_and_is_never_cached(tmp_path, reply, message):
    with scripted_server() as (url, script):
        script.replies.append((200, reply, 0.0))
        script.default = (200, completion_reply("robot.knock_on(red block)"), 0.0)
        cached = CachedBackend(backend(url), tmp_path / "cache")
        with pytest.raises(LLMBackendError, match=message):
            cached.complete(REQUEST)
        assert not list((tmp_path / "cache").rglob("*.json")), "the malformed reply was cached"
        assert cached.complete(REQUEST).text == "robot.knock_on(red block)"  # the fixed server is asked
        assert len(script.requests) == 2


def test_a_damaged_cache_entry_with_a_wrong_type_is_asked_again(tmp_path):
    with scripted_server() as (url, script):
        script.default = (200, completion_reply("robot.touch(red block)"), 0.0)
        cached = CachedBackend(backend(url), tmp_path / "cache")
        cached.complete(REQUEST)
        (entry,) = (tmp_path / "cache").rglob("*.json")
        entry.write_text(json.dumps({**json.loads(entry.read_text()), "text": 123}))
        answer = cached.complete(REQUEST)
    assert (answer.text, answer.cached, len(script.requests)) == ("robot.touch(red block)", False, 2)


# ---- 3. what a server sends back never reaches the terminal raw -------------------------------
ESCAPES = "\x1b[2J\x1b]0;owned\x07\x1b]8;;http://evil.example\x1b\\click\x1b]8;;\x1b\\\r\x9b"


@pytest.mark.parametrize("status", [400, 500])
def test_server_error_bodies_are_quoted_with_control_characters_visible(status):
    with scripted_server() as (url, script):
        script.default = (status, f'{{"error": "{ESCAPES}"}}'.encode(), 0.0)  # raw, as a server may
        with pytest.raises(LLMBackendError) as caught:
            backend(url).complete(REQUEST)
    message = str(caught.value)
    assert not any(ord(c) < 32 or 0x7F <= ord(c) < 0xA0 for c in message), repr(message)
    assert "\\x1b[2J" in message and "\\x07" in message


# ---- 5. a reply longer than its max_tokens allows is cut, named and never cached -------------------
def test_a_server_that_sends_a_gibibyte_is_cut_at_the_reply_bound_and_nothing_is_cached(tmp_path):
    _, max_bytes = reply_bounds(REQUEST.max_tokens)
    with flooding_server() as (url, flood):
        cached = CachedBackend(backend(url, retries=2), tmp_path / "cache")
        tracemalloc.start()
        try:
            raised, _ = finishes_within(10, lambda: cached.complete(REQUEST))
            _, peak = tracemalloc.get_traced_memory()
        finally:
            tracemalloc.stop()
    assert isinstance(raised, ReplyTooLong), raised
    assert f"sent more than the {max_bytes} bytes a reply for max_tokens=16 may have" in str(raised)
    assert len(str(raised)) < 500
    assert peak < 8 * 2**20, f"{peak} bytes held while reading a reply bound to {max_bytes}"
    assert len(flood.sent) == 1, "a reply too long was asked again"
    assert not (tmp_path / "cache").exists() or not list((tmp_path / "cache").rglob("*"))


def test_an_answer_of_more_characters_than_max_tokens_allow_is_named_and_never_cached(tmp_path):
    characters, _ = reply_bounds(REQUEST.max_tokens)
    with scripted_server() as (url, script):
        script.default = (200, completion_reply("a" * (characters + 1)), 0.0)
        cached = CachedBackend(backend(url), tmp_path / "cache")
        too_long = rf"an answer of {characters + 1} characters, more than the {characters}"
        with pytest.raises(ReplyTooLong, match=too_long) as caught:
            cached.complete(REQUEST)
    assert len(str(caught.value)) < 500
    assert not list((tmp_path / "cache").rglob("*.json"))


# ---- 6. an API key a header cannot carry is refused before any request, and never shown ------------
SECRET = "sk-live-abcdef123456"
MALFORMED_KEYS = [
    (SECRET + "\n", "ends with a line break"),
    (SECRET + "\r\n", "ends with a line break"),
    (SECRET[:7] + "\r\n" + SECRET[7:], "holds a line break (CR or LF) at character 8"),
    (SECRET[:7] + " " + SECRET[7:], "holds a space, control or non-ASCII character at character 8"),
    (SECRET + "é", "holds a space, control or non-ASCII character at character 21"),
]


@pytest.mark.parametrize(("key", "problem"), MALFORMED_KEYS)
def test_a_malformed_api_key_is_a_named_error_before_any_request_and_never_shown(key, problem):
    with scripted_server() as (url, script):
        script.default = (200, completion_reply("robot.touch(red block)"), 0.0)
        with pytest.raises(MalformedAPIKey) as caught:
            backend(url, api_key=key).complete(REQUEST)
        assert script.requests == []
    message = str(caught.value)
    assert message.startswith(f"OPENAI_API_KEY {problem}") and "the key is not shown" in message
    assert SECRET[:7] not in message and SECRET[7:] not in message


def test_matcha_episode_refuses_a_malformed_key_before_anything_runs(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("OPENAI_API_KEY", SECRET + "\n")
    out = tmp_path / "episode.mcap"
    arguments = ["--protocol", "paper", "--agent", "openai:m", "--sound-mode", "distinct", "--seed", "1"]
    status = main(["--params", str(REPO_ROOT / "params.yaml"), "episode", *arguments, "--out", str(out)])
    captured = capsys.readouterr()
    assert status == 2 and "matcha episode: error: OPENAI_API_KEY ends with a line break" in captured.err
    assert SECRET not in captured.out + captured.err
    assert not out.exists()


def test_a_server_url_holding_a_password_is_refused_without_showing_it():
    with pytest.raises(ValueError, match=r"holds a user name or password") as caught:
        backend(f"http://user:{SECRET}@127.0.0.1:9/v1")
    assert SECRET not in str(caught.value)

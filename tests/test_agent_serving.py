"""A fine-tuned agent folder served by a real OpenAI-compatible server (llama-cpp-python's
`llama_cpp.server`): in chat mode with the prompt it was trained with it is the same agent as the
in-process `finetuned` one; any other pairing warns (`AgentPairingWarning`)."""

from __future__ import annotations

import dataclasses
import json
import shutil
import warnings
from collections.abc import Iterator
from pathlib import Path

import pytest
from test_export import pipeline_root  # noqa: F401  (fixture: a folder with sound model and calibration)

from benchmarks.llama_server import served
from pipeline.agent.agent_folder import (
    AGENT_GGUF,
    AGENT_MANIFEST,
    NotAnAgentFolder,
    Serving,
    agent_manifest,
    read_manifest,
    serving,
    write_manifest,
)
from pipeline.agent.observers import EpisodeEvents
from pipeline.agent.prompt import PromptTemplate
from pipeline.agent.serving import AgentPairingWarning
from pipeline.agent.spec import AgentSetup, build_agent, parse_agent_spec
from pipeline.episodes.episode import run_episode
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec
from pipeline.params import AgentParams, OpenAIParams, PaperProtocolParams, ProtocolsParams, load_params
from pipeline.protocols import protocol_rules
from pipeline.types import Protocol

AGENT_PROMPT = "finetuned"  # the template the agent folder says it was trained with
SEEDS = (1000, 1001)


def make_agent_folder(folder: Path, prompt: PromptTemplate) -> Path:
    """An agent folder whose agent.gguf is a copy of the base SmolLM2 GGUF (an untrained agent is
    still one model; a file of its own, so the in-process agent gets a llama.cpp instance of its own),
    with the manifest `matcha finetune` writes."""
    from pipeline.agent.backends.gguf import default_model_path

    base = default_model_path()
    folder.mkdir(parents=True)
    shutil.copyfile(base, folder / AGENT_GGUF)
    trained = {"name": prompt.name, "sha256": prompt.sha256}
    dataset = {"path": "datasets/demonstrations", "sha256": "0" * 64}
    write_manifest(
        folder, agent_manifest(base, prompt=trained, dataset=dataset, training={"seed": 0}, trained_on={})
    )
    return folder


@pytest.fixture(scope="module")
def agent_folder(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return make_agent_folder(tmp_path_factory.mktemp("served") / "agent", PromptTemplate.load(AGENT_PROMPT))


@pytest.fixture(scope="module")
def server(agent_folder: Path, tmp_path_factory: pytest.TempPathFactory) -> Iterator[str]:
    """`python -m llama_cpp.server` serving the folder's agent.gguf (named by its path), without its
    default repeat penalty, as the README says; its base URL."""
    with served(agent_folder / AGENT_GGUF, log=tmp_path_factory.mktemp("server") / "server.log") as url:
        yield url


def paper_setup(params: AgentParams, prompt: str = AGENT_PROMPT) -> AgentSetup:
    """What agents are built from under the paper protocol with prompt template `prompt`."""
    rules = protocol_rules(Protocol.PAPER, ProtocolsParams(paper=PaperProtocolParams(prompt=prompt)))
    return rules.agent_setup(params, Path("no-calibration"))


def served_spec(agent_folder: Path) -> str:
    return f"openai:{agent_folder / AGENT_GGUF}"


@pytest.mark.slow
def test_served_in_chat_mode_with_its_prompt_it_is_the_in_process_agent(
    pipeline_root: Path,  # noqa: F811
    agent_folder: Path,
    server: str,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    monkeypatch.delenv("OPENAI_BASE_URL", raising=False)
    params = load_params(pipeline_root / "params.yaml")
    agent = dataclasses.replace(
        params.agent,
        cache=False,
        hf=dataclasses.replace(params.agent.hf, model_dir=agent_folder, runtime="llama_cpp"),
        openai=dataclasses.replace(
            params.agent.openai, base_url=server, mode="chat", retries=0, timeout_s=60
        ),
    )
    protocols = dataclasses.replace(
        params.protocols, paper=dataclasses.replace(params.protocols.paper, prompt=AGENT_PROMPT)
    )
    world = dataclasses.replace(params.world, objects=2)
    params = dataclasses.replace(params, agent=agent, protocols=protocols, world=world)
    runtime = EpisodeRuntime(params, render=False, root=pipeline_root)

    def agent_lines(agent_spec: str, seed: int) -> list[str]:
        events = EpisodeEvents()
        outcome = run_episode(EpisodeSpec(agent_spec, "distinct", seed, Protocol.PAPER), runtime, events)
        assert outcome.complete, outcome.error
        return [turn.text for turn in events.turns if turn.speaker in ("ai", "explanation")]

    with warnings.catch_warnings():
        warnings.simplefilter("error", AgentPairingWarning)  # the right pairing says nothing
        in_process = [agent_lines("finetuned", seed) for seed in SEEDS]
        served = [agent_lines(served_spec(agent_folder), seed) for seed in SEEDS]
    assert all(in_process) and served == in_process


@pytest.mark.parametrize(
    ("mode", "prompt", "advice"),
    [
        ("completion", AGENT_PROMPT, "set agent.openai.mode: chat"),
        ("chat", "official", f"set protocols.paper.prompt: {AGENT_PROMPT}"),
    ],
)
def test_completion_mode_or_another_prompt_warns(
    agent_folder: Path, mode: str, prompt: str, advice: str
) -> None:
    params = AgentParams(cache=False, openai=OpenAIParams(mode=mode))  # type: ignore[arg-type]
    with pytest.warns(AgentPairingWarning) as caught:
        build_agent(parse_agent_spec(served_spec(agent_folder)), paper_setup(params, prompt))
    message = str(caught[0].message)
    assert f"fine-tuned agent of {agent_folder}" in message and advice in message
    assert f"needs mode 'chat' and prompt template {AGENT_PROMPT!r}" in message


def test_a_model_served_under_an_alias_is_checked_through_agent_folder(agent_folder: Path) -> None:
    alias = AgentParams(cache=False, openai=OpenAIParams(mode="completion"))
    with warnings.catch_warnings():
        warnings.simplefilter("error", AgentPairingWarning)
        build_agent(parse_agent_spec("openai:my-agent"), paper_setup(alias))  # nothing says what it is
        right = AgentParams(cache=False, openai=OpenAIParams(mode="chat", agent_folder=agent_folder))
        build_agent(parse_agent_spec("openai:my-agent"), paper_setup(right))
    wrong = AgentParams(cache=False, openai=OpenAIParams(mode="completion", agent_folder=agent_folder))
    with pytest.warns(AgentPairingWarning, match="agent.openai.mode: chat"):
        build_agent(parse_agent_spec("openai:my-agent"), paper_setup(wrong))


def test_a_grammar_constrained_served_agent_warns(agent_folder: Path) -> None:
    """The in-process agent decodes unconstrained: +grammar makes the served one another agent."""
    params = AgentParams(cache=False, openai=OpenAIParams(mode="chat"))
    with pytest.warns(AgentPairingWarning, match=r"configured with \+grammar .*drop \+grammar") as caught:
        build_agent(parse_agent_spec(f"{served_spec(agent_folder)}+grammar"), paper_setup(params))
    assert "mode 'completion'" not in str(caught[0].message)  # the mode and prompt are right


def test_agent_folder_must_name_an_agent_folder(tmp_path: Path) -> None:
    params = AgentParams(cache=False, openai=OpenAIParams(mode="chat", agent_folder=tmp_path))
    with pytest.raises(NotAnAgentFolder, match=f"{tmp_path} is not a fine-tuned agent folder"):
        build_agent(parse_agent_spec("openai:my-agent"), paper_setup(params))


def test_a_template_changed_since_training_warns(tmp_path: Path) -> None:
    trained = PromptTemplate(name=AGENT_PROMPT, text="an earlier version of the template\n")
    folder = make_agent_folder(tmp_path / "agent", trained)
    params = AgentParams(cache=False, openai=OpenAIParams(mode="chat"))
    with pytest.warns(AgentPairingWarning, match="has changed since the agent was trained"):
        build_agent(parse_agent_spec(served_spec(folder)), paper_setup(params))


def test_the_manifest_says_how_to_serve_and_older_manifests_mean_the_same(agent_folder: Path) -> None:
    template = PromptTemplate.load(AGENT_PROMPT)
    manifest = read_manifest(agent_folder)
    assert manifest["serving"] == {"mode": "chat", "prompt": AGENT_PROMPT, "prompt_sha256": template.sha256}
    assert serving(manifest) == Serving(mode="chat", prompt=AGENT_PROMPT, prompt_sha256=template.sha256)
    older = {key: value for key, value in manifest.items() if key != "serving"}
    assert serving(older) == serving(manifest)
    assert json.loads((agent_folder / AGENT_MANIFEST).read_text()) == manifest

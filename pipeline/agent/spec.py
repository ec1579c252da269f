"""Agent spec strings (`bayes`, `gguf+grammar`, `openai:<model>`, `finetuned`, `hf:<dir>` ...) → agents."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.agent.base import Agent
from pipeline.params import AgentParams
from pipeline.types import Protocol

if TYPE_CHECKING:
    from pipeline.agent.backends.base import Backend
    from pipeline.agent.prompt import PromptTemplate

PLANNERS = ("bayes", "sound_rule", "random")
LLM_BACKENDS = ("gguf", "openai", "replay", "hf", "finetuned")  # finetuned: hf with agent.hf.model_dir
GRAMMAR_SUFFIX = "+grammar"
ARGUMENT_NAMES = {"openai": "model", "replay": "file", "hf": "dir"}  # the backends that need one


@dataclass(frozen=True)
class AgentSpec:
    """A parsed spec: the kind, its argument (model or file) and whether decoding is constrained."""

    text: str
    kind: str
    argument: str | None
    grammar: bool


def parse_agent_spec(text: str) -> AgentSpec:
    """Read `<kind>[:<argument>][+grammar]`; an unknown kind is an error listing the valid ones."""
    body, grammar = text.strip(), False
    if body.endswith(GRAMMAR_SUFFIX):
        body, grammar = body[: -len(GRAMMAR_SUFFIX)], True
    kind, _, argument = body.partition(":")
    valid = ", ".join(
        [*PLANNERS, "gguf", "gguf:<path>", "openai:<model>", "replay:<file>", "finetuned", "hf:<dir>"]
    )
    if kind not in PLANNERS + LLM_BACKENDS:
        raise ValueError(f"unknown agent {text!r}; valid agents: {valid} (LLMs may add {GRAMMAR_SUFFIX})")
    if kind in PLANNERS and (argument or grammar):
        raise ValueError(f"agent {text!r}: the planner {kind!r} takes no argument and no {GRAMMAR_SUFFIX}")
    if kind in ARGUMENT_NAMES and not argument:
        raise ValueError(f"agent {text!r} needs an argument: {kind}:<{ARGUMENT_NAMES[kind]}>")
    if kind == "finetuned" and argument:
        raise ValueError(f"agent {text!r}: finetuned takes no argument (use hf:<dir> for another folder)")
    if kind in ("replay", "hf", "finetuned") and grammar:
        raise ValueError(f"agent {text!r}: {kind} cannot be grammar-constrained")
    return AgentSpec(text=text.strip(), kind=kind, argument=argument or None, grammar=grammar)


def agent_model_files(text: str, agent_params: AgentParams) -> list[Path]:
    """The model files of a `finetuned` or `hf:<dir>` agent (what its recordings depend on), else []."""
    spec = parse_agent_spec(text)
    if spec.kind not in ("hf", "finetuned"):
        return []
    folder = Path(spec.argument) if spec.argument else agent_params.hf.model_dir
    return sorted(path for path in folder.rglob("*") if path.is_file())


def build_agent(text: str, agent_params: AgentParams, *, protocol: Protocol, likelihood_path: Path) -> Agent:
    """The agent for spec `text` under `protocol`, configured by the `agent` section of params.yaml
    (bayes: the protocol's sentence likelihoods; LLMs: the protocol's prompt)."""
    spec = parse_agent_spec(text)
    if spec.kind == "random":
        from pipeline.agent.planners.random_planner import RandomPlanner

        return RandomPlanner(spec.text, max_actions=agent_params.random.max_actions)
    if spec.kind == "sound_rule":
        from pipeline.agent.planners.sound_rule import SoundRulePlanner

        return SoundRulePlanner(spec.text)
    if spec.kind == "bayes":
        from pipeline.agent.planners.bayes import BayesPlanner
        from pipeline.perception.likelihood import SentenceLikelihood

        return BayesPlanner(
            SentenceLikelihood.load(likelihood_path, protocol),
            spec.text,
            confidence=agent_params.bayes.confidence,
            max_actions=agent_params.bayes.max_actions,
            knows_sound_mode=agent_params.bayes.knows_sound_mode,
        )
    return _build_llm_agent(spec, agent_params, protocol)


def _fine_tuned_backend(
    spec: AgentSpec, agent_params: AgentParams, template: PromptTemplate
) -> tuple[Backend, PromptTemplate]:
    """The backend of a `finetuned` / `hf:<dir>` agent and the prompt template it reads.

    A fine-tuned agent folder reads the template it was trained with (a changed one is an error).
    """
    from pipeline.agent.backends.hf import GGUFChatBackend, HFBackend
    from pipeline.agent.prompt import PromptTemplate

    hf = agent_params.hf
    folder = Path(spec.argument) if spec.argument else hf.model_dir
    if hf.runtime == "llama_cpp" and (folder / "agent.json").is_file():
        backend = GGUFChatBackend(folder, n_ctx=agent_params.gguf.n_ctx, n_threads=hf.n_threads)
    else:
        backend = HFBackend(folder, n_threads=hf.n_threads)
    if backend.manifest is None:
        return backend, template
    trained = PromptTemplate.load(backend.manifest["prompt"]["name"])
    if trained.sha256 != backend.manifest["prompt"]["sha256"]:
        raise ValueError(
            f"{folder}: trained with prompt template {trained.name!r} sha256 "
            f"{backend.manifest['prompt']['sha256'][:12]}, but that template has changed since"
        )
    return backend, trained


def _build_llm_agent(spec: AgentSpec, agent_params: AgentParams, protocol: Protocol) -> Agent:
    from pipeline.agent.backends.cache import CachedBackend
    from pipeline.agent.llm_agent import LLMAgent
    from pipeline.agent.prompt import PromptTemplate

    backend: Backend
    template = PromptTemplate.load(agent_params.prompts.of(protocol))
    if spec.kind in ("hf", "finetuned"):
        backend, template = _fine_tuned_backend(spec, agent_params, template)
    elif spec.kind == "replay":
        from pipeline.agent.backends.replay import ReplayBackend

        backend = ReplayBackend(str(spec.argument))
    elif spec.kind == "gguf":
        from pipeline.agent.backends.gguf import GGUFBackend

        gguf = agent_params.gguf
        backend = GGUFBackend(spec.argument or gguf.model, n_ctx=gguf.n_ctx, n_threads=gguf.n_threads)
    else:
        from pipeline.agent.backends.openai_server import OpenAIBackend

        backend = OpenAIBackend.from_params(str(spec.argument), agent_params.openai)
    if spec.kind != "replay" and agent_params.cache:
        backend = CachedBackend(backend, agent_params.cache_dir)
    return LLMAgent(
        spec.text,
        backend,
        template,
        max_tokens=agent_params.max_tokens,
        explain_max_tokens=agent_params.explain_max_tokens,
        temperature=agent_params.temperature,
        grammar=spec.grammar or agent_params.grammar,
    )

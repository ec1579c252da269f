"""Agent spec strings (`bayes`, `gguf+grammar`, `openai:<model>`, `replay:<file>` ...) → agents."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from pipeline.agent.base import Agent
from pipeline.params import AgentParams
from pipeline.types import Protocol

PLANNERS = ("bayes", "sound_rule", "random")
LLM_BACKENDS = ("gguf", "openai", "replay")
GRAMMAR_SUFFIX = "+grammar"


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
    valid = ", ".join([*PLANNERS, "gguf", "gguf:<path>", "openai:<model>", "replay:<file>"])
    if kind not in PLANNERS + LLM_BACKENDS:
        raise ValueError(f"unknown agent {text!r}; valid agents: {valid} (LLMs may add {GRAMMAR_SUFFIX})")
    if kind in PLANNERS and (argument or grammar):
        raise ValueError(f"agent {text!r}: the planner {kind!r} takes no argument and no {GRAMMAR_SUFFIX}")
    if kind in ("openai", "replay") and not argument:
        raise ValueError(
            f"agent {text!r} needs an argument: {kind}:<{'model' if kind == 'openai' else 'file'}>"
        )
    if kind == "replay" and grammar:
        raise ValueError(f"agent {text!r}: replay plays lines back and cannot be grammar-constrained")
    return AgentSpec(text=text.strip(), kind=kind, argument=argument or None, grammar=grammar)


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
        )
    return _build_llm_agent(spec, agent_params, protocol)


def _build_llm_agent(spec: AgentSpec, agent_params: AgentParams, protocol: Protocol) -> Agent:
    from pipeline.agent.backends.base import Backend
    from pipeline.agent.backends.cache import CachedBackend
    from pipeline.agent.llm_agent import LLMAgent
    from pipeline.agent.prompt import PromptTemplate

    backend: Backend
    if spec.kind == "replay":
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
        PromptTemplate.load(agent_params.prompts.of(protocol)),
        max_tokens=agent_params.max_tokens,
        explain_max_tokens=agent_params.explain_max_tokens,
        temperature=agent_params.temperature,
        grammar=spec.grammar or agent_params.grammar,
    )

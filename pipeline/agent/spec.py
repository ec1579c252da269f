"""Agent spec strings (`bayes`, `gguf+grammar`, `openai:<model>`, `finetuned`, `hf:<dir>` ...) → agents.

`AGENT_KINDS` is the one registry of agent kinds: each kind's builder, its argument and whether it
takes `+grammar`. Parsing, the help text and the error messages are derived from it, so adding an
agent is adding one entry. `external:<name>` names an agent that lives outside the project (driving
the Gymnasium environment, `pipeline.gym`): it has a spec, so its recordings get setting names like
any other, but nothing here can build it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from pipeline.agent.base import Agent
from pipeline.agent.prompt import PromptTemplate
from pipeline.agent.rules import ChatRules
from pipeline.params import AgentParams

if TYPE_CHECKING:
    from pipeline.agent.backends.base import Backend
    from pipeline.agent.planners.outcomes import Likelihood

GRAMMAR_SUFFIX = "+grammar"
EXTERNAL_KIND = "external"  # agents that live outside the project (they drive pipeline.gym)


@dataclass(frozen=True)
class AgentSpec:
    """A parsed spec: the kind, its argument (model, file or folder) and whether decoding is constrained."""

    text: str
    kind: str
    argument: str | None
    grammar: bool

    def __str__(self) -> str:
        return self.text


@dataclass(frozen=True)
class AgentSetup:
    """What agents are built from: the `agent` section of params.yaml and their protocol's parts."""

    params: AgentParams
    rules: ChatRules  # the protocol's conversation rules (LLM agents render and read by them)
    prompt: PromptTemplate  # the protocol's few-shot prompt
    likelihood: Callable[[], Likelihood]  # the protocol's sentence likelihoods (loaded for bayes only)
    materials_heard: Callable[[str], set[str]]  # what a knock sentence says (sound_rule)


@dataclass(frozen=True)
class AgentKind:
    """One kind of agent: how to build it and what its spec may carry."""

    build: Callable[[AgentSpec, AgentSetup], Agent]
    argument: str | None = None  # name of the argument after ':' (None: takes none)
    argument_required: bool = False
    grammar: bool = False  # may be constrained with +grammar
    runs_here: bool = True  # False: the agent lives outside the project (`matcha episode` cannot run it)
    check: Callable[[], None] | None = None  # what must hold before one is built (raises saying why)

    def usage(self, name: str) -> str:
        if self.argument is None:
            return name
        return f"{name}:<{self.argument}>" if self.argument_required else f"{name}[:<{self.argument}>]"


def _random(spec: AgentSpec, setup: AgentSetup) -> Agent:
    from pipeline.agent.planners.random_planner import RandomPlanner

    return RandomPlanner(spec.text, max_actions=setup.params.random.max_actions)


def _sound_rule(spec: AgentSpec, setup: AgentSetup) -> Agent:
    from pipeline.agent.planners.sound_rule import SoundRulePlanner

    return SoundRulePlanner(setup.materials_heard, spec.text)


def _bayes(spec: AgentSpec, setup: AgentSetup) -> Agent:
    from pipeline.agent.planners.bayes import BayesPlanner

    bayes = setup.params.bayes
    return BayesPlanner(
        setup.likelihood(),
        spec.text,
        confidence=bayes.confidence,
        max_actions=bayes.max_actions,
        knows_sound_mode=bayes.knows_sound_mode,
        slip_rate=bayes.slip_rate,
    )


def _llm(backend: Callable[[AgentSpec, AgentParams], Backend], cached: bool = True):
    """The builder of an LLM agent whose backend `backend` makes (wrapped in the response cache)."""

    def build(spec: AgentSpec, setup: AgentSetup) -> Agent:
        from pipeline.agent.backends.cache import CachedBackend
        from pipeline.agent.llm_agent import LLMAgent

        inner = backend(spec, setup.params)
        wrapped = CachedBackend(inner, setup.params.cache_dir) if cached and setup.params.cache else inner
        return LLMAgent(
            spec.text, wrapped, setup.prompt, setup.rules, grammar=spec.grammar or setup.params.grammar
        )

    return build


def _gguf(spec: AgentSpec, params: AgentParams) -> Backend:
    from pipeline.agent.backends.gguf import GGUFBackend

    return GGUFBackend(
        spec.argument or params.gguf.model, n_ctx=params.gguf.n_ctx, n_threads=params.gguf.n_threads
    )


def _openai(spec: AgentSpec, params: AgentParams) -> Backend:
    from pipeline.agent.backends.openai_server import OpenAIBackend

    return OpenAIBackend.from_params(str(spec.argument), params.openai)


def _openai_agent(spec: AgentSpec, setup: AgentSetup) -> Agent:
    """An `openai:<model>` agent; one that serves a fine-tuned agent folder with another mode or prompt
    than the folder needs, or with +grammar, warns (`pipeline.agent.serving.AgentPairingWarning`)."""
    from pipeline.agent.serving import check_pairing

    check_pairing(
        str(spec.argument), setup.params.openai, setup.prompt, str(setup.rules.name), grammar=spec.grammar
    )
    return _llm(_openai)(spec, setup)


def _check_openai_key() -> None:
    """Refuse an OPENAI_API_KEY that a header cannot carry before anything runs (the key never shown)."""
    from pipeline.agent.backends.openai_server import api_key_from_environment

    api_key_from_environment()


def _replay(spec: AgentSpec, params: AgentParams) -> Backend:
    from pipeline.agent.backends.replay import ReplayBackend

    return ReplayBackend(str(spec.argument))


def fine_tuned_folder(spec: AgentSpec, params: AgentParams) -> Path:
    """The model folder of a `finetuned` (agent.hf.model_dir) or `hf:<dir>` agent."""
    return Path(spec.argument) if spec.argument else params.hf.model_dir


def _fine_tuned(spec: AgentSpec, setup: AgentSetup) -> Agent:
    """A fine-tuned agent folder (written by `matcha finetune`; any other folder is a
    `NotAnAgentFolder`), reading the prompt template it was trained with (a template changed since
    is an error)."""
    from pipeline.agent.agent_folder import trained_template
    from pipeline.agent.backends.cache import CachedBackend
    from pipeline.agent.backends.gguf import GGUFChatBackend
    from pipeline.agent.backends.hf import HFBackend
    from pipeline.agent.llm_agent import LLMAgent

    params = setup.params
    folder = fine_tuned_folder(spec, params)
    model: GGUFChatBackend | HFBackend
    if params.hf.runtime == "llama_cpp":
        model = GGUFChatBackend(folder, n_ctx=params.gguf.n_ctx, n_threads=params.hf.n_threads)
    else:
        model = HFBackend(folder, n_threads=params.hf.n_threads)
    template = trained_template(folder, model.manifest)
    backend: Backend = CachedBackend(model, params.cache_dir) if params.cache else model
    return LLMAgent(spec.text, backend, template, setup.rules)


def _external(spec: AgentSpec, setup: AgentSetup) -> Agent:
    raise ValueError(external_refusal(spec))


def external_refusal(spec: AgentSpec) -> str:
    """Why an agent of a kind that lives outside the project cannot be run here."""
    return (
        f"agent {spec.text!r} lives outside the project: drive the Gymnasium environment with it "
        "(`import pipeline.gym`, then gymnasium.make('matcha/ChatTabletop-v0')) and record its "
        "episodes with pipeline.gym.RecordEpisode; `matcha episode` and `matcha generate` cannot run it"
    )


AGENT_KINDS: dict[str, AgentKind] = {
    "bayes": AgentKind(_bayes),
    "sound_rule": AgentKind(_sound_rule),
    "random": AgentKind(_random),
    "gguf": AgentKind(_llm(_gguf), argument="path", grammar=True),
    "openai": AgentKind(
        _openai_agent, argument="model", argument_required=True, grammar=True, check=_check_openai_key
    ),
    "replay": AgentKind(_llm(_replay, cached=False), argument="file", argument_required=True),
    "finetuned": AgentKind(_fine_tuned),  # agent.hf.model_dir
    "hf": AgentKind(_fine_tuned, argument="dir", argument_required=True),
    EXTERNAL_KIND: AgentKind(_external, argument="name", argument_required=True, runs_here=False),
}
PLANNER_KINDS = ("bayes", "sound_rule", "random")  # the agents that are not language models


def valid_agents() -> str:
    """Every kind's usage, for help texts and errors."""
    return ", ".join(kind.usage(name) for name, kind in AGENT_KINDS.items())


def parse_agent_spec(text: str, *, runnable: bool = False) -> AgentSpec:
    """Read `<kind>[:<argument>][+grammar]`; an invalid spec is an error saying what is valid.

    `runnable=True` also refuses a kind that lives outside the project (`external:<name>`), and runs
    the kind's `check` (an OPENAI_API_KEY a header cannot carry), for the commands that would have
    to build the agent.
    """
    body, grammar = text.strip(), False
    if body.endswith(GRAMMAR_SUFFIX):
        body, grammar = body[: -len(GRAMMAR_SUFFIX)], True
    name, _, argument = body.partition(":")
    kind = AGENT_KINDS.get(name)
    if kind is None:
        raise ValueError(
            f"unknown agent {text!r}; valid agents: {valid_agents()} (some may add {GRAMMAR_SUFFIX})"
        )
    if argument and kind.argument is None:
        raise ValueError(f"agent {text!r}: {name} takes no argument")
    if kind.argument_required and not argument:
        raise ValueError(f"agent {text!r} needs an argument: {kind.usage(name)}")
    if grammar and not kind.grammar:
        raise ValueError(f"agent {text!r}: {name} cannot be grammar-constrained ({GRAMMAR_SUFFIX})")
    spec = AgentSpec(text=text.strip(), kind=name, argument=argument or None, grammar=grammar)
    if runnable and not kind.runs_here:
        raise ValueError(external_refusal(spec))
    if runnable and kind.check is not None:
        kind.check()
    return spec


def agent_model_files(spec: AgentSpec, params: AgentParams) -> list[Path]:
    """The model files of a `finetuned` or `hf:<dir>` agent (what its recordings depend on), else []."""
    if AGENT_KINDS[spec.kind].build is not _fine_tuned:
        return []
    return sorted(path for path in fine_tuned_folder(spec, params).rglob("*") if path.is_file())


def build_agent(spec: AgentSpec, setup: AgentSetup) -> Agent:
    """The agent for `spec`, built from `setup` (its protocol's rules, prompt and likelihoods)."""
    return AGENT_KINDS[spec.kind].build(spec, setup)

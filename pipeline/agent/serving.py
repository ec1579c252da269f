"""A fine-tuned agent served by an OpenAI-compatible server (`openai:<model>`): which agent folder it
serves, and a warning when it is asked in another mode or with another prompt template than it was
trained with, or grammar-constrained (it then answers unlike the in-process `finetuned` agent, which
decodes unconstrained).

llama.cpp's server names its model by the `--model` path unless `--model_alias` is given, so
`openai:models/agent/agent.gguf` is recognised by its name; `agent.openai.agent_folder` names the
folder whatever the model's name.
"""

from __future__ import annotations

import warnings
from pathlib import Path

from pipeline.agent.agent_folder import AGENT_GGUF, Serving, is_agent_folder, read_manifest, serving
from pipeline.agent.prompt import PromptTemplate
from pipeline.params import OpenAIParams


class AgentPairingWarning(UserWarning):
    """An `openai:<model>` agent that serves a fine-tuned agent folder with another mode or prompt
    template than the folder needs, or with `+grammar`."""


def served_agent_folder(model: str, configured: Path | None) -> Path | None:
    """The agent folder an `openai:<model>` agent serves: `agent.openai.agent_folder`, else the folder
    of a model named by the path of an agent folder's agent.gguf; None when neither."""
    if configured is not None:
        return Path(configured)
    path = Path(model)
    if path.name == AGENT_GGUF and path.is_file() and is_agent_folder(path.parent):
        return path.parent
    return None


def mispairings(
    needs: Serving, mode: str, template: PromptTemplate, protocol: str, grammar: bool = False
) -> list[str]:
    """What of the configured mode, prompt template and grammar differs from what the agent needs,
    each with the parameter to set."""
    found = []
    if grammar:
        found.append("+grammar (the in-process agent decodes unconstrained: drop +grammar)")
    if mode != needs.mode:
        found.append(f"mode {mode!r} (set agent.openai.mode: {needs.mode})")
    if template.sha256 != needs.prompt_sha256:
        changed = template.name == needs.prompt
        found.append(
            f"prompt template {template.name!r} sha256 {template.sha256[:12]}"
            + (
                " (the template has changed since the agent was trained: re-run `matcha finetune`)"
                if changed
                else f" (set protocols.{protocol}.prompt: {needs.prompt})"
            )
        )
    return found


def check_pairing(
    model: str, params: OpenAIParams, template: PromptTemplate, protocol: str, grammar: bool = False
) -> None:
    """Warn (`AgentPairingWarning`) when `openai:<model>` serves a fine-tuned agent folder with another
    mode (`params.mode`) or prompt template (`template`, of protocol `protocol`) than the folder
    needs, or grammar-constrained (`grammar`). A model that serves no agent folder is not checked."""
    folder = served_agent_folder(model, params.agent_folder)
    if folder is None:
        return
    needs = serving(read_manifest(folder))
    found = mispairings(needs, params.mode, template, protocol, grammar)
    if found:
        warnings.warn(
            f"openai:{model} serves the fine-tuned agent of {folder}, which needs mode {needs.mode!r} and "
            f"prompt template {needs.prompt!r} sha256 {needs.prompt_sha256[:12]}, but it is configured "
            f"with {' and '.join(found)}: its answers will not be the fine-tuned agent's",
            AgentPairingWarning,
            stacklevel=2,
        )

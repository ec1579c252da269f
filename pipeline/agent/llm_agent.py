"""An agent whose lines come from a language model backend reading the few-shot prompt."""

from __future__ import annotations

from pipeline.agent.backends.base import Backend, CompletionRequest
from pipeline.agent.base import EpisodeContext
from pipeline.agent.grammar import command_gbnf
from pipeline.agent.prompt import PromptTemplate
from pipeline.agent.transcript import Transcript
from pipeline.types import LLMCall


class LLMAgent:
    """Renders the transcript for `backend` (completion text or chat messages) and returns its line.

    With `grammar=True` every command turn is constrained to the scene's executable commands
    (GBNF); the explanation is never constrained.
    """

    def __init__(
        self,
        spec: str,
        backend: Backend,
        template: PromptTemplate,
        *,
        max_tokens: int = 32,
        explain_max_tokens: int = 64,
        temperature: float = 0.0,
        grammar: bool = False,
    ) -> None:
        self.spec = spec
        self.backend = backend
        self.template = template
        self.model = backend.model
        self.prompt_text = template.text
        self.max_tokens = int(max_tokens)
        self.explain_max_tokens = int(explain_max_tokens)
        self.temperature = float(temperature)
        self.grammar = grammar
        self._context = EpisodeContext(seed=0, sound_mode="")

    def start(self, context: EpisodeContext) -> None:
        self._context = context
        self.backend.reset()

    def _render(self, transcript: Transcript) -> str | list[dict[str, str]]:
        if self.backend.mode == "chat":
            return self.template.chat(transcript)
        return self.template.completion(transcript)

    def _ask(self, transcript: Transcript, max_tokens: int, grammar: str | None) -> str:
        request = CompletionRequest(
            prompt=self._render(transcript),
            max_tokens=max_tokens,
            temperature=self.temperature,
            seed=self._context.seed,
            grammar=grammar,
        )
        completion = self.backend.complete(request)
        self._context.on_llm_call(
            LLMCall(
                backend=self.backend.name,
                model=self.model,
                prompt=request.prompt,
                parameters=request.parameters(),
                response=completion.text,
                latency_s=completion.latency_s,
                prompt_tokens=completion.prompt_tokens,
                completion_tokens=completion.completion_tokens,
                cached=completion.cached,
                sim_time=self._context.sim_time(),
            )
        )
        lines = completion.text.strip().splitlines()
        return lines[0].strip() if lines else ""

    def next(self, transcript: Transcript) -> str:
        grammar = command_gbnf(transcript.names) if self.grammar else None
        return self._ask(transcript, self.max_tokens, grammar)

    def explain(self, transcript: Transcript) -> str:
        return self._ask(transcript, self.explain_max_tokens, None)

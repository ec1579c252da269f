"""An agent whose lines come from a language model backend reading the few-shot prompt."""

from __future__ import annotations

from pipeline.agent.backends.base import Backend, CompletionRequest
from pipeline.agent.base import EpisodeContext
from pipeline.agent.grammar import command_gbnf
from pipeline.agent.prompt import PromptTemplate
from pipeline.agent.rules import ChatRules, chat_turns
from pipeline.agent.transcript import Transcript
from pipeline.types import LLMCall, SoundMode


class LLMAgent:
    """Renders the transcript for `backend` as the protocol writes it (completion text) or as chat
    messages, and answers the line the protocol reads from the completion.

    With `grammar=True` every command turn is constrained to the scene's executable commands
    (GBNF); the explanation is never constrained.
    """

    def __init__(
        self,
        spec: str,
        backend: Backend,
        template: PromptTemplate,
        rules: ChatRules,
        *,
        grammar: bool = False,
    ) -> None:
        self.spec = spec
        self.backend = backend
        self.template = template
        self.rules = rules
        self.model = backend.model
        self.prompt_text = template.text
        self.grammar = grammar
        self._context = EpisodeContext(seed=0, sound_mode=SoundMode.DISTINCT)  # until `start`

    def start(self, context: EpisodeContext) -> None:
        self._context = context
        self.backend.reset()

    def _render(self, transcript: Transcript) -> str | list[dict[str, str]]:
        if self.backend.mode == "chat":
            return self.template.chat(chat_turns(self.rules, transcript))
        return self.rules.completion_prompt(self.template.text, transcript)

    def _ask(self, transcript: Transcript, explaining: bool, grammar: str | None) -> str:
        decoding = self.rules.decoding(transcript, explaining)
        request = CompletionRequest(
            prompt=self._render(transcript),
            max_tokens=decoding.max_tokens,
            temperature=decoding.temperature,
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
        return self.rules.answer_line(completion.text)

    def next(self, transcript: Transcript) -> str:
        grammar = command_gbnf(transcript.names) if self.grammar else None
        return self._ask(transcript, False, grammar)

    def explain(self, transcript: Transcript) -> str:
        return self._ask(transcript, True, None)

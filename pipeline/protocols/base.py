"""One object per protocol: everything a protocol decides, built once and passed to the episode."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

from pipeline.agent.prompt import PromptTemplate
from pipeline.agent.rules import ChatRules
from pipeline.agent.spec import AgentSetup
from pipeline.params import AgentParams
from pipeline.perception.likelihood import SentenceLikelihood
from pipeline.perception.sentences import DescriptionContext, SentenceRules
from pipeline.types import Protocol, SoundMode


@dataclass(frozen=True)
class ProtocolRules:
    """A protocol: its conversation (`chat`), its sentence model (`sentences`) and its prompt.

    `weight_mode` and `sound_words` say what the weigh and knock sentences are, as recordings
    record it (`extended`: the weight mode of params.yaml; `paper`: Table 1 phrases, `table1`);
    `wording_table` the paraphrase table of the held-out wording.
    """

    name: Protocol
    title: str  # the heading of its table in the report
    summary: str  # one paragraph under it
    chat: ChatRules
    sentences: SentenceRules
    prompt_name: str
    weight_mode: str
    sound_words: str | None = None
    wording_table: Path | None = None  # `paraphrased`: the table its sentences are reworded by ...
    wording_table_sha256: str = ""  # ... and that file's sha256, as its recordings record them

    @cached_property
    def prompt(self) -> PromptTemplate:
        """The few-shot prompt LLM agents read under this protocol."""
        return PromptTemplate.load(self.prompt_name)

    def likelihood(self, calibration_path: Path) -> SentenceLikelihood:
        """P(sentence | material) under this protocol, from the calibration at `calibration_path`."""
        return SentenceLikelihood.load(calibration_path, self.name, self.sentences)

    def agent_setup(self, params: AgentParams, calibration_path: Path) -> AgentSetup:
        """What agents of this protocol are built from (the likelihoods are loaded only for bayes)."""
        return AgentSetup(
            params=params,
            rules=self.chat,
            prompt=self.prompt,
            likelihood=lambda: self.likelihood(calibration_path),
            materials_heard=self.sentences.materials_heard,
        )

    def description_context(self, seed: int, sound_mode: SoundMode) -> DescriptionContext:
        """What one episode's sentences depend on besides the readings."""
        return DescriptionContext(
            seed=int(seed), sound_mode=SoundMode(sound_mode), weight_mode=self.weight_mode
        )

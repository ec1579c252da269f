"""The protocols an episode runs under, one object each (docs/protocols.md).

`protocol_rules(name, params)` builds the `ProtocolRules` of a protocol from the `protocols`
section of params.yaml; `paper` is the authors' code rule by rule (`pipeline.protocols.paper`),
`extended` the project's extension (`pipeline.protocols.extended`), `paraphrased` the extended
protocol in held-out wording (`pipeline.protocols.paraphrased`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

from pipeline.params import ParamsError, ProtocolsParams
from pipeline.perception.measured import MeasuredSentences
from pipeline.protocols.base import ProtocolRules
from pipeline.protocols.extended import ExtendedChat, extended_sentences
from pipeline.protocols.paper import PaperChat, PaperSentences
from pipeline.protocols.paraphrased import ParaphrasedSentences, Paraphrases
from pipeline.types import PaperSoundWords, Protocol

PAPER_TITLE = "Paper protocol: the authors' code, rule by rule"
EXTENDED_TITLE = "Extended protocol: the project's extension (not comparable with the paper's rows)"
PARAPHRASED_TITLE = "Held-out wording (paraphrased sentences, never trained on): an extension"


def paper_protocol(params: ProtocolsParams) -> ProtocolRules:
    words = params.paper.sound_words
    sound = "" if words is PaperSoundWords.OFFICIAL else " Knock adjectives: the paper's Table 1 (an option)."
    return ProtocolRules(
        name=Protocol.PAPER,
        title=PAPER_TITLE,
        summary=(
            "The rules of the authors' code: its prompt verbatim, its `Human:` / `AI:` lines and 16/128-token"
            " answers; each object gets one Table 1 phrase per modality of its material and one recorded"
            " clip; knocks are phrased as the code does; a line without a command gets no reply (the"
            " model's next line follows it), an unknown target is replaced by a random object, and after"
            f" 5 of those a pick_up is forced.{sound}"
        ),
        chat=PaperChat(),
        sentences=PaperSentences(words),
        prompt_name=params.paper.prompt,
        weight_mode="table1",
        sound_words=str(words),
    )


def extended_protocol(params: ProtocolsParams) -> ProtocolRules:
    return ProtocolRules(
        name=Protocol.EXTENDED,
        title=EXTENDED_TITLE,
        summary=(
            "Sentences say what the readings measure (the most specific Table 1 phrase that holds), our"
            " prompt, and invalid commands are rejected: an episode can end without a pick."
        ),
        chat=ExtendedChat(params.extended),
        sentences=MeasuredSentences(),
        prompt_name=params.extended.prompt,
        weight_mode=str(params.extended.weight_mode),
    )


def paraphrased_protocol(params: ProtocolsParams) -> ProtocolRules:
    extended = extended_protocol(params)
    wording = Paraphrases.load(params.paraphrased.table)
    return replace(
        extended,
        name=Protocol.PARAPHRASED,
        title=PARAPHRASED_TITLE,
        summary=(
            "Held-out wording: the extended protocol with paraphrased sentences the fine-tuned agent never"
            " saw. Its rules, prompt, readings and seeds are the extended protocol's (`protocols.extended`);"
            " every feedback sentence is replaced by its paraphrase from the table of"
            " `protocols.paraphrased.table` (by default `pipeline/protocols/paraphrases.tsv`). Planners do"
            " not run under it. No target: the figure is reported."
        ),
        sentences=ParaphrasedSentences(extended.sentences, wording),
        wording_table=wording.source,
        wording_table_sha256=wording.sha256,
    )


def check_protocols(params: ProtocolsParams, source: str) -> None:
    """Refuse, before anything runs, a paraphrase table (`protocols.paraphrased.table`) that cannot
    reword every sentence the extended protocol says: a ParamsError naming `source` (the parameter
    file), the key, the table and the line or sentence at fault."""
    try:
        Paraphrases.load(params.paraphrased.table).check_covers(extended_sentences())
    except (OSError, ValueError) as error:
        raise ParamsError(f"{source}: protocols.paraphrased.table: {error}") from None


PROTOCOLS: dict[Protocol, Callable[[ProtocolsParams], ProtocolRules]] = {
    Protocol.PAPER: paper_protocol,
    Protocol.EXTENDED: extended_protocol,
    Protocol.PARAPHRASED: paraphrased_protocol,
}


def protocol_rules(name: Protocol | str, params: ProtocolsParams) -> ProtocolRules:
    """The protocol `name` with the settings of params.yaml's `protocols` section."""
    return PROTOCOLS[Protocol.parse(str(name), "protocol")](params)

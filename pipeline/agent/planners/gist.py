"""The gist of a feedback sentence: the words of it that carry the evidence, in canonical form.

A planner's note restates the last observation's gist before its conclusion (`a little bit heavy:
glass yes one`), so a model trained on the notes learns two steps it can learn apart: reading a
sentence (in whatever wording it was re-worded to) into the canonical words, and deciding from
those words. Sentences that carry no evidence about the material (a failed skill, the container)
have no gist.
"""

from __future__ import annotations

import re

from pipeline.perception.vocabulary import DESCRIPTIONS

NOTE_END = ">"  # a note ends at the command's '>' (pipeline.agent.grammar)
GIST_END = ":"  # and its gist at the first ':'

# (pattern, gist template) in order; the first match wins
_GISTS: tuple[tuple[re.Pattern[str], str], ...] = tuple(
    (re.compile(pattern), template)
    for pattern, template in (
        (r"^It is probably made of (?P<a>\w+)\.$", "probably {a}"),
        (r"^It could be (?P<a>\w+) with a \d+% chance, or (?P<b>\w+) with a \d+% chance\.$", "{a} or {b}"),
        (r"^There is no obvious impact sound\.$", "no impact"),
        (r"^It sounds (?P<a>.+?)(?: mostly and also a little bit (?P<b>.+))?\.$", "{a}"),
        (r"^It feels (?P<a>.+)\.$", "{a}"),
        (r"^It weighs (?P<a>.+)\.$", "{a}"),
    )
)


def evidence_gist(sentence: str) -> str:
    """The canonical words of `sentence` that say something about the material ("" when none)."""
    for pattern, template in _GISTS:
        match = pattern.match(sentence.strip())
        if match:
            return template.format(**match.groupdict())
    return ""


def gist_materials(gist: str) -> frozenset[str]:
    """The materials whose Table 1 words include `gist` (none for a number or another gist)."""
    return frozenset(
        material
        for material, words in DESCRIPTIONS.items()
        if gist in (*words.sound, *words.haptics, *words.weight)
    )


def note_gist(line: str) -> str:
    """The gist an agent line's note gives ("" for a line without one)."""
    note, arrow, _ = line.partition(NOTE_END)
    gist, colon, _ = note.partition(GIST_END)
    return gist.strip() if arrow and colon else ""

"""Slips: wrong object names a demonstrator can say on purpose, so that its recordings show a
rejected line and the correction that follows it.

A small model copying an object's name out of a scene of look-alikes mixes up their words
(`yellow block in the right` for `yellow block on the right`, beside `yellow block in the middle`)
or drops or borrows the place phrase. `slipped_names` lists those mistakes for one name; each is a
name the scene does not hold, so the strict command rules reject it and say which names are valid.
"""

from __future__ import annotations

from collections.abc import Sequence

BASE_WORDS = 2  # a display name is "<colour> <shape>", then a place phrase for look-alikes


def slipped_names(name: str, names: Sequence[str]) -> list[str]:
    """The names a copy of `name` can come out as by mistake that are not in the scene `names`:
    one word swapped for the word at the same place of another name as long; a look-alike's name
    without its place phrase; a plain name with another name's place phrase. Sorted; empty where
    the scene gives none (a scene without look-alikes)."""
    words = name.split()
    slips: set[str] = set()
    for other in names:
        other_words = other.split()
        if other == name:
            continue
        if len(other_words) == len(words):
            for i, (mine, theirs) in enumerate(zip(words, other_words, strict=True)):
                if mine != theirs:
                    slips.add(" ".join([*words[:i], theirs, *words[i + 1 :]]))
        if len(words) == BASE_WORDS and len(other_words) > BASE_WORDS:
            slips.add(" ".join(words + other_words[BASE_WORDS:]))
    if len(words) > BASE_WORDS:
        slips.add(" ".join(words[:BASE_WORDS]))
    return sorted(slips - set(names))

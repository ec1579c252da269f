"""Normalised edit distance between sentences, for the checks that two wordings never come near."""

from __future__ import annotations

import re

_NOT_WORD = re.compile(r"[^a-z0-9]+")


def normalised(sentence: str) -> str:
    """Lower case, every run of punctuation and spaces one space: what a reader would not count."""
    return _NOT_WORD.sub(" ", sentence.lower()).strip()


def levenshtein(a: str, b: str) -> int:
    """Insertions, deletions and substitutions from `a` to `b` (Hyyrö's bit-parallel form of Myers'
    algorithm: one pass over `a`, the columns of `b` as the bits of one integer)."""
    if len(a) < len(b):
        a, b = b, a
    if not b:
        return len(a)
    full, top = (1 << len(b)) - 1, 1 << (len(b) - 1)
    equal: dict[str, int] = {}
    for i, character in enumerate(b):
        equal[character] = equal.get(character, 0) | (1 << i)
    plus, minus, score = full, 0, len(b)
    for character in a:
        eq = equal.get(character, 0)
        xv = eq | minus
        xh = (((eq & plus) + plus) ^ plus) | eq
        ph = minus | (~(xh | plus) & full)
        mh = plus & xh
        if ph & top:
            score += 1
        elif mh & top:
            score -= 1
        ph = ((ph << 1) | 1) & full
        mh = (mh << 1) & full
        plus = mh | (~(xv | ph) & full)
        minus = ph & xv
    return score


def distance(a: str, b: str) -> float:
    """The edit distance of the normalised sentences over the longer one's length (0: the same)."""
    x, y = normalised(a), normalised(b)
    return levenshtein(x, y) / max(len(x), len(y), 1)


def nearest(sentences: list[str], others: list[str], below: float) -> list[tuple[float, str, str]]:
    """Every pair (distance, sentence, other) closer than `below`, nearest first (pairs whose
    lengths alone put them at `below` or further are not compared)."""
    near = []
    prepared = [(normalised(o), o) for o in dict.fromkeys(others)]
    for sentence in dict.fromkeys(sentences):
        x = normalised(sentence)
        for y, other in prepared:
            longer = max(len(x), len(y), 1)
            if abs(len(x) - len(y)) / longer >= below:
                continue
            gap = levenshtein(x, y) / longer
            if gap < below:
                near.append((gap, sentence, other))
    return sorted(near)

"""Text from recordings, servers and files, made safe to print: control characters shown, not obeyed.

A terminal acts on the control characters in what it prints: ANSI and OSC escape sequences clear the
screen, set the window title or plant hyperlinks, a carriage return overwrites the line, and bidi
controls reorder it. Everything an LLM, a server or a recording says goes through `printable`
before it is printed, so such characters appear as escapes (`\\x1b`, `\\u202e`) instead.
"""

from __future__ import annotations

import re

# C0 controls but tab and newline, DEL, C1 controls, and the Unicode bidi controls
_CONTROL = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069]")
ELLIPSIS = "..."


def _escape(match: re.Match[str]) -> str:
    code = ord(match.group())
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}"


def printable(text: str) -> str:
    """`text` with every control character written as its escape (tab and newline are kept)."""
    return _CONTROL.sub(_escape, text)


def shortened(text: str, limit: int) -> str:
    """`text` cut to at most `limit` characters, ending in `...` when cut."""
    return text if len(text) <= limit else text[: max(limit - len(ELLIPSIS), 0)] + ELLIPSIS


def excerpt(text: str, limit: int) -> str:
    """A printable, shortened quote of someone else's text (a server's reply, a bad value)."""
    return printable(shortened(text, limit))

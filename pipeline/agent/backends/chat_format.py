"""The ChatML token layout shared by training and the `hf` backend.

Every message is `<|im_start|>{role}\n` followed by `{content}<|im_end|>\n`, each part tokenized on
its own, so a conversation's tokens are the same whether it is trained on or continued; the
model learns (and is asked for) the assistant parts only.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

IM_START = "<|im_start|>"
IM_END = "<|im_end|>"
IGNORE = -100  # label of tokens that carry no loss


def header_text(role: str) -> str:
    return f"{IM_START}{role}\n"


def body_text(content: str) -> str:
    return f"{content}{IM_END}\n"


def prompt_text(messages: Sequence[dict[str, str]]) -> str:
    """The same layout as text (for llama.cpp, which reads the special tokens in it)."""
    parts = [header_text(m["role"]) + body_text(m["content"]) for m in messages]
    return "".join(parts) + header_text("assistant")


def _ids(tokenizer: Any, text: str) -> list[int]:
    return list(tokenizer(text, add_special_tokens=False).input_ids)


def header_ids(tokenizer: Any, role: str) -> list[int]:
    """The tokens opening a message of `role`."""
    return _ids(tokenizer, header_text(role))


def encode_conversation(tokenizer: Any, messages: Sequence[dict[str, Any]]) -> tuple[list[int], list[int]]:
    """Token ids and labels of a whole conversation (labels: the assistant contents and their end,
    except those of a message with `"weight": 0`, a line the loop rejected)."""
    ids: list[int] = []
    labels: list[int] = []
    for message in messages:
        header = header_ids(tokenizer, message["role"])
        body = _ids(tokenizer, body_text(message["content"]))
        trained = message["role"] == "assistant" and message.get("weight", 1) != 0
        ids += header + body
        labels += [IGNORE] * len(header) + (body if trained else [IGNORE] * len(body))
    return ids, labels


def encode_prompt(tokenizer: Any, messages: Sequence[dict[str, str]]) -> list[int]:
    """Token ids asking for the next assistant message after `messages`."""
    ids, _ = encode_conversation(tokenizer, messages)
    return ids + header_ids(tokenizer, "assistant")


def end_token_id(tokenizer: Any) -> int:
    """The id of `<|im_end|>`, which ends every assistant message."""
    return int(tokenizer.convert_tokens_to_ids(IM_END))

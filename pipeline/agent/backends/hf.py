"""`finetuned` / `hf:<dir>`: a fine-tuned agent folder written by `matcha finetune`, decoded greedily
in chat mode. A folder without its `agent.json` (any other model folder) is refused: `NotAnAgentFolder`.

Two runtimes (`agent.hf.runtime`), the same model and the same tokens (the ChatML layout of
`pipeline.agent.backends.chat_format`, shared with the fine-tune):
- `llama_cpp`: the agent folder's `agent.gguf` (the adapter merged into the base, written by
  `matcha finetune`) through llama.cpp (`pipeline.agent.backends.gguf.GGUFChatBackend`), the
  conversation rendered as ChatML text;
- `transformers`: the LoRA adapter merged into the base model at load. One model per folder lives
  for the whole process, and the key/value cache of the previous call is kept: a turn evaluates
  only the tokens after the longest common prefix with the last call.

A model folder never runs code of its own: a folder whose configuration asks for it (transformers'
`auto_map`, read with `trust_remote_code`) is refused before anything is loaded, and every load
passes `trust_remote_code=False` (so transformers never asks on stdin either) and reads local files only.
"""

from __future__ import annotations

import json
import time
from functools import lru_cache
from pathlib import Path
from typing import Any

from pipeline.agent.agent_folder import folder_digest
from pipeline.agent.backends.base import Completion, CompletionRequest, LLMBackendError

# keys of a model folder's configuration files that name Python code of the folder to load it with
CODE_KEYS = ("auto_map", "custom_pipelines")


def refuse_code_of(folder: Path) -> None:
    """Refuse a model folder whose configuration asks to run Python code of its own; the error
    names the file and the key. (What transformers reads: config.json, tokenizer_config.json, ...)"""
    for path in sorted(folder.glob("*.json")):
        try:
            document = json.loads(path.read_text(encoding="utf-8"))
        except (ValueError, UnicodeDecodeError):
            continue  # not a configuration transformers could read either
        asked = [key for key in CODE_KEYS if isinstance(document, dict) and key in document]
        if asked:
            raise ValueError(
                f"{path} asks to run Python code from the model folder ({asked[0]}); the hf backend "
                "never runs code from a model folder (trust_remote_code is refused): remove the key, or "
                "use a model whose architecture transformers has built in"
            )


@lru_cache(maxsize=2)
def _load(model_dir: str) -> tuple[Any, Any, dict[str, Any]]:
    from pipeline.agent.backends.hf_model import load_agent_model

    folder = Path(model_dir)
    refuse_code_of(folder)  # before anything is read as a model
    return load_agent_model(folder)  # a folder without agent.json: NotAnAgentFolder


def common_prefix(a: list[int], b: list[int]) -> int:
    """The length of the longest common prefix of two token lists."""
    n = min(len(a), len(b))
    for i in range(n):
        if a[i] != b[i]:
            return i
    return n


class HFBackend:
    """Greedy chat-mode generation with one local transformers model."""

    name = "hf"
    mode = "chat"

    def __init__(self, model_dir: str | Path, *, n_threads: int) -> None:
        import torch

        folder = Path(model_dir)
        torch.set_num_threads(int(n_threads))
        self._model, self._tokenizer, self.manifest = _load(str(folder.resolve()))
        self.folder = folder
        self.model = f"{folder.name}@{folder_digest(folder)}"
        self.server = str(folder.resolve())  # the model folder
        self.request_settings: dict[str, Any] = {"runtime": "transformers"}
        self._fed: list[int] = []  # the tokens whose keys and values are in the cache
        self._cache: Any = None

    def reset(self) -> None:
        """Nothing to rewind: the cached prefix is kept on purpose (it is re-checked every call)."""

    def complete(self, request: CompletionRequest) -> Completion:
        """The model's next assistant message after the chat messages of `request`."""
        from pipeline.agent.backends.chat_format import encode_prompt

        if isinstance(request.prompt, str):
            raise ValueError("the hf backend works in chat mode and needs chat messages")
        if request.grammar is not None:
            raise LLMBackendError("the hf backend cannot constrain decoding with a grammar (+grammar)")
        if request.temperature > 0:
            raise LLMBackendError(f"the hf backend decodes greedily; temperature {request.temperature} > 0")
        started = time.perf_counter()
        ids = encode_prompt(self._tokenizer, request.prompt)
        generated = self._greedy(ids, request.max_tokens)
        text = self._tokenizer.decode(generated, skip_special_tokens=True)
        for stop in request.stop:
            text = text.split(stop, 1)[0]
        return Completion(
            text=text,
            latency_s=time.perf_counter() - started,
            prompt_tokens=len(ids),
            completion_tokens=len(generated),
        )

    def _greedy(self, ids: list[int], max_tokens: int) -> list[int]:
        """Greedy tokens after `ids` until `<|im_end|>`, a newline or `max_tokens`, reusing the cache."""
        import torch
        from transformers import DynamicCache

        from pipeline.agent.backends.chat_format import end_token_id

        end = end_token_id(self._tokenizer)
        keep = min(common_prefix(self._fed, ids), len(ids) - 1)  # at least one token to evaluate
        if self._cache is None or keep == 0:
            self._cache, keep = DynamicCache(), 0
        else:
            self._cache.crop(keep - self._cache.get_seq_length())  # a negative count: tokens removed
        self._fed = list(ids)
        pending = ids[keep:]
        generated: list[int] = []
        with torch.inference_mode():
            while True:
                logits = self._model(
                    input_ids=torch.tensor([pending]), cache=self._cache, use_cache=True
                ).logits
                token = int(logits[0, -1].argmax())
                if token == end or len(generated) >= max_tokens:
                    break
                generated.append(token)
                if "\n" in self._tokenizer.decode([token]):
                    break
                self._fed.append(token)
                pending = [token]
        return generated

"""A llama GGUF file (the packaged SmolLM2-135M-Instruct) as a float32 transformers model, its file
parsed once.

`transformers` can read the file itself, but parses it twice (config, tensors) and builds its
tensor-name map once per module: 28 s on 2 cores, against 12 s here. This reads one
`gguf.GGUFReader` (which the fine-tune's GGUF export reuses) and gives the same config and the same
tensors, bit for bit (`tests/test_gguf_llama.py` compares them with `transformers`' own reading):
each tensor de-quantised by `gguf`, the query and key rows moved out of llama.cpp's rotary layout.
The model's `name_or_path` is the package and file name, not where it is installed, so the adapter
config a fine-tune writes is the same wherever the project lives.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

# transformers module name → GGUF tensor name inside `blk.<n>.`: the adapted projections
PROJECTION_NAMES = {
    "self_attn.q_proj": "attn_q",
    "self_attn.k_proj": "attn_k",
    "self_attn.v_proj": "attn_v",
    "self_attn.o_proj": "attn_output",
    "mlp.gate_proj": "ffn_gate",
    "mlp.up_proj": "ffn_up",
    "mlp.down_proj": "ffn_down",
}
_LAYER_NAMES = {
    **{gguf_name: module for module, gguf_name in PROJECTION_NAMES.items()},
    "attn_norm": "input_layernorm",
    "ffn_norm": "post_attention_layernorm",
}
_TOP_NAMES = {"token_embd": "model.embed_tokens", "output_norm": "model.norm", "output": "lm_head"}
_TENSOR = re.compile(r"^(?:blk\.(?P<layer>\d+)\.)?(?P<name>\w+)\.weight$")

# llama GGUF metadata key (after `llama.`) → LlamaConfig field
_CONFIG_KEYS = {
    "context_length": "max_position_embeddings",
    "block_count": "num_hidden_layers",
    "feed_forward_length": "intermediate_size",
    "embedding_length": "hidden_size",
    "attention.head_count": "num_attention_heads",
    "attention.head_count_kv": "num_key_value_heads",
    "attention.layer_norm_rms_epsilon": "rms_norm_eps",
}
_OPTIONAL_CONFIG_KEYS = {"rope.freq_base": "rope_theta"}  # absent: llama.cpp's default, LlamaConfig's too
# tokenizer.ggml.<key>_token_id → LlamaConfig field
_TOKEN_IDS = {
    "bos": "bos_token_id",
    "eos": "eos_token_id",
    "unknown": "unk_token_id",
    "padding": "pad_token_id",
}


def permute_for_gguf(weight: np.ndarray, n_head: int) -> np.ndarray:
    """Rows of a query/key projection in llama.cpp's rotary layout (the inverse of `unpermute_from_gguf`)."""
    return (
        weight.reshape(n_head, 2, weight.shape[0] // n_head // 2, *weight.shape[1:])
        .swapaxes(1, 2)
        .reshape(weight.shape)
    )


def unpermute_from_gguf(weight: np.ndarray, n_head: int) -> np.ndarray:
    """Rows of a query/key projection from llama.cpp's rotary layout back to transformers' order."""
    return (
        weight.reshape(n_head, weight.shape[0] // n_head // 2, 2, *weight.shape[1:])
        .swapaxes(1, 2)
        .reshape(weight.shape)
    )


def rotary_heads(config: Any) -> dict[str, int]:
    """GGUF projection name → the head count its rows are permuted by (query and key only)."""
    return {"attn_q": config.num_attention_heads, "attn_k": config.num_key_value_heads}


def read_gguf(path: Path) -> Any:
    """The parsed GGUF file at `path` (a `gguf.GGUFReader`: metadata, and tensors mapped from disk)."""
    import gguf

    if not Path(path).is_file():
        raise FileNotFoundError(f"base model file {path} not found")
    return gguf.GGUFReader(str(path))


def _field(reader: Any, key: str, path: Path) -> Any:
    if key not in reader.fields:
        raise ValueError(f"{path}: GGUF metadata has no {key!r}")
    return reader.fields[key].contents()


def llama_config(reader: Any, path: Path) -> Any:
    """The `LlamaConfig` of a llama GGUF file (its `llama.*` and tokenizer metadata)."""
    from transformers import LlamaConfig

    architecture = _field(reader, "general.architecture", path)
    if architecture != "llama":
        raise ValueError(f"{path}: a {architecture!r} GGUF, not llama")
    values: dict[str, Any] = {
        field: _field(reader, f"llama.{key}", path) for key, field in _CONFIG_KEYS.items()
    }
    optional = {f"llama.{key}": field for key, field in _OPTIONAL_CONFIG_KEYS.items()}
    optional.update({f"tokenizer.ggml.{token}_token_id": field for token, field in _TOKEN_IDS.items()})
    values.update(
        {field: _field(reader, key, path) for key, field in optional.items() if key in reader.fields}
    )
    names = {tensor.name for tensor in reader.tensors}
    return LlamaConfig(
        **values,
        name_or_path=f"{Path(path).parent.name}/{Path(path).name}",
        dtype="float32",
        vocab_size=len(reader.fields["tokenizer.ggml.tokens"].data),
        head_dim=values["hidden_size"] // values["num_attention_heads"],
        tie_word_embeddings="output.weight" not in names,
    )


def _hf_name(gguf_name: str, path: Path) -> str:
    match = _TENSOR.match(gguf_name)
    table = _LAYER_NAMES if match and match["layer"] is not None else _TOP_NAMES
    if match is None or match["name"] not in table:
        raise ValueError(f"{path}: tensor {gguf_name!r} has no place in a llama model")
    if match["layer"] is None:
        return f"{table[match['name']]}.weight"
    return f"model.layers.{match['layer']}.{table[match['name']]}.weight"


def llama_state_dict(reader: Any, config: Any, path: Path) -> dict[str, Any]:
    """Every tensor of the file as float32 torch tensors under transformers' names."""
    import gguf
    import torch

    heads = rotary_heads(config)
    state: dict[str, Any] = {}
    for tensor in reader.tensors:
        weight = gguf.dequantize(tensor.data, tensor.tensor_type)
        kind = tensor.name.split(".")[-2]
        if kind in heads:
            weight = unpermute_from_gguf(weight, heads[kind])
        state[_hf_name(tensor.name, path)] = torch.from_numpy(np.array(weight, dtype=np.float32))
    return state


def llama_model(reader: Any, path: Path) -> Any:
    """A float32 `LlamaForCausalLM` holding the file's weights (eval mode, sdpa attention)."""
    import torch
    from transformers import LlamaForCausalLM

    config = llama_config(reader, path)
    config._attn_implementation = "sdpa"  # what `from_pretrained` picks on this torch
    model = LlamaForCausalLM(config).to(torch.float32)
    state = llama_state_dict(reader, config, path)
    missing, unexpected = model.load_state_dict(state, strict=False)
    expected_missing = {"lm_head.weight"} if config.tie_word_embeddings else set()
    if set(missing) != expected_missing or unexpected:
        raise ValueError(
            f"{path}: tensors missing {sorted(missing)[:3]}, unexpected {sorted(unexpected)[:3]}"
        )
    model.tie_weights()
    return model.eval()

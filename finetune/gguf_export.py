"""The fine-tuned agent as one GGUF file for llama.cpp: the base file with the adapted tensors replaced.

Every tensor the adapter does not touch is copied byte for byte from the base GGUF (still
quantised); each adapted projection is written in float32 as base + LoRA delta, which are exactly
the weights the agent was trained with (the base de-quantised by `pipeline.agent.backends.gguf_llama`,
from the same parse of the base file). That reading un-permutes the query and key rows of llama
models; they are permuted back here, as llama.cpp's converter does.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.agent.backends.gguf_llama import PROJECTION_NAMES, permute_for_gguf, rotary_heads
from pipeline.atomic import written_atomically

_MODULE = re.compile(r"layers\.(?P<layer>\d+)\.(?P<module>self_attn\.\w+|mlp\.\w+)$")


def merged_tensors(peft_model: Any) -> dict[str, np.ndarray]:
    """GGUF name → float32 weight (base + LoRA delta, llama.cpp layout) of every adapted projection."""
    heads = rotary_heads(peft_model.get_base_model().config)
    tensors: dict[str, np.ndarray] = {}
    for name, module in peft_model.named_modules():
        match = _MODULE.search(name)
        if (
            match is None
            or not hasattr(module, "get_delta_weight")
            or match["module"] not in PROJECTION_NAMES
        ):
            continue
        adapter = module.active_adapters[0]
        weight = (module.base_layer.weight + module.get_delta_weight(adapter)).detach().float().numpy()
        gguf_name = PROJECTION_NAMES[match["module"]]
        if gguf_name in heads:
            weight = permute_for_gguf(weight, heads[gguf_name])
        tensors[f"blk.{match['layer']}.{gguf_name}.weight"] = np.ascontiguousarray(weight, dtype=np.float32)
    return tensors


def write_merged_gguf(
    reader: Any, base_path: Path, replacements: dict[str, np.ndarray], out_path: Path
) -> None:
    """Copy the base GGUF (`reader`: `base_path` parsed) to `out_path`, the tensors named in
    `replacements` replaced (float32)."""
    import gguf

    unknown = set(replacements) - {tensor.name for tensor in reader.tensors}
    if unknown:
        raise ValueError(f"{base_path} has no tensor(s) {sorted(unknown)[:3]}")
    architecture = reader.fields[gguf.Keys.General.ARCHITECTURE].contents()
    with written_atomically(out_path) as partial:
        writer = gguf.GGUFWriter(str(partial), architecture, endianess=reader.endianess)
        for field in reader.fields.values():
            if field.name == gguf.Keys.General.ARCHITECTURE or field.name.startswith("GGUF."):
                continue
            value_type = field.types[0]
            sub_type = field.types[-1] if value_type == gguf.GGUFValueType.ARRAY else None
            writer.add_key_value(field.name, field.contents(), value_type, sub_type=sub_type)
        data = {tensor.name: replacements.get(tensor.name, tensor.data) for tensor in reader.tensors}
        for tensor in reader.tensors:
            array = data[tensor.name]
            kind = gguf.GGMLQuantizationType.F32 if tensor.name in replacements else tensor.tensor_type
            writer.add_tensor_info(tensor.name, array.shape, array.dtype, array.nbytes, kind)
        writer.write_header_to_file()
        writer.write_kv_data_to_file()
        writer.write_ti_data_to_file()
        for tensor in reader.tensors:
            writer.write_tensor_data(data[tensor.name], tensor_endianess=reader.endianess)
        writer.close()

"""Benchmark of `finetune.precision`: the fine-tune's training rate in float32 and in bfloat16.

    python -m benchmarks.finetune_precision                      # 20 steps of datasets/demonstrations
    python -m benchmarks.finetune_precision --steps 40 --dataset datasets/my-set

Each precision trains a fresh adapter (the same seed, so the same initialisation) for one epoch on
the same first conversations of the training set with params.yaml's `finetune` settings, and prints
its tokens/s, the loss of its last step and the CPU's bfloat16 instructions (AVX512-BF16, AMX):
where the CPU has neither, bfloat16 may well be the slower one. Nothing is written.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import torch

from finetune.data import padding_id, read_training_set, tokenize
from finetune.train import train_adapter, with_adapter
from pipeline.agent.backends.hf_model import load_base
from pipeline.params import FINETUNE_PRECISIONS, FinetuneParams, load_params

BF16_FLAGS = ("avx512_bf16", "amx_bf16")


def cpu_bf16_flags(cpuinfo: Path = Path("/proc/cpuinfo")) -> list[str]:
    """The bfloat16 instruction sets the CPU reports (empty where it reports none, or on no Linux)."""
    flags = set(cpuinfo.read_text().split()) if cpuinfo.is_file() else set()
    return [flag for flag in BF16_FLAGS if flag in flags]


def training_rate(dataset: Path, params: FinetuneParams, seed: int, steps: int) -> tuple[float, float]:
    """Tokens/s and last-step loss of one epoch of `steps` batches from a fresh adapter."""
    _, splits = read_training_set(dataset)
    base, tokenizer = load_base()
    torch.manual_seed(seed)
    model = with_adapter(base, params)
    pad_id = padding_id(tokenizer)
    train = tokenize(tokenizer, splits["train"])[: steps * params.batch_size]
    started = time.perf_counter()
    curve = train_adapter(model, train, dataclasses.replace(params, epochs=1), seed, pad_id)
    return curve[-1]["tokens"] / (time.perf_counter() - started), curve[-1]["train_loss"]


def main() -> None:
    """Print each precision's training rate on this machine."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", type=Path, default=Path("params.yaml"))
    parser.add_argument("--dataset", type=Path, default=Path("datasets/demonstrations"))
    parser.add_argument("--steps", type=int, default=20, help="training steps per precision")
    args = parser.parse_args()
    params = load_params(args.params)
    torch.set_num_threads(params.finetune.threads)
    flags = ", ".join(cpu_bf16_flags()) or "none"
    print(f"CPU bfloat16 instructions: {flags}; {params.finetune.threads} thread(s)")
    for precision in FINETUNE_PRECISIONS:
        settings = dataclasses.replace(params.finetune, precision=precision)
        rate, loss = training_rate(args.dataset, settings, params.seed, args.steps)
        print(f"  {precision:9s} {rate:6.0f} tokens/s over {args.steps} steps, last loss {loss:.4f}")


if __name__ == "__main__":
    main()

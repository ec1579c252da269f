"""LoRA fine-tuning of SmolLM2-135M-Instruct on exported conversations (the `finetune` stage).

Seeded (data order, adapter initialisation), so the same data and parameters give the same
adapter. Progress shows loss, tokens/s and the ETA; the agent folder appears under its final name
only when complete.
"""

from __future__ import annotations

import json
import math
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from tqdm import tqdm

from finetune.data import (
    Example,
    batches,
    collate,
    padding_id,
    read_training_set,
    surface_forms,
    tokenize,
    trained_on,
)
from finetune.gguf_export import merged_tensors, write_merged_gguf
from pipeline.agent.agent_folder import AGENT_GGUF, AGENT_MANIFEST, agent_manifest, write_manifest
from pipeline.agent.backends.chat_format import IGNORE
from pipeline.agent.backends.gguf import default_model_path
from pipeline.agent.backends.gguf_llama import read_gguf
from pipeline.agent.backends.hf_model import load_base
from pipeline.atomic import folder_written_atomically, write_atomically
from pipeline.params import FinetuneParams, as_plain

# every attention and MLP projection of the adapted decoder layers
LORA_TARGETS = ("q_proj", "k_proj", "v_proj", "o_proj", "gate_proj", "up_proj", "down_proj")


@dataclass
class FinetuneResult:
    """What a fine-tune produced: metrics, the per-step loss curve, and wall-clock timings.

    The timings measure the machine, so they go to the log, never into an output file: the same
    data and parameters write the same `metrics/finetune.json` on any machine.
    """

    metrics: dict[str, Any]
    curve: list[dict[str, float]]
    timing: dict[str, float]


def assistant_loss(
    model: Any, batch: dict[str, torch.Tensor], precision: str
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Summed cross-entropy over the assistant tokens, correct greedy predictions and their count.

    The output layer runs only where a token is scored (a third of the positions), not everywhere.
    With `precision` "bfloat16" the matrix products run in bfloat16 (autocast; the weights, their
    gradients and the loss stay float32).
    """
    causal = model.get_base_model()
    labels = batch["labels"][:, 1:]
    scored = labels != IGNORE
    with torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bfloat16"):
        hidden = causal.model(
            input_ids=batch["input_ids"], attention_mask=batch["attention_mask"]
        ).last_hidden_state
        logits = causal.lm_head(hidden[:, :-1][scored]).float()
    targets = labels[scored]
    loss = torch.nn.functional.cross_entropy(logits, targets, reduction="sum")
    return loss, (logits.argmax(-1) == targets).sum(), scored.sum()


def evaluate(
    model: Any, examples: list[Example], batch_size: int, pad_id: int, precision: str
) -> dict[str, float]:
    """Mean loss and token accuracy over the assistant tokens of `examples` (teacher forcing)."""
    total_loss = correct = counted = 0.0
    model.eval()
    by_length = sorted(examples, key=lambda example: len(example.ids))  # batches of like lengths pad less
    with torch.no_grad():
        for start in range(0, len(by_length), batch_size):
            batch = collate(by_length[start : start + batch_size], pad_id)
            loss, right, count = assistant_loss(model, batch, precision)
            total_loss, correct, counted = (
                total_loss + float(loss),
                correct + float(right),
                counted + float(count),
            )
    model.train()
    return {"loss": total_loss / max(counted, 1.0), "token_accuracy": correct / max(counted, 1.0)}


def adapted_layers(n_layers: int, top: int) -> list[int]:
    """The indices of the `top` last decoder layers (LoRA there only: backward stops below them)."""
    return list(range(max(n_layers - top, 0), n_layers))


def learning_rate_at(step: int, total: int, params: FinetuneParams) -> float:
    """Linear warm-up, then cosine decay to zero."""
    if step < params.warmup_steps:
        return params.learning_rate * (step + 1) / params.warmup_steps
    progress = (step - params.warmup_steps) / max(total - params.warmup_steps, 1)
    return params.learning_rate * 0.5 * (1.0 + math.cos(math.pi * progress))


@contextmanager
def noisy_embeddings(model: Any, alpha: float) -> Iterator[None]:
    """NEFTune (Jain et al., 2023): inside the block, while `model` trains, uniform noise in
    ±alpha/sqrt(L·d) on every input embedding (L the batch's padded length, d the embedding width),
    drawn from torch's generator; none for alpha 0, and none once the block ends, however it ends."""
    if alpha <= 0:
        yield
        return

    def add_noise(module: Any, inputs: Any, output: torch.Tensor) -> torch.Tensor:
        if not module.training:
            return output
        scale = alpha / math.sqrt(output.shape[1] * output.shape[2])
        return output + torch.empty_like(output).uniform_(-scale, scale)

    handle = model.get_base_model().model.embed_tokens.register_forward_hook(add_noise)
    try:
        yield
    finally:
        handle.remove()


def train_adapter(
    model: Any, train: list[Example], params: FinetuneParams, seed: int, pad_id: int
) -> list[dict[str, float]]:
    """Optimise the LoRA weights of `model` in place; returns the loss curve (one row per step)."""
    rng = np.random.default_rng(seed)
    plan = [batches(train, params.batch_size, rng) for _ in range(params.epochs)]
    total_steps = sum(len(epoch) for epoch in plan)
    trainable = [p for p in model.parameters() if p.requires_grad]
    optimiser = torch.optim.AdamW(trainable, lr=params.learning_rate, weight_decay=params.weight_decay)
    curve: list[dict[str, float]] = []
    tokens = 0
    started = time.perf_counter()
    model.train()
    with (
        noisy_embeddings(model, params.embedding_noise),
        tqdm(total=total_steps, desc="finetune", unit="step", dynamic_ncols=True, file=sys.stderr) as bar,
    ):
        for epoch, epoch_batches in enumerate(plan, start=1):
            for batch_examples in epoch_batches:
                step = len(curve)
                for group in optimiser.param_groups:
                    group["lr"] = learning_rate_at(step, total_steps, params)
                batch = collate(batch_examples, pad_id)
                summed, _, count = assistant_loss(model, batch, params.precision)
                loss = summed / count
                loss.backward()
                optimiser.step()
                optimiser.zero_grad(set_to_none=True)
                tokens += int(batch["attention_mask"].sum())
                rate = tokens / (time.perf_counter() - started)
                curve.append(
                    {"step": step + 1, "epoch": epoch, "train_loss": float(loss.detach()), "tokens": tokens}
                )
                bar.set_postfix(
                    epoch=epoch, loss=f"{curve[-1]['train_loss']:.3f}", tok_s=f"{rate:.0f}", refresh=False
                )
                bar.update(1)
    return curve


def with_adapter(model: Any, params: FinetuneParams) -> Any:
    """`model` with fresh LoRA weights on `LORA_TARGETS` of its top `params.lora_layers` layers
    (their initialisation draws from torch's generator: seed it first)."""
    from peft import LoraConfig, get_peft_model

    config = LoraConfig(
        r=params.lora_rank,
        lora_alpha=params.lora_alpha,
        lora_dropout=0.0,
        target_modules=list(LORA_TARGETS),
        layers_to_transform=adapted_layers(model.config.num_hidden_layers, params.lora_layers),
        task_type="CAUSAL_LM",
    )
    return get_peft_model(model, config)


def run_finetune(
    dataset_dir: Path, out_dir: Path, metrics_path: Path, plots_dir: Path, params: FinetuneParams, seed: int
) -> FinetuneResult:
    """Fine-tune on the export in `dataset_dir`; write the agent folder, metrics and the loss plot."""
    from finetune.plots import write_loss_plot

    if out_dir.exists() and not (out_dir / AGENT_MANIFEST).is_file():
        raise ValueError(f"{out_dir} exists and is not an agent folder written by `matcha finetune`")
    started = time.perf_counter()
    manifest, splits = read_training_set(dataset_dir)
    torch.set_num_threads(params.threads)
    base_path = default_model_path()
    base = read_gguf(base_path)  # parsed once: the model's weights, then the merged GGUF's copy
    model, tokenizer = load_base(base_path, base)
    load_seconds = time.perf_counter() - started
    torch.manual_seed(seed)  # after the load, whose module construction draws from torch's generator
    pad_id = padding_id(tokenizer)
    model = with_adapter(model, params)
    train, val = tokenize(tokenizer, splits["train"]), tokenize(tokenizer, splits["val"])
    train_started = time.perf_counter()
    curve = train_adapter(model, train, params, seed, pad_id)
    train_seconds = time.perf_counter() - train_started
    after = evaluate(model, val, params.batch_size, pad_id, params.precision) if val else None
    written = agent_manifest(
        base_path,
        prompt=manifest["prompt"],
        dataset={"path": str(dataset_dir), "sha256": manifest["sha256"]},
        training={**as_plain(params), "seed": seed},
        trained_on=trained_on(manifest),
    )
    _write_agent_folder(model, written, out_dir, base, base_path)
    tokens = curve[-1]["tokens"] if curve else 0
    metrics = {
        "train_episodes": len(train),
        "val_episodes": len(val),
        "steps": len(curve),
        "train_tokens": tokens,
        "first_train_loss": curve[0]["train_loss"] if curve else None,
        "last_train_loss": float(np.mean([row["train_loss"] for row in curve[-10:]])) if curve else None,
        "val_loss": after["loss"] if after else None,
        "val_token_accuracy": after["token_accuracy"] if after else None,
        "trainable_parameters": sum(p.numel() for p in model.parameters() if p.requires_grad),
        "surface_forms": surface_forms(manifest),
    }
    write_loss_plot(curve, plots_dir)
    write_atomically(metrics_path, json.dumps(metrics, indent=2) + "\n")
    timing = {
        "tokens_per_s": tokens / train_seconds if train_seconds else 0.0,
        "load_seconds": load_seconds,
        "train_seconds": train_seconds,
        "stage_seconds": time.perf_counter() - started,
    }
    return FinetuneResult(metrics, curve, timing)


def sort_target_modules(config_path: Path) -> None:
    """Sort the `target_modules` of a saved adapter config. peft keeps them in a set and writes
    them in its iteration order, which changes with the process's string hashing, so two runs
    would write different bytes."""
    config = json.loads(config_path.read_text(encoding="utf-8"))
    if isinstance(config.get("target_modules"), list):
        config["target_modules"] = sorted(config["target_modules"])
    config_path.write_text(json.dumps(config, indent=2), encoding="utf-8")


def _write_agent_folder(
    model: Any, manifest: dict[str, Any], out_dir: Path, base: Any, base_path: Path
) -> None:
    """Save adapter, merged GGUF (from `base`, the parsed `base_path`) and agent.json under a
    temporary name, then replace `out_dir` (ours)."""
    from peft.utils import CONFIG_NAME  # the adapter config's file name

    with folder_written_atomically(out_dir) as staging:
        # the embeddings are never trained: saying so spares peft its look for the base's config on the Hub
        model.save_pretrained(str(staging), save_embedding_layers=False)
        sort_target_modules(staging / CONFIG_NAME)
        write_merged_gguf(base, base_path, merged_tensors(model), staging / AGENT_GGUF)
        write_manifest(staging, manifest)

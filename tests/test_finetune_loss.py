"""The fine-tune's loss: a batch's shared prefix evaluated once gives the loss and gradients of a
plain forward pass over every padded row."""

from __future__ import annotations

import pytest
import torch

from finetune.data import Example, collate
from finetune.train import assistant_loss, shared_prefix_length
from pipeline.agent.backends.chat_format import IGNORE

PAD = 0


def conversation(prefix: list[int], rest: list[int], scored_from: int) -> Example:
    """`prefix + rest`, labelled from position `scored_from` on."""
    ids = prefix + rest
    return Example(ids, [IGNORE] * scored_from + ids[scored_from:])


@pytest.fixture
def lora_model() -> torch.nn.Module:
    """A tiny random Llama with LoRA on its top layer (the fine-tune's layout, at toy size)."""
    from peft import LoraConfig, get_peft_model
    from transformers import LlamaConfig, LlamaForCausalLM

    torch.manual_seed(0)
    config = LlamaConfig(
        vocab_size=50,
        hidden_size=32,
        intermediate_size=64,
        num_hidden_layers=3,
        num_attention_heads=4,
        num_key_value_heads=2,
        tie_word_embeddings=True,
    )
    targets = ["q_proj", "v_proj", "down_proj"]
    lora = LoraConfig(r=4, lora_alpha=8, target_modules=targets, layers_to_transform=[2])
    model = get_peft_model(LlamaForCausalLM(config), lora)
    for name, parameter in model.named_parameters():  # LoRA's B starts at zero: make gradients reach A
        if "lora_B" in name:
            torch.nn.init.normal_(parameter, std=0.1)
    return model.double()


def plain_loss(model: torch.nn.Module, examples: list[Example]) -> torch.Tensor:
    """The summed assistant-token loss of one forward pass over the padded batch."""
    batch = collate(examples, PAD)
    logits = model(input_ids=batch["input_ids"], attention_mask=batch["attention_mask"]).logits
    labels = batch["labels"][:, 1:]
    return torch.nn.functional.cross_entropy(
        logits[:, :-1].reshape(-1, logits.shape[-1]), labels.reshape(-1), ignore_index=IGNORE, reduction="sum"
    )


def gradients(model: torch.nn.Module, loss: torch.Tensor) -> dict[str, torch.Tensor]:
    model.zero_grad(set_to_none=True)
    loss.backward()
    return {name: p.grad.clone() for name, p in model.named_parameters() if p.requires_grad}


def test_the_shared_prefix_stops_before_the_first_scored_prediction() -> None:
    shared = [5, 6, 7, 8, 9]
    batch = [conversation(shared, [10, 11, 12], 7), conversation(shared, [13, 14], 6)]
    assert shared_prefix_length(batch) == 5
    early = [conversation(shared, [10, 11], 3), conversation(shared, [12, 13], 6)]
    assert shared_prefix_length(early) == 2  # position 2 predicts the first scored token
    assert shared_prefix_length([conversation(shared, [10], 5), conversation([4, *shared[1:]], [10], 5)]) == 0
    assert shared_prefix_length(batch[:1]) == 0


def test_a_shared_prefix_gives_the_loss_and_gradients_of_a_plain_forward_pass(
    lora_model: torch.nn.Module,
) -> None:
    shared = [3, 4, 5, 6, 7, 8]
    batch = [
        conversation(shared, [20, 21, 22, 23, 24, 25], 8),
        conversation(shared, [30, 31, 32], 7),
        conversation(shared, [40, 41, 42, 43, 44, 45, 46, 47], 9),
    ]
    assert shared_prefix_length(batch) == 6
    summed, correct, count = assistant_loss(lora_model, batch, PAD)
    assert int(count) == sum(1 for e in batch for label in e.labels if label != IGNORE)
    assert 0 <= int(correct) <= int(count)
    expected = plain_loss(lora_model, batch)
    torch.testing.assert_close(summed, expected, rtol=1e-10, atol=1e-10)
    shared_grads, plain_grads = gradients(lora_model, summed), gradients(lora_model, expected)
    assert shared_grads.keys() == plain_grads.keys() and shared_grads
    for name, grad in shared_grads.items():
        assert grad.abs().sum() > 0, name
        torch.testing.assert_close(grad, plain_grads[name], rtol=1e-9, atol=1e-12)

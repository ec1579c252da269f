"""Training-time augmentation of log-mel batches: SpecAugment masks and mixup."""

from __future__ import annotations

import numpy as np
import torch

from pipeline.params import Mixup, SpecAugment
from training.batch_augment import mask_spans, mixup, spec_augment


def batch() -> torch.Tensor:
    return torch.arange(4 * 10 * 8, dtype=torch.float32).reshape(4, 1, 10, 8) + 1000


def test_masks_hide_whole_bands_and_frames_no_wider_than_allowed():
    original = batch()
    masked = mask_spans(original, 2, masks=1, max_width=3, rng=np.random.default_rng(0))
    fill = original.mean(dim=(1, 2, 3))
    for index in range(4):
        hidden_bands = (masked[index, 0] == fill[index]).all(dim=1)  # a band: every frame replaced
        changed = (masked[index, 0] != original[index, 0]).any(dim=1)
        assert torch.equal(hidden_bands, changed) and int(hidden_bands.sum()) <= 3
    masked = mask_spans(original, 3, masks=2, max_width=2, rng=np.random.default_rng(1))
    hidden_frames = (masked[:, 0] != original[:, 0]).any(dim=1)
    assert (hidden_frames.sum(dim=1) <= 4).all() and hidden_frames.any()


def test_spec_augment_leaves_a_batch_alone_at_p_zero_and_masks_at_p_one():
    config = SpecAugment(p=0.0, freq_masks=2, max_bands=4, time_masks=2, max_frames=3)
    assert torch.equal(spec_augment(batch(), config, np.random.default_rng(2)), batch())
    config = SpecAugment(p=1.0, freq_masks=2, max_bands=4, time_masks=2, max_frames=3)
    changed = (spec_augment(batch(), config, np.random.default_rng(2)) != batch()).flatten(1).any(dim=1)
    assert changed.sum() >= 3  # a drawn width can be 0, but not for most examples


def test_mixup_blends_inputs_and_labels_with_the_same_weight():
    inputs = batch()
    labels = torch.nn.functional.one_hot(torch.tensor([0, 1, 2, 3]), 4).float()
    same, same_labels = mixup(inputs, labels, Mixup(p=0.0, alpha=0.4), np.random.default_rng(3))
    assert torch.equal(same, inputs) and torch.equal(same_labels, labels)
    mixed, mixed_labels = mixup(inputs, labels, Mixup(p=1.0, alpha=0.4), np.random.default_rng(3))
    torch.testing.assert_close(mixed_labels.sum(dim=1), torch.ones(4))
    assert (mixed_labels.max(dim=1).values >= 0.5).all()  # each example keeps the larger share
    for index in range(4):
        partner = int(mixed_labels[index].argsort()[-2]) if mixed_labels[index].max() < 1 else index
        keep = mixed_labels[index].max()
        torch.testing.assert_close(mixed[index], keep * inputs[index] + (1 - keep) * inputs[partner])

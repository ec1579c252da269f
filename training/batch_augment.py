"""Training-time augmentation of log-mel batches: SpecAugment-style masking and mixup.

Both draw from a numpy generator owned by one member network, so a training run is reproducible.
"""

from __future__ import annotations

import numpy as np
import torch

from pipeline.params import Mixup, SpecAugment


def mask_spans(
    batch: torch.Tensor, axis: int, masks: int, max_width: int, rng: np.random.Generator
) -> torch.Tensor:
    """`masks` spans per example along `axis` (2: mel bands, 3: frames), each 0..`max_width` wide,
    set to the example's mean level."""
    size, count = batch.shape[axis], batch.shape[0]
    fill = batch.mean(dim=(1, 2, 3), keepdim=True)
    positions = np.arange(size)[None, :]
    shape = (count, 1, size, 1) if axis == 2 else (count, 1, 1, size)
    for _ in range(masks):
        width = rng.integers(0, min(max_width, size) + 1, count)[:, None]
        start = (rng.random(count)[:, None] * (size - width + 1)).astype(int)
        hidden = torch.from_numpy((positions >= start) & (positions < start + width)).view(shape)
        batch = torch.where(hidden, fill, batch)
    return batch


def spec_augment(batch: torch.Tensor, config: SpecAugment, rng: np.random.Generator) -> torch.Tensor:
    """Frequency and time masks on a share `p` of the examples of a (B, 1, n_mels, frames) batch."""
    masked = mask_spans(batch, 2, config.freq_masks, config.max_bands, rng)
    masked = mask_spans(masked, 3, config.time_masks, config.max_frames, rng)
    chosen = torch.from_numpy(rng.random(batch.shape[0]) < config.p).view(-1, 1, 1, 1)
    return torch.where(chosen, masked, batch)


def mixup(
    batch: torch.Tensor, targets: torch.Tensor, config: Mixup, rng: np.random.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """Blend a share `p` of the examples with a random partner; `targets` are class probabilities."""
    count = batch.shape[0]
    partner = torch.from_numpy(rng.permutation(count))
    weight = rng.beta(config.alpha, config.alpha, count)
    weight = np.where(rng.random(count) < config.p, np.maximum(weight, 1 - weight), 1.0).astype(np.float32)
    keep = torch.from_numpy(weight)
    blended = keep.view(-1, 1, 1, 1) * batch + (1 - keep).view(-1, 1, 1, 1) * batch[partner]
    return blended, keep.view(-1, 1) * targets + (1 - keep).view(-1, 1) * targets[partner]

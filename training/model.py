"""The sound-material classifier: a small CNN over log-mel spectrograms."""

from __future__ import annotations

import torch
from torch import nn

from training.features import FeatureConfig, LogMel


def conv_block(in_channels: int, out_channels: int, pool: bool) -> nn.Sequential:
    layers: list[nn.Module] = [
        nn.Conv2d(in_channels, out_channels, kernel_size=3, padding=1, bias=False),
        nn.BatchNorm2d(out_channels),
        nn.ReLU(inplace=True),
    ]
    if pool:
        layers.append(nn.MaxPool2d(2))
    return nn.Sequential(*layers)


class SoundCNN(nn.Module):
    """Waveform windows (B, T) -> class logits (B, n_classes).

    Log-mel front end, input batch-norm, conv blocks (the last without pooling), then mean and max
    over time and frequency so the decision does not depend on where in the window the ring sits.
    """

    def __init__(self, features: FeatureConfig, n_classes: int, channels: list[int], dropout: float):
        super().__init__()
        self.front = LogMel(features)
        self.input_norm = nn.BatchNorm2d(1)
        blocks, previous = [], 1
        for index, width in enumerate(channels):
            blocks.append(conv_block(previous, width, pool=index < len(channels) - 1))
            previous = width
        self.body = nn.Sequential(*blocks)
        self.head = nn.Sequential(nn.Dropout(dropout), nn.Linear(2 * previous, n_classes))

    def forward(self, waveforms: torch.Tensor) -> torch.Tensor:
        maps = self.body(self.input_norm(self.front(waveforms)))
        pooled = torch.cat([maps.mean(dim=(2, 3)), maps.amax(dim=(2, 3))], dim=1)
        return self.head(pooled)

"""The sound-material classifier: small CNNs over a log-mel front end, averaged as an ensemble."""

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
    """Log-mel images (B, 1, n_mels, frames) -> class logits (B, n_classes).

    Input batch-norm, conv blocks (the last without pooling), then mean and max over time and
    frequency so the decision does not depend on where in the window the ring sits.
    """

    def __init__(self, n_classes: int, channels: list[int], dropout: float):
        super().__init__()
        self.input_norm = nn.BatchNorm2d(1)
        blocks, previous = [], 1
        for index, width in enumerate(channels):
            blocks.append(conv_block(previous, width, pool=index < len(channels) - 1))
            previous = width
        self.body = nn.Sequential(*blocks)
        self.head = nn.Sequential(nn.Dropout(dropout), nn.Linear(2 * previous, n_classes))

    def forward(self, log_mels: torch.Tensor) -> torch.Tensor:
        maps = self.body(self.input_norm(log_mels))
        pooled = torch.cat([maps.mean(dim=(2, 3)), maps.amax(dim=(2, 3))], dim=1)
        return self.head(pooled)


class SoundEnsemble(nn.Module):
    """Waveform windows (B, T) -> class probabilities (B, n_classes): the mean softmax of the members,
    which share one log-mel front end."""

    def __init__(self, features: FeatureConfig, members: list[SoundCNN]):
        super().__init__()
        if not members:
            raise ValueError("an ensemble needs at least one member network")
        self.front = LogMel(features)
        self.members = nn.ModuleList(members)

    def forward(self, waveforms: torch.Tensor) -> torch.Tensor:
        log_mels = self.front(waveforms)
        return torch.stack([torch.softmax(member(log_mels), dim=1) for member in self.members]).mean(dim=0)

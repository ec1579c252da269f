"""Fitting an ensemble of SoundCNNs on precomputed log-mel inputs, members trained in lockstep."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from pipeline.params import TrainParams
from training.batch_augment import mixup, spec_augment
from training.features import FeatureConfig, LogMel, fit_window
from training.model import SoundCNN


@dataclass(frozen=True)
class Examples:
    """Model inputs (N, 1, n_mels, frames) and their class indices (N,)."""

    log_mels: torch.Tensor
    labels: torch.Tensor

    def subset(self, rows: np.ndarray) -> Examples:
        index = torch.from_numpy(np.asarray(rows, dtype=np.int64))
        return Examples(self.log_mels[index], self.labels[index])


def log_mel_inputs(clips: list[np.ndarray], features: FeatureConfig) -> torch.Tensor:
    """The network input of each clip: its impact window as a log-mel image."""
    windows = torch.from_numpy(
        np.stack([fit_window(np.asarray(c, dtype=np.float32), features) for c in clips])
    )
    with torch.inference_mode():
        return LogMel(features)(windows)


def member_seed(*keys: int) -> int:
    """A 32-bit seed for one member network, derived from integer keys."""
    return int(np.random.SeedSequence(list(keys)).generate_state(1)[0])


def class_weights(labels: torch.Tensor, n_classes: int) -> torch.Tensor:
    """Inverse-frequency weights (mean 1) so that rare materials count as much as common ones."""
    counts = np.bincount(labels.numpy(), minlength=n_classes).astype(np.float64)
    if (counts == 0).any():
        raise ValueError("every class needs at least one training clip")
    return torch.tensor(counts.sum() / (n_classes * counts), dtype=torch.float32)


class Member:
    """One network with its optimiser, schedule and random generators."""

    def __init__(self, n_classes: int, train: TrainParams, seed: int):
        torch.manual_seed(seed)
        self.network = SoundCNN(n_classes, list(train.channels), train.dropout)
        self.optimiser = torch.optim.AdamW(
            self.network.parameters(), lr=train.learning_rate, weight_decay=train.weight_decay
        )
        self.scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(self.optimiser, T_max=train.epochs)
        self.shuffler = torch.Generator().manual_seed(seed)
        self.rng = np.random.default_rng(seed)

    def run_epoch(
        self, fit: Examples, targets: torch.Tensor, loss_fn: nn.Module, train: TrainParams
    ) -> float:
        """One pass over `fit` (targets as class probabilities); returns the mean training loss."""
        self.network.train()
        order, total = torch.randperm(len(fit.labels), generator=self.shuffler), 0.0
        for start in range(0, len(order), train.batch_size):
            batch = order[start : start + train.batch_size]
            inputs, wanted = fit.log_mels[batch], targets[batch]
            if train.spec_augment is not None:
                inputs = spec_augment(inputs, train.spec_augment, self.rng)
            if train.mixup is not None:
                inputs, wanted = mixup(inputs, wanted, train.mixup, self.rng)
            self.optimiser.zero_grad()
            loss = loss_fn(self.network(inputs), wanted)
            loss.backward()
            self.optimiser.step()
            total += loss.item() * len(batch)
        self.scheduler.step()
        self.network.eval()
        return total / len(fit.labels)


def ensemble_probabilities(networks: list[SoundCNN], log_mels: torch.Tensor) -> torch.Tensor:
    """The members' mean softmax output."""
    with torch.inference_mode():
        return torch.stack([torch.softmax(n.eval()(log_mels), dim=1) for n in networks]).mean(dim=0)


def fit_ensemble(
    fit: Examples,
    n_classes: int,
    train: TrainParams,
    seeds: list[int],
    monitor: Examples | None = None,
    desc: str = "train: epochs",
    bars: bool = True,
) -> tuple[list[SoundCNN], list[dict[str, float]]]:
    """Train one member per seed for `train.epochs` epochs; the last epoch's weights are kept.

    With `monitor`, each epoch's row of the history also holds the ensemble's loss and accuracy on it.
    """
    loss_fn = nn.CrossEntropyLoss(weight=class_weights(fit.labels, n_classes))
    targets = nn.functional.one_hot(fit.labels, n_classes).float()
    members = [Member(n_classes, train, seed) for seed in seeds]
    history = []
    epochs = tqdm(
        range(1, train.epochs + 1), desc=desc, unit="epoch", leave=monitor is not None, disable=not bars
    )
    for epoch in epochs:
        row = {
            "epoch": epoch,
            "train_loss": float(np.mean([m.run_epoch(fit, targets, loss_fn, train) for m in members])),
        }
        if monitor is not None:
            probabilities = ensemble_probabilities([m.network for m in members], monitor.log_mels)
            row["val_loss"] = float(
                nn.functional.nll_loss(
                    torch.log(probabilities.clamp_min(1e-12)), monitor.labels, weight=loss_fn.weight
                )
            )
            row["val_accuracy"] = float((probabilities.argmax(1) == monitor.labels).float().mean())
        history.append(row)
    return [m.network for m in members], history

"""Every labelled clip and augmented copy of the dataset, decoded once, with the network inputs."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from pipeline.audio.augment import AUGMENTED_FILE, load_augmented
from pipeline.audio.manifest import load_decoded
from training.features import FeatureConfig
from training.fitting import Examples, log_mel_inputs


@dataclass(frozen=True)
class ClipSet:
    """The real clips (manifest order) and their augmented copies, as clips and as model inputs."""

    manifest: pd.DataFrame
    clips: list[np.ndarray]  # decoded real clips, mono float32
    real: Examples  # one example per real clip
    copies: Examples  # one example per augmented copy
    copy_source: np.ndarray  # row of the real clip each copy was made from

    def rows(self, split: str) -> np.ndarray:
        """Rows of the clips of one split (train, val or test)."""
        return np.flatnonzero(self.manifest["split"].to_numpy() == split)

    def fit_examples(self, rows: np.ndarray) -> Examples:
        """The real clips at `rows` plus every augmented copy made from one of them."""
        copies = np.flatnonzero(np.isin(self.copy_source, rows))
        return Examples(
            torch.cat([self.real.log_mels[rows], self.copies.log_mels[copies]]),
            torch.cat([self.real.labels[rows], self.copies.labels[copies]]),
        )

    def materials(self, rows: np.ndarray) -> list[str]:
        return list(self.manifest["material"].to_numpy()[rows])


def class_order(manifest: pd.DataFrame, materials: list[str]) -> list[str]:
    """Classes in the order of `audio.materials`, keeping only those with clips."""
    present = set(manifest["material"])
    return [name for name in materials if name in present]


def read_augmented(dataset_dir: Path, manifest: pd.DataFrame) -> pd.DataFrame:
    """The augmented manifest; copies of clips the clip manifest does not hold are an error."""
    path = dataset_dir / AUGMENTED_FILE
    if not path.is_file():
        raise FileNotFoundError(f"augmented manifest {path} not found (run `matcha augment`)")
    augmented = pd.read_parquet(path)
    stray = sorted(set(augmented["source_clip_id"]) - set(manifest["clip_id"]))
    if stray:
        raise ValueError(f"{path} holds copies of clips the clip manifest lacks: {', '.join(stray[:5])}")
    return augmented


def load_clip_set(
    manifest: pd.DataFrame,
    dataset_dir: Path,
    classes: list[str],
    features: FeatureConfig,
    use_augmented: bool,
) -> ClipSet:
    """Decode every clip (and, with `use_augmented`, every copy) and compute the model inputs."""
    manifest = manifest.reset_index(drop=True)
    to_index = {name: i for i, name in enumerate(classes)}
    clips = [load_decoded(dataset_dir, clip_id) for clip_id in manifest["clip_id"]]
    real = Examples(
        log_mel_inputs(clips, features), torch.tensor([to_index[m] for m in manifest["material"]])
    )
    augmented = read_augmented(dataset_dir, manifest) if use_augmented else pd.DataFrame()
    if augmented.empty:
        empty = real.subset(np.zeros(0, dtype=int))
        return ClipSet(manifest, clips, real, empty, np.zeros(0, dtype=int))
    row_of = {clip_id: row for row, clip_id in enumerate(manifest["clip_id"])}
    copies = Examples(
        log_mel_inputs([load_augmented(dataset_dir, aug_id) for aug_id in augmented["aug_id"]], features),
        torch.tensor([to_index[m] for m in augmented["material"]]),
    )
    return ClipSet(manifest, clips, real, copies, np.array([row_of[c] for c in augmented["source_clip_id"]]))

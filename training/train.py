"""Stage `train`: fit the sound CNN on train (+ augmented) clips, stop early on val, score on test."""

from __future__ import annotations

import copy
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch
from torch import nn
from tqdm import tqdm

from pipeline.audio.augment import AUGMENTED_FILE, load_augmented
from pipeline.audio.manifest import MANIFEST_FILE, load_decoded, manifest_hash, read_manifest
from pipeline.audio.reader import impact_level_db
from pipeline.params import Params, TrainParams, as_plain
from training.checkpoint import save_checkpoint
from training.evaluation import score
from training.features import FeatureConfig, fit_window
from training.model import SoundCNN
from training.plots import write_plots
from training.predict import NO_CLEAR_IMPACT, SoundClassifier


@dataclass
class LabelledClips:
    """Decoded clips of one split with their material labels."""

    clips: list[np.ndarray]
    materials: list[str]


@dataclass(frozen=True)
class TrainResult:
    classifier: SoundClassifier
    metrics: dict[str, Any]
    curves: pd.DataFrame
    test_actual: list[str]
    test_predicted: list[str]


def class_order(manifest: pd.DataFrame, materials: list[str]) -> list[str]:
    """Classes in the order of `audio.materials`, keeping only those with clips."""
    present = set(manifest["material"])
    return [name for name in materials if name in present]


def load_split(manifest: pd.DataFrame, dataset_dir: Path, split: str) -> LabelledClips:
    rows = manifest[manifest["split"] == split]
    return LabelledClips([load_decoded(dataset_dir, c) for c in rows["clip_id"]], list(rows["material"]))


def with_augmented(train: LabelledClips, manifest: pd.DataFrame, dataset_dir: Path) -> LabelledClips:
    """The train split plus its augmented copies."""
    augmented_path = dataset_dir / AUGMENTED_FILE
    if not augmented_path.is_file():
        raise FileNotFoundError(f"augmented manifest {augmented_path} not found (run `matcha augment`)")
    augmented = pd.read_parquet(augmented_path)
    stray = sorted(
        set(augmented["source_clip_id"]) - set(manifest.loc[manifest["split"] == "train", "clip_id"])
    )
    if stray:
        raise ValueError(
            f"{augmented_path} holds copies of clips outside the train split: {', '.join(stray[:5])}"
        )
    return LabelledClips(
        train.clips + [load_augmented(dataset_dir, aug_id) for aug_id in augmented["aug_id"]],
        train.materials + list(augmented["material"]),
    )


def calibrate_gate(train_clips: list[np.ndarray], sample_rate: int, margin_db: float) -> float:
    """Silence gate in dBFS: the quietest real train clip's impact level minus `margin_db`."""
    return min(impact_level_db(clip, sample_rate) for clip in train_clips) - margin_db


def class_weights(labels: np.ndarray, n_classes: int) -> torch.Tensor:
    """Inverse-frequency weights (mean 1) so that rare materials count as much as common ones."""
    counts = np.bincount(labels, minlength=n_classes).astype(np.float64)
    if (counts == 0).any():
        raise ValueError("every class needs at least one training clip")
    weights = counts.sum() / (n_classes * counts)
    return torch.tensor(weights, dtype=torch.float32)


def windows_tensor(clips: list[np.ndarray], features: FeatureConfig) -> torch.Tensor:
    return torch.from_numpy(np.stack([fit_window(clip, features) for clip in clips]))


def train_classifier(
    manifest: pd.DataFrame,
    dataset_dir: Path,
    materials: list[str],
    sample_rate: int,
    train: TrainParams,
    seed: int,
    use_augmented: bool = True,
) -> TrainResult:
    """Train, early-stop on val loss, calibrate the gate and score val and test through the classifier."""
    torch.manual_seed(seed)
    classes = class_order(manifest, materials)
    features = FeatureConfig.from_params(sample_rate, train)
    real_train = load_split(manifest, dataset_dir, "train")
    fit = with_augmented(real_train, manifest, dataset_dir) if use_augmented else real_train
    val = load_split(manifest, dataset_dir, "val")
    test = load_split(manifest, dataset_dir, "test")
    to_index = {name: i for i, name in enumerate(classes)}
    x_fit, y_fit = windows_tensor(fit.clips, features), torch.tensor([to_index[m] for m in fit.materials])
    x_val, y_val = windows_tensor(val.clips, features), torch.tensor([to_index[m] for m in val.materials])

    model = SoundCNN(features, len(classes), train.channels, train.dropout)
    loss_fn = nn.CrossEntropyLoss(weight=class_weights(y_fit.numpy(), len(classes)))
    optimiser = torch.optim.AdamW(model.parameters(), lr=train.learning_rate, weight_decay=train.weight_decay)
    epochs, batch_size, patience = train.epochs, train.batch_size, train.patience
    scheduler = torch.optim.lr_scheduler.CosineAnnealingLR(optimiser, T_max=max(1, epochs))
    shuffler = torch.Generator().manual_seed(seed)
    history, best_loss, best_state, best_epoch, waited = [], np.inf, None, 0, 0
    started = time.perf_counter()
    progress = tqdm(range(1, epochs + 1), desc="train: epochs", unit="epoch")
    for epoch in progress:
        model.train()
        order, total = torch.randperm(len(y_fit), generator=shuffler), 0.0
        for start in range(0, len(order), batch_size):
            batch = order[start : start + batch_size]
            optimiser.zero_grad()
            loss = loss_fn(model(x_fit[batch]), y_fit[batch])
            loss.backward()
            optimiser.step()
            total += loss.item() * len(batch)
        scheduler.step()
        model.eval()
        with torch.inference_mode():
            val_logits = model(x_val)
            val_loss = float(nn.functional.cross_entropy(val_logits, y_val, weight=loss_fn.weight))
            val_accuracy = float((val_logits.argmax(1) == y_val).float().mean())
        history.append(
            {
                "epoch": epoch,
                "train_loss": total / len(y_fit),
                "val_loss": val_loss,
                "val_accuracy": val_accuracy,
            }
        )
        progress.set_postfix(val_loss=f"{val_loss:.3f}", val_acc=f"{val_accuracy:.2f}")
        if val_loss < best_loss - 1e-4:
            best_loss, best_state, best_epoch, waited = val_loss, copy.deepcopy(model.state_dict()), epoch, 0
        else:
            waited += 1
            if waited >= patience:
                break
    train_seconds = time.perf_counter() - started
    model.load_state_dict(best_state)
    gate = calibrate_gate(real_train.clips, sample_rate, train.gate_margin_db)
    classifier = SoundClassifier(model, classes, features, gate)
    test_predicted = predicted_names(classifier, test.clips)
    metrics = {
        "val": score(val.materials, predicted_names(classifier, val.clips), classes),
        "test": score(test.materials, test_predicted, classes),
        "best_epoch": best_epoch,
        "epochs_run": len(history),
        "train_seconds": train_seconds,
        "train_examples": len(y_fit),
        "gate_db": gate,
    }
    metrics["val_accuracy"] = metrics["val"]["accuracy"]
    metrics["test_accuracy"] = metrics["test"]["accuracy"]
    return TrainResult(classifier, metrics, pd.DataFrame(history), test.materials, test_predicted)


def predicted_names(classifier: SoundClassifier, clips: list[np.ndarray]) -> list[str]:
    return [p.material or NO_CLEAR_IMPACT for p in classifier.predict_many(clips)]


def build_checkpoint(result: TrainResult, train: TrainParams, manifest: pd.DataFrame) -> dict[str, Any]:
    classifier = result.classifier
    return {
        "state_dict": classifier.model.state_dict(),
        "classes": classifier.classes,
        "features": classifier.features.as_dict(),
        "architecture": {"channels": list(train.channels), "dropout": train.dropout},
        "gate_db": classifier.gate_db,
        "train_params": as_plain(train),
        "manifest_hash": manifest_hash(manifest),
        "metrics": json.loads(json.dumps(result.metrics)),
    }


def run_training(
    dataset_dir: Path, model_path: Path, metrics_path: Path, plot_dir: Path, params: Params
) -> TrainResult:
    """The whole stage: train, then write checkpoint, metrics and plots."""
    manifest = read_manifest(dataset_dir / MANIFEST_FILE)
    train = params["train"]
    torch.set_num_threads(train.threads)
    result = train_classifier(
        manifest,
        dataset_dir,
        list(params["audio"]["materials"]),
        int(params["audio"]["sample_rate"]),
        train,
        int(params["seed"]),
    )
    save_checkpoint(model_path, build_checkpoint(result, train, manifest))
    metrics_path.parent.mkdir(parents=True, exist_ok=True)
    metrics_path.write_text(json.dumps(result.metrics, indent=2) + "\n")
    write_plots(
        plot_dir,
        result.curves,
        result.test_actual,
        result.test_predicted,
        result.metrics["test"]["confusion"],
    )
    return result

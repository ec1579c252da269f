"""The checkpoint `models/sound.pt` (DESIGN.md §3): weights plus everything needed to use them."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch

FORMAT = "matcha-sound-classifier/1"
# Fields a caller may pin with `expect=`; each maps to where it lives in the checkpoint.
CHECKABLE = {
    "classes": ("classes",),
    "sample_rate": ("features", "sample_rate"),
    "clip_seconds": ("features", "clip_seconds"),
    "pre_onset_s": ("features", "pre_onset_s"),
    "n_mels": ("features", "n_mels"),
    "n_fft": ("features", "n_fft"),
    "hop_length": ("features", "hop_length"),
    "manifest_hash": ("manifest_hash",),
}


def save_checkpoint(path: Path, content: dict[str, Any]) -> None:
    """Write the checkpoint dictionary (see `training.train.build_checkpoint`)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"format": FORMAT, **content}, path)


def load_checkpoint(path: Path) -> dict[str, Any]:
    """Read a checkpoint; a missing file or a foreign format is an error naming the file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"sound model {path} not found (run `matcha train` or `dvc repro train`)")
    try:
        content = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # torch raises several unrelated types for a damaged file
        raise ValueError(f"sound model {path} cannot be read: {error}") from None
    if not isinstance(content, dict) or content.get("format") != FORMAT:
        raise ValueError(f"{path} is not a sound classifier checkpoint of format {FORMAT}")
    return content


def checked_value(content: dict[str, Any], field: str) -> Any:
    """The value of one checkable field in a checkpoint."""
    value: Any = content
    for key in CHECKABLE[field]:
        value = value[key]
    return value


def check_expectations(path: Path, content: dict[str, Any], expect: dict[str, Any]) -> None:
    """Refuse a checkpoint made with other parameters than the caller's, naming every mismatch."""
    unknown = sorted(set(expect) - set(CHECKABLE))
    if unknown:
        raise KeyError(
            f"cannot check checkpoint field(s) {', '.join(unknown)}; checkable: {', '.join(CHECKABLE)}"
        )
    mismatches = []
    for field, wanted in expect.items():
        actual = checked_value(content, field)
        same = list(actual) == list(wanted) if field == "classes" else actual == type(actual)(wanted)
        if not same:
            mismatches.append(f"{field}={actual!r} (expected {wanted!r})")
    if mismatches:
        raise ValueError(f"sound model {path} was trained with other parameters: {'; '.join(mismatches)}")

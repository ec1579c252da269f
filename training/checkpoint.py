"""The checkpoint `models/sound.pt`: the ensemble's weights plus everything needed to use them."""

from __future__ import annotations

import io
import pickle
import zipfile
from pathlib import Path
from typing import Any

import torch

from pipeline.atomic import write_atomically

FORMAT = "matcha-sound-classifier/2"  # /2: an ensemble ("members"); /1 held one network
FOLDS_FORMAT = "matcha-sound-folds/1"  # out-of-fold ensembles over the non-test clips
WRITTEN_AS = {FORMAT: "models/sound.pt", FOLDS_FORMAT: "models/sound_folds.pt"}  # for error messages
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


def save_checkpoint(path: Path, content: dict[str, Any], format_name: str = FORMAT) -> None:
    """Write a checkpoint dictionary (see `training.train.build_checkpoint`), complete or not at all."""
    buffer = io.BytesIO()
    torch.save({"format": format_name, **content}, buffer)
    write_atomically(Path(path), buffer.getvalue())


def not_a_checkpoint(path: Path, reason: str, format_name: str) -> ValueError:
    return ValueError(
        f"{path} is not a sound-classifier checkpoint ({reason}); "
        f"use a {WRITTEN_AS[format_name]} written by `matcha train` (`dvc repro train`)"
    )


def load_checkpoint(path: Path, format_name: str = FORMAT) -> dict[str, Any]:
    """Read a checkpoint of `format_name`; a missing file, a file of another kind or format is an error
    naming the file.

    Only tensors and plain values are unpickled (`weights_only`): a file holding other Python
    objects is refused, never executed.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"sound model {path} not found (run `matcha train` or `dvc repro train`)")
    if not zipfile.is_zipfile(path):
        raise not_a_checkpoint(path, "not a file written by torch.save", format_name)
    try:
        content = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError:  # torch's message would advise weights_only=False: never do that
        raise not_a_checkpoint(
            path, "it holds Python objects other than tensors and plain values", format_name
        ) from None
    except (RuntimeError, EOFError, OSError):
        raise not_a_checkpoint(path, "a damaged or truncated torch file", format_name) from None
    found = content.get("format") if isinstance(content, dict) else None
    if found != format_name:
        raise not_a_checkpoint(path, f"format {found!r}, expected {format_name!r}", format_name)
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

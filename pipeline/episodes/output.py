"""The output folder of one setting: what is already recorded, and what is stale.

`generation.json` in the folder holds a fingerprint of everything the recordings were made
from (the parameters episodes read, model and calibration files, the clip manifest, the code).
A matching fingerprint lets a re-run keep every complete episode (resume); a different one means
the recordings are stale and are removed before new ones are made.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from pipeline.atomic import TEMPORARY_SUFFIX, write_atomically
from pipeline.record.reader import read_episode

FINGERPRINT_FILE = "generation.json"
EPISODE_SUFFIX = ".mcap"


def _file_digest(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _code_digest(packages: Iterable[Path]) -> str:
    digest = hashlib.sha256()
    for package in packages:
        for source in sorted(package.rglob("*.py")):
            digest.update(str(source.relative_to(package.parent)).encode())
            digest.update(source.read_bytes())
    return digest.hexdigest()


def fingerprint(
    episode_params: dict[str, Any], input_files: Iterable[Path], code_packages: Iterable[Path]
) -> dict[str, Any]:
    """What a setting's recordings depend on; missing input files are recorded as missing."""
    inputs = {str(p): (_file_digest(p) if p.is_file() else "missing") for p in input_files}
    document = {
        "params": hashlib.sha256(
            json.dumps(episode_params, sort_keys=True, default=str).encode()
        ).hexdigest(),
        "inputs": inputs,
        "code": _code_digest(code_packages),
    }
    document["key"] = hashlib.sha256(json.dumps(document, sort_keys=True).encode()).hexdigest()
    return document


def is_complete(path: Path) -> bool:
    """Whether an episode file holds a finished, complete outcome (read through the recorder's reader)."""
    try:
        record = read_episode(path, topics=())
    except Exception:  # unreadable: treat as not recorded
        return False
    outcome = record.outcome or {}
    return not record.truncated and outcome.get("complete") == "true"


def prepare_output(
    out_dir: Path, episode_ids: list[str], current: dict[str, Any]
) -> tuple[set[str], list[str]]:
    """Make `out_dir` ready for the planned episodes; return (complete ids, notes on what changed).

    Removes half-written temporary files of a killed run, recordings made from other inputs, and
    recordings of episodes outside the plan; then writes the current fingerprint.
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    notes: list[str] = []
    for leftover in out_dir.glob(f".*{TEMPORARY_SUFFIX}"):
        leftover.unlink()
    recorded = {p.name[: -len(EPISODE_SUFFIX)]: p for p in out_dir.glob(f"*{EPISODE_SUFFIX}")}
    fingerprint_path = out_dir / FINGERPRINT_FILE
    previous = _read_fingerprint(fingerprint_path)
    if recorded and (previous is None or previous.get("key") != current["key"]):
        notes.append(
            f"inputs changed since the {len(recorded)} recording(s) in {out_dir} were made; regenerating"
        )
        for path in recorded.values():
            path.unlink()
        recorded = {}
    planned = set(episode_ids)
    outside = sorted(name for name in recorded if name not in planned)
    if outside:
        notes.append(f"removed {len(outside)} recording(s) outside the planned seeds from {out_dir}")
        for name in outside:
            recorded.pop(name).unlink()
    write_atomically(fingerprint_path, json.dumps(current, indent=2, sort_keys=True) + "\n")
    return {name for name, path in recorded.items() if is_complete(path)}, notes


def _read_fingerprint(path: Path) -> dict[str, Any] | None:
    try:
        document = json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    return document if isinstance(document, dict) else None


def episode_path(out_dir: Path, episode_id: str) -> Path:
    """Where an episode's recording lives in its setting's folder."""
    return out_dir / f"{episode_id}{EPISODE_SUFFIX}"

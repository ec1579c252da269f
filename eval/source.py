"""Where scores come from: an episode index parquet, or any folder of MCAP recordings."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import pandas as pd

from eval.scores import check_index


def load_episodes(source: Path) -> pd.DataFrame:
    """The episode index at `source`: a parquet file, or a folder of .mcap files indexed now."""
    if source.is_dir():
        from pipeline.record.index import build_index

        if not any(source.rglob("*.mcap")):
            raise FileNotFoundError(f"no .mcap recordings under {source}")
        with tempfile.TemporaryDirectory(prefix="matcha-index-") as scratch:
            episodes, _turns = build_index(source, Path(scratch) / "episodes.parquet")
    elif source.is_file():
        try:
            episodes = pd.read_parquet(source)
        except Exception as error:  # pyarrow raises several types for a file that is not parquet
            raise ValueError(f"episode index {source} is not a readable parquet file: {error}") from error
    else:
        raise FileNotFoundError(f"episode index or recordings folder {source} not found")
    check_index(episodes, str(source))
    if episodes.empty:
        raise ValueError(f"episode index {source} holds no episodes")
    return episodes


def read_sound_accuracy(path: Path) -> float | None:
    """`test_accuracy` from the sound metrics file, None when the file does not exist."""
    if not path.is_file():
        return None
    try:
        document = json.loads(path.read_text())
        accuracy = float(document["test_accuracy"])
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path}: needs a numeric top-level 'test_accuracy' ({error})") from error
    if not 0.0 <= accuracy <= 1.0:
        raise ValueError(f"{path}: test_accuracy must be a fraction in [0, 1], got {accuracy}")
    return accuracy

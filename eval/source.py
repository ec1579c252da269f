"""Where scores come from: an episode index parquet, or any folder of MCAP recordings."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import pandas as pd

from eval.scores import check_index
from eval.stats import SoundAccuracy
from pipeline.record.index import Duplicate, build_index, recording_files, unique_episodes

# written by `matcha test-sound`: the final model on the test clips
SOUND_ACCURACY_KEYS = ("test_accuracy", "test_ci_low", "test_ci_high")
SOUND_COUNT_KEYS = ("test_correct", "test_clips")


def load_episodes(source: Path) -> tuple[pd.DataFrame, list[Duplicate]]:
    """The episode index at `source` (a parquet file, or a folder of .mcap files indexed now), one
    row per episode id, and the rows left out because they repeat an episode id."""
    if source.is_dir():
        if not recording_files(source):
            raise FileNotFoundError(f"no .mcap recordings under {source}")
        with tempfile.TemporaryDirectory(prefix="matcha-index-") as scratch:
            episodes, _turns = build_index(source, Path(scratch) / "episodes.parquet", keep_duplicates=True)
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
    return unique_episodes(episodes)


def read_sound_accuracy(path: Path) -> SoundAccuracy | None:
    """The test accuracy, its interval and counts from the sound metrics file; None without the file."""
    if not path.is_file():
        return None
    keys = (*SOUND_ACCURACY_KEYS, *SOUND_COUNT_KEYS)
    try:
        document = json.loads(path.read_text())
        values = [float(document[key]) for key in SOUND_ACCURACY_KEYS]
        counts = [int(document[key]) for key in SOUND_COUNT_KEYS]
    except (json.JSONDecodeError, KeyError, TypeError, ValueError) as error:
        raise ValueError(
            f"{path}: needs numeric top-level {', '.join(keys)} ({error!r}); "
            "(metrics written before the test-sound stage lack them: re-run `dvc repro test-sound`)"
        ) from error
    try:
        return SoundAccuracy(*values, *counts)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from error

"""Where the pipeline's stages read and write, relative to the repository root (as in dvc.yaml)."""

from __future__ import annotations

from pathlib import Path

DATASET_DIR = Path("datasets/ycb_impact")  # clips.parquet, clips/, augmented.parquet, augmented/
SOURCE_LISTING = DATASET_DIR / "source.tsv"  # the files of the audio sources (stage source), for DVC
SOUND_MODEL = Path("models/sound.pt")
SOUND_FOLDS = Path("models/sound_folds.pt")  # out-of-fold models over the non-test clips
SOUND_METRICS = Path("metrics/sound.json")  # the final model on the test clips (stage test-sound)
SOUND_TRAIN_METRICS = Path("metrics/sound_train.json")  # cross-validation, session shift, val (stage train)
PERCEPTION_CALIBRATION = Path("models/perception.json")
PLOTS_DIR = Path("plots")
EPISODES_DIR = Path("episodes")  # one folder per setting
EPISODE_INDEX = Path("index/episodes.parquet")
TURN_INDEX = Path("index/turns.parquet")
EPISODE_METRICS = Path("metrics/episodes.json")
REPORT = Path("reports/table.md")

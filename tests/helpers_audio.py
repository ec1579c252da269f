"""Small synthetic impact clips for the audio and training tests (the real clips are never copied here)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import soundfile as sf
import yaml

from pipeline.params import Params, load_params

REPO_PARAMS = Path(__file__).resolve().parent.parent / "params.yaml"
TONE_HZ = {"metal": 3000.0, "glass": 5000.0, "ceramic": 2000.0, "plastic": 500.0}


def project_params() -> Params:
    """The repository's params.yaml (tests change copies of its sections with dataclasses.replace)."""
    return load_params(REPO_PARAMS)


def seeded_split(params: Params) -> Params:
    """`params` with `split.test: seeded`: val and test both drawn from one source folder."""
    return dataclasses.replace(params, split=dataclasses.replace(params.split, test="seeded"))


def seeded_params_file(folder: Path) -> Path:
    """A copy of params.yaml in `folder` with `split.test: seeded` (for `matcha prepare --source`)."""
    document = yaml.safe_load(REPO_PARAMS.read_text(encoding="utf-8"))
    document["split"]["test"] = "seeded"
    path = folder / "params.yaml"
    path.write_text(yaml.safe_dump(document), encoding="utf-8")
    return path


def knock(material: str, index: int, rate: int = 48000, seconds: float = 0.5) -> np.ndarray:
    """A decaying tone with a material-specific pitch, stereo float32."""
    t = np.arange(round(rate * seconds)) / rate
    onset = 0.05 + 0.01 * index
    envelope = np.where(t >= onset, np.exp(-12 * (t - onset)), 0.0)
    wave = 0.4 * envelope * np.sin(2 * np.pi * TONE_HZ[material] * (1 + 0.01 * index) * t)
    return np.stack([wave, 0.9 * wave], axis=1).astype(np.float32)


def write_source(root: Path, per_material: int = 4, split_folders: bool = False) -> Path:
    """A source folder of `<material>/Clip_N.wav` (or `<material>/{train,test}/Clip_N.wav`)."""
    for material in TONE_HZ:
        for index in range(1, per_material + 1):
            folder = root / material
            if split_folders:
                folder = folder / ("train" if index % 2 else "test")
            folder.mkdir(parents=True, exist_ok=True)
            sf.write(folder / f"Clip_{index}.wav", knock(material, index), 48000, subtype="PCM_16")
    return root

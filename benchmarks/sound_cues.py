"""Recording cues of the train clips: what, besides the material, tells the materials apart.

    python -m benchmarks.sound_cues              # per-material table and the cue-only classifier

Each shipped material was recorded in its own session, so properties of the recording (sample rate,
channels, clip length, where the impact sits, the noise floor) may predict the material as well as
its sound does, and a network can learn them instead. This reads `audio.source` only (never
`audio.test_source`), measures each property per clip, and cross-validates (leave one clip out) a
small classifier on the properties the network can see: if it predicts the material, so can the
network, without hearing the material.
"""

from __future__ import annotations

import argparse
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import soundfile as sf
from scipy import signal
from sklearn.linear_model import LogisticRegression
from sklearn.model_selection import LeaveOneOut, cross_val_predict
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from pipeline.audio.reader import frame_rms, read_clip
from pipeline.params import load_params
from training.features import FeatureConfig, loudest_sample

HIGH_PASS_HZ = 150.0  # the network's lowest mel band (train.f_min_hz): the floor it can hear
# the properties the network's input shows, apart from the material's sound
VISIBLE = ("floor_db", "padded", "impact_s")


@dataclass(frozen=True)
class Cues:
    """One clip's recording properties."""

    material: str
    rate: int  # source file's sample rate
    seconds: float  # source file's length
    lr_correlation: float  # of the two channels (1.0: the same signal twice)
    impact_s: float  # start of the loudest 10 ms
    floor_db: float  # background (median 10 ms level before the impact, above 150 Hz) below the impact
    padded: float  # share of the network's window beyond the clip's end (digital silence)


def clip_cues(path: Path, material: str, features: FeatureConfig) -> Cues:
    """Measure one clip (at the project rate, as the network hears it, except the header's fields)."""
    frames, rate = sf.read(str(path), dtype="float32", always_2d=True)
    stereo = frames.shape[1] == 2 and np.std(frames[:, 0]) > 0 and np.std(frames[:, 1]) > 0
    correlation = float(np.corrcoef(frames[:, 0], frames[:, 1])[0, 1]) if stereo else 1.0
    audio = read_clip(path, features.sample_rate).audio
    impact = loudest_sample(audio, features.sample_rate)
    high = signal.butter(4, HIGH_PASS_HZ, "highpass", fs=features.sample_rate, output="sos")
    frame = round(0.01 * features.sample_rate)
    levels = 20 * np.log10(frame_rms(signal.sosfilt(high, audio), frame) + 1e-12)
    peak = int(np.argmax(levels))
    lead = levels[: max(peak - 2, 1)]
    start = impact - round(features.pre_onset_s * features.sample_rate)
    beyond = max(0, start + features.window_frames - audio.size)
    return Cues(
        material=material,
        rate=int(rate),
        seconds=frames.shape[0] / rate,
        lr_correlation=correlation,
        impact_s=impact / features.sample_rate,
        floor_db=float(np.median(lead) - levels[peak]),
        padded=beyond / features.window_frames,
    )


def read_cues(source: Path, materials: list[str], features: FeatureConfig) -> list[Cues]:
    """Every clip of `source` (`<material>/*.wav`), material by material."""
    found = []
    for material in materials:
        for path in sorted((source / material).glob("*.wav")):
            found.append(clip_cues(path, material, features))
    if not found:
        raise FileNotFoundError(f"no <material>/*.wav clips under {source}")
    return found


def cue_only_accuracy(cues: list[Cues], names: tuple[str, ...]) -> tuple[float, np.ndarray]:
    """Leave-one-out accuracy of a logistic regression on the properties `names` alone, and its
    predictions."""
    x = np.array([[getattr(c, name) for name in names] for c in cues])
    y = np.array([c.material for c in cues])
    model = make_pipeline(StandardScaler(), LogisticRegression(max_iter=2000))
    predicted = cross_val_predict(model, x, y, cv=LeaveOneOut())
    return float(np.mean(predicted == y)), predicted


def summary_rows(cues: list[Cues]) -> list[str]:
    """A markdown table: per material, each property's min / median / max."""
    fields = [name for name in asdict(cues[0]) if name != "material"]
    materials = list(dict.fromkeys(c.material for c in cues))
    header = " | ".join(f"{m} ({sum(c.material == m for c in cues)})" for m in materials)
    rows = [f"| property | {header} |"]
    rows.append("|---|" + "---|" * len(materials))
    for name in fields:
        cells = []
        for material in materials:
            values = np.array([getattr(c, name) for c in cues if c.material == material], dtype=float)
            low, mid, high = np.min(values), np.median(values), np.max(values)
            cells.append(f"{mid:.3g}" if low == high else f"{low:.3g} / {mid:.3g} / {high:.3g}")
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", type=Path, default=Path("params.yaml"))
    args = parser.parse_args()
    params = load_params(args.params)
    features = FeatureConfig.from_params(params.audio.sample_rate, params.train)
    cues = read_cues(Path(params.audio.source), list(params.audio.materials), features)
    print("\n".join(summary_rows(cues)))
    print("(min / median / max over the clips of each material; one value: every clip has it)")
    for names in [(name,) for name in VISIBLE] + [VISIBLE]:
        accuracy, _ = cue_only_accuracy(cues, names)
        cues_named = " + ".join(names)
        print(f"cue-only classifier on {cues_named}: {accuracy:.1%} of {len(cues)} clips (leave one out)")


if __name__ == "__main__":
    main()

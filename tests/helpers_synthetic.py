"""Small recordings written by the real recorder from a made-up one-object scene: no world, no
models, so tests of folders and file names run in milliseconds.

    record_synthetic(folder / "paper-bayes-distinct-s0.mcap")            # a complete episode
    record_synthetic(path, seed=1, finished=False)                       # a writer killed mid-episode
"""

from __future__ import annotations

from pathlib import Path

from pipeline.record.writer import McapRecorder
from pipeline.types import EndReason, EpisodeMetadata, EpisodeOutcome, GroundTruth, Scene, SceneObject

SETTING = "paper-bayes-distinct"


def record_synthetic(path: Path, seed: int = 0, setting: str = SETTING, *, finished: bool = True) -> None:
    """Record `setting`'s episode of `seed` into `path`; `finished=False` stops after the scene, the
    file left as a killed writer leaves it (flushed, never closed)."""
    truth = GroundTruth("glass", 0.1, False, 1e4, 0.5, 1000.0)
    block = SceneObject("obj0", "red block", "red", "block", (0.4, 0.0, 0.02), truth)
    scene = Scene(seed, "pick up the glass block", "glass", "obj0", (block,), "<mujoco/>")
    metadata = EpisodeMetadata(
        f"{setting}-s{seed}", seed, setting, "paper", "bayes", "bayes", "distinct", scene.instruction
    )
    recorder = McapRecorder(path)
    recorder.on_scene(scene, metadata)
    if not finished:
        return
    recorder.on_end(EpisodeOutcome(True, True, 1, 0, {}, block.name, block.name, EndReason.PICKED))
    recorder.close()

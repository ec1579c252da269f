"""One wrist wrench per skill: the sample of its largest force, what a multimodal agent reads of it.

The Gymnasium environment's observation and the per-action rows of `matcha export --format hf`
both summarise a skill's wrench trajectory this way, so an agent trained on the one sees the same
number in the other.
"""

from __future__ import annotations

import numpy as np

WRENCH_FIELDS = ("force_x", "force_y", "force_z", "torque_x", "torque_y", "torque_z")  # N, N·m


def peak_wrench(samples: np.ndarray) -> np.ndarray | None:
    """The row of `samples` (T, 6: force xyz, torque xyz) whose force is largest; None when T = 0."""
    samples = np.asarray(samples, dtype=np.float64).reshape(-1, len(WRENCH_FIELDS))
    if samples.shape[0] == 0:
        return None
    force = np.linalg.norm(np.nan_to_num(samples[:, :3]), axis=1)
    return samples[int(np.argmax(force))].copy()

"""What the sound classifier says about one clip, without torch: perception and the protocols read
predictions, and importing them must not load the network's stack (the `matcha` CLI starts faster)."""

from __future__ import annotations

from dataclasses import dataclass

NO_CLEAR_IMPACT = "no clear impact"  # the classifier's answer for a clip below its silence gate


@dataclass(frozen=True)
class SoundPrediction:
    material: str | None  # None means "no clear impact"
    probabilities: dict[str, float]  # every class and NO_CLEAR_IMPACT

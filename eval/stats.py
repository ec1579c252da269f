"""The paper's baselines for success rates, and the sound accuracy they are computed from."""

from __future__ import annotations

from dataclasses import dataclass

CHANCE_SUCCESS = 1.0 / 3.0  # picking one of three objects at random


def sound_only_success(accuracy: float) -> float:
    """The paper's sound-only baseline 1/3·p + 2/3·p² for a sound classifier of accuracy p.

    The paper reports 89.18% at p = 93.33%.
    """
    if not 0.0 <= accuracy <= 1.0:
        raise ValueError(f"classifier accuracy must be a fraction in [0, 1], got {accuracy}")
    return accuracy / 3.0 + 2.0 * accuracy * accuracy / 3.0


@dataclass(frozen=True)
class SoundAccuracy:
    """The sound classifier's accuracy p on the test clips and its 95% interval, as fractions, with
    the counts it was measured on (`correct` of `clips`)."""

    p: float
    ci_low: float
    ci_high: float
    correct: int
    clips: int

    def __post_init__(self) -> None:
        if not 0.0 <= self.ci_low <= self.p <= self.ci_high <= 1.0:
            raise ValueError(
                f"sound accuracy needs 0 <= ci_low <= p <= ci_high <= 1, got "
                f"{self.ci_low}, {self.p}, {self.ci_high}"
            )
        if not 0 <= self.correct <= self.clips or abs(self.correct - self.p * self.clips) > 1e-6:
            raise ValueError(
                f"sound accuracy p = {self.p} is not {self.correct} correct of {self.clips} clips"
            )

    def sound_only(self) -> tuple[float, float, float]:
        """The sound-only baseline at p and at the interval's ends (it grows with p): (rate, low, high)."""
        return (sound_only_success(self.p), sound_only_success(self.ci_low), sound_only_success(self.ci_high))

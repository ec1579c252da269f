"""Statistics for success rates: Wilson score intervals and the paper's baselines."""

from __future__ import annotations

import math
from dataclasses import dataclass

Z_95 = 1.959963984540054  # two-sided 95% quantile of the standard normal
CHANCE_SUCCESS = 1.0 / 3.0  # picking one of three objects at random


def wilson_interval(successes: int, trials: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion; (nan, nan) when there are no trials."""
    if trials < 0 or successes < 0 or successes > trials:
        raise ValueError(f"wilson_interval needs 0 <= successes <= trials, got {successes}/{trials}")
    if trials == 0:
        return (math.nan, math.nan)
    p_hat = successes / trials
    z2 = z * z
    denominator = 1.0 + z2 / trials
    centre = (p_hat + z2 / (2 * trials)) / denominator
    half_width = z / denominator * math.sqrt(p_hat * (1 - p_hat) / trials + z2 / (4 * trials * trials))
    return (max(0.0, centre - half_width), min(1.0, centre + half_width))


def sound_only_success(accuracy: float) -> float:
    """The paper's sound-only baseline 1/3·p + 2/3·p² for a sound classifier of accuracy p.

    The paper reports 89.18% at p = 93.33%.
    """
    if not 0.0 <= accuracy <= 1.0:
        raise ValueError(f"classifier accuracy must be a fraction in [0, 1], got {accuracy}")
    return accuracy / 3.0 + 2.0 * accuracy * accuracy / 3.0


@dataclass(frozen=True)
class SoundAccuracy:
    """The sound classifier's cross-validated accuracy p and its 95% interval, as fractions."""

    p: float
    ci_low: float
    ci_high: float

    def __post_init__(self) -> None:
        if not 0.0 <= self.ci_low <= self.p <= self.ci_high <= 1.0:
            raise ValueError(
                f"sound accuracy needs 0 <= ci_low <= p <= ci_high <= 1, got "
                f"{self.ci_low}, {self.p}, {self.ci_high}"
            )

    def sound_only(self) -> tuple[float, float, float]:
        """The sound-only baseline at p and at the interval's ends (it grows with p): (rate, low, high)."""
        return (sound_only_success(self.p), sound_only_success(self.ci_low), sound_only_success(self.ci_high))

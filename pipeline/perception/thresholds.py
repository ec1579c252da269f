"""Fitting one-dimensional decision thresholds from calibration readings."""

from __future__ import annotations

import numpy as np


def best_split(values: np.ndarray, positive: np.ndarray, positive_below: bool, log: bool = False) -> float:
    """The threshold that best separates positive from negative readings (balanced accuracy).

    `positive_below` says on which side positives lie; `log` places the threshold at the geometric
    midpoint between neighbouring readings (for quantities spanning decades, like stiffness).
    Ties prefer the widest margin. Both classes must be present.
    """
    values = np.asarray(values, float)
    positive = np.asarray(positive, bool)
    if positive.all() or not positive.any():
        raise ValueError("best_split needs readings of both classes")
    scale = np.log(values) if log else values
    order = np.argsort(scale)
    sorted_scale, sorted_pos = scale[order], positive[order]
    candidates = (sorted_scale[:-1] + sorted_scale[1:]) / 2.0
    gaps = sorted_scale[1:] - sorted_scale[:-1]
    best, best_key = None, None
    n_pos, n_neg = positive.sum(), (~positive).sum()
    for cut, gap in zip(candidates, gaps, strict=True):
        below = sorted_scale < cut
        hit_pos = (below if positive_below else ~below) & sorted_pos
        hit_neg = (~below if positive_below else below) & ~sorted_pos
        key = (hit_pos.sum() / n_pos + hit_neg.sum() / n_neg, gap)
        if best_key is None or key > best_key:
            best, best_key = cut, key
    return float(np.exp(best) if log else best)

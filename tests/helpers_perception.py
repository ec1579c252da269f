"""Calibration values for perception tests: the weight bands a calibration fits on the default world."""

from __future__ import annotations

BANDS = [
    {"material": "fibre", "upper_g": 18.0},
    {"material": "plastic", "upper_g": 55.0},
    {"material": "ceramic", "upper_g": 122.0},
    {"material": "glass", "upper_g": 206.0},
    {"material": "metal", "upper_g": None},
]

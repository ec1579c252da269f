"""The environment's spaces: lines of text, the camera frame and the readings of the last action.

The observation is a `gymnasium.spaces.Dict`:

- `text` (`AnyText`): the turns said since the agent's last line, as the protocol writes them
  (after `reset`: the scene line; after `step`: the reply, and the closing question once the
  episode is over);
- `image` (`Box(0, 255, (H, W, 3), uint8)`): the scene camera now (`world.camera_height` ×
  `world.camera_width`);
- `audio` (`Box((N,), float32)`): the impact audio the last knock played (mono, normally in
  [-1, 1]), zero-padded to N samples: `audio.max_clip_seconds` (at least the paper protocol's
  one-second crop) at `audio.sample_rate`;
- `wrench` (`Box((6,), float32)`): the wrist wrench (force xyz in N, torque xyz in N·m) at the
  largest force of the last skill (`pipeline.perception.wrench`);
- `fingertip` (`Box((5,), float32)`): the last touch's readings: contact force (N), compression
  (mm), stiffness (N/m), temperature drop (°C), friction (0 where not measured);
- `weight` (`Box((1,), float32)`): the last weighing's mass in grams;
- `audio_present`, `wrench_present`, `fingertip_present`, `weight_present` (`Discrete(2)`): 1 when
  the last action produced that reading; 0, and zeros in its array, otherwise.

Box bounds are the float32 range: the readings are physical quantities without a fixed range.
"""

from __future__ import annotations

import dataclasses
import math
import string
from dataclasses import dataclass
from typing import Any

import numpy as np
from gymnasium import spaces

from pipeline.params import Params
from pipeline.perception.wrench import WRENCH_FIELDS, peak_wrench
from pipeline.protocols.paper import CROP_SECONDS
from pipeline.types import Feedback, SkillResult, TouchReadings, WeighReadings

ACTION_MAX_CHARACTERS = 4096  # one agent line (a 128-token answer is well under a thousand)
TEXT_MAX_CHARACTERS = 1 << 20  # what the environment says back (a rejection quotes the agent's line)
# what `sample()` draws from; `contains` admits every character, as an LLM writes any
SAMPLE_CHARACTERS = string.ascii_letters + string.digits + string.punctuation + " \n" + "éüß—…°中文🙂"
FINGERTIP_FIELDS = tuple(field.name for field in dataclasses.fields(TouchReadings))
READINGS = ("audio", "wrench", "fingertip", "weight")
_FLOAT_MAX = float(np.finfo(np.float32).max)


class AnyText(spaces.Text):
    """Every Unicode string of `min_length` to `max_length` characters.

    Gymnasium's `Text` admits only the characters of its charset; an agent's line (and the rejection
    that quotes it) may hold any character, so this space admits them all and samples from
    `SAMPLE_CHARACTERS`.
    """

    def __init__(self, max_length: int, *, min_length: int = 0, seed: int | None = None) -> None:
        super().__init__(max_length, min_length=min_length, charset=SAMPLE_CHARACTERS, seed=seed)

    def contains(self, x: Any) -> bool:
        return isinstance(x, str) and self.min_length <= len(x) <= self.max_length

    def __repr__(self) -> str:
        return f"AnyText({self.min_length}, {self.max_length})"


def _box(size: int) -> spaces.Box:
    return spaces.Box(-_FLOAT_MAX, _FLOAT_MAX, (size,), np.float32)


@dataclass(frozen=True)
class ObservationLayout:
    """The shapes of one environment's observations, from its parameters."""

    image_shape: tuple[int, int, int]
    audio_samples: int
    audio_rate: int

    @classmethod
    def of(cls, params: Params) -> ObservationLayout:
        seconds = max(params.audio.max_clip_seconds, CROP_SECONDS)
        return cls(
            image_shape=(params.world.camera_height, params.world.camera_width, 3),
            audio_samples=math.ceil(seconds * params.audio.sample_rate),
            audio_rate=params.audio.sample_rate,
        )

    @property
    def sizes(self) -> dict[str, int]:
        """The length of each reading's array."""
        return {
            "audio": self.audio_samples,
            "wrench": len(WRENCH_FIELDS),
            "fingertip": len(FINGERTIP_FIELDS),
            "weight": 1,
        }

    def space(self) -> spaces.Dict:
        """The observation space (the table of the module's docstring)."""
        entries: dict[str, spaces.Space[Any]] = {
            "text": AnyText(TEXT_MAX_CHARACTERS),
            "image": spaces.Box(0, 255, self.image_shape, np.uint8),
        }
        entries.update({name: _box(size) for name, size in self.sizes.items()})
        entries.update({f"{name}_present": spaces.Discrete(2) for name in READINGS})
        return spaces.Dict(entries)

    def observation(
        self, text: str, image: np.ndarray, result: SkillResult | None, feedback: Feedback | None
    ) -> dict[str, Any]:
        """The observation after an action that produced `result` and `feedback` (None: nothing ran);
        every array is new."""
        readings = {
            "audio": None if feedback is None or feedback.audio is None else np.ravel(feedback.audio),
            "wrench": None if result is None else peak_wrench(result.trajectory.wrist_wrench),
            "fingertip": _fields(result, TouchReadings, FINGERTIP_FIELDS),
            "weight": _fields(result, WeighReadings, ("mass_g",)),
        }
        observation: dict[str, Any] = {"text": text, "image": np.array(image, dtype=np.uint8, copy=True)}
        for name, size in self.sizes.items():
            array = np.zeros(size, dtype=np.float32)
            value = readings[name]
            if value is not None:
                array[: min(size, value.size)] = _finite(value[:size])
            observation[name] = array
            observation[f"{name}_present"] = int(value is not None)
        return observation


def _fields(result: SkillResult | None, kind: type, names: tuple[str, ...]) -> np.ndarray | None:
    """The readings `names` of `result` when it has readings of `kind`."""
    if result is None or not isinstance(result.readings, kind):
        return None
    return np.array([getattr(result.readings, name) for name in names], dtype=np.float64)


def _finite(values: np.ndarray) -> np.ndarray:
    """`values` as float32 with NaN (a reading not measured) as 0 and infinities at the float32 range."""
    return np.nan_to_num(np.asarray(values, dtype=np.float64), nan=0.0, posinf=_FLOAT_MAX, neginf=-_FLOAT_MAX)

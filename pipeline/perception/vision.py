"""Vision: from the scene camera's segmentation and RGB renders to unique object names and positions.

The segmentation render plays the part of an object detector (which pixels belong to which
object, and its shape class); the colour name comes from the RGB pixels; objects of the same colour
and shape are told apart by where they appear in the image ("on the left", "in the middle", "second
from the left", ... "on the right").
"""

from __future__ import annotations

import colorsys
from dataclasses import dataclass

import numpy as np

from pipeline.types import CameraView

# Hue (degrees) of every colour name the world uses; the nearest hue wins.
HUES: dict[str, float] = {
    "red": 0.0,
    "orange": 28.0,
    "yellow": 55.0,
    "green": 125.0,
    "blue": 228.0,
    "purple": 280.0,
}


@dataclass(frozen=True)
class Detection:
    """One object seen by the camera."""

    object_id: str
    colour: str
    shape: str
    pixels: int
    image_x: float  # centroid column (pixels from the left)
    position: tuple[float, float, float]  # world frame, from the depth render
    name: str = ""


def colour_name(rgb: np.ndarray) -> str:
    """Name of an RGB colour (0-255) by nearest hue; greys are named by lightness."""
    hue, lightness, saturation = colorsys.rgb_to_hls(*(np.asarray(rgb, float) / 255.0))
    if saturation < 0.2:
        return "white" if lightness > 0.8 else "black" if lightness < 0.2 else "grey"
    degrees = hue * 360.0
    return min(HUES, key=lambda name: min(abs(degrees - HUES[name]), 360.0 - abs(degrees - HUES[name])))


def detect(view: CameraView) -> list[Detection]:
    """The objects of a camera view with unique display names, in the view's object order."""
    rgb = view.frame.rgb
    detections = [
        Detection(
            object_id=seen.object_id,
            colour=colour_name(np.median(rgb[seen.mask], axis=0)),
            shape=seen.shape,
            pixels=int(seen.mask.sum()),
            image_x=float(np.nonzero(seen.mask)[1].mean()),
            position=(
                float(seen.points[:, 0].mean()),
                float(seen.points[:, 1].mean()),
                float(seen.points[:, 2].max()),
            ),
        )
        for seen in view.objects
    ]
    return name_detections(detections)


ORDINALS = ("first", "second", "third", "fourth", "fifth", "sixth")


def place_phrase(index: int, count: int) -> str:
    """Where the `index`-th of `count` look-alikes (left to right) stands: 'on the left', 'in the
    middle' (one of three), 'second from the left' / '... from the right' (four or more), 'on the right'."""
    if index == 0:
        return "on the left"
    if index == count - 1:
        return "on the right"
    if count == 3:
        return "in the middle"
    from_right = count - 1 - index
    if index <= from_right:
        return f"{ORDINALS[index]} from the left"
    return f"{ORDINALS[from_right]} from the right"


def name_detections(detections: list[Detection]) -> list[Detection]:
    """Unique display names: '<colour> <shape>', and a place in the image for look-alikes."""
    named = []
    for det in detections:
        same = sorted(
            (d for d in detections if (d.colour, d.shape) == (det.colour, det.shape)), key=lambda d: d.image_x
        )
        base = f"{det.colour} {det.shape}"
        index = next(i for i, d in enumerate(same) if d is det)
        name = base if len(same) == 1 else f"{base} {place_phrase(index, len(same))}"
        named.append(Detection(**{**det.__dict__, "name": name}))
    return named

"""ROS 2 message payloads of the episode record, serialised as CDR.

ROS 2 messages are serialised with a small CDR (XCDR1, little-endian) builder. The per-sample
streams of a skill (joint states, transforms, wrench, touch) have one layout for all samples, so
one message is built as a template and the samples' numbers are written into copies of it with
numpy; mcap-ros2-support's generic encoder works field by field in Python and would cost more
than the writing itself. Tests decode every payload with mcap-ros2-support's decoder.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from functools import lru_cache

import numpy as np

from pipeline.types import KnockRecording, SkillResult

_ENCAPSULATION = b"\x00\x01\x00\x00"  # CDR, little-endian


class CdrBuffer:
    """Appends CDR-encoded fields with the alignment rules of XCDR1.

    Methods that write a value return its byte offset in the message, so that a message built
    once can serve as a template for many samples (see `fill_template`).
    """

    def __init__(self) -> None:
        self._parts: list[bytes] = [_ENCAPSULATION]
        self._size = 0  # bytes after the encapsulation header (alignment origin)

    def _append(self, data: bytes) -> int:
        offset = self._size + len(_ENCAPSULATION)
        self._parts.append(data)
        self._size += len(data)
        return offset

    def _align(self, width: int) -> None:
        padding = -self._size % width
        if padding:
            self._append(b"\x00" * padding)

    def stamp(self, seconds: float) -> int:
        """builtin_interfaces/Time: int32 sec, uint32 nanosec."""
        nanoseconds = round(seconds * 1e9)
        self._align(4)
        return self._append(struct.pack("<iI", nanoseconds // 1_000_000_000, nanoseconds % 1_000_000_000))

    def header(self, seconds: float, frame_id: str) -> int:
        offset = self.stamp(seconds)
        self.string(frame_id)
        return offset

    def uint32(self, value: int) -> None:
        self._align(4)
        self._append(struct.pack("<I", value))

    def int8(self, value: int) -> None:
        self._append(struct.pack("<b", value))

    def float64(self, value: float) -> int:
        self._align(8)
        return self._append(struct.pack("<d", value))

    def string(self, text: str) -> None:
        data = text.encode() + b"\x00"
        self.uint32(len(data))
        self._append(data)

    def strings(self, texts: Sequence[str]) -> None:
        self.uint32(len(texts))
        for text in texts:
            self.string(text)

    def float64s(self, values: np.ndarray | Sequence[float]) -> int:
        """A float64[] sequence; returns the offset of its first element."""
        array = np.ascontiguousarray(values, dtype="<f8").ravel()
        self.uint32(array.size)
        if array.size:
            self._align(8)
        return self._append(array.tobytes())

    def doubles(self, values: np.ndarray | Sequence[float]) -> int:
        """Consecutive float64 fields (e.g. a Vector3); returns the offset of the first."""
        self._align(8)
        return self._append(np.ascontiguousarray(values, dtype="<f8").tobytes())

    def data(self) -> bytes:
        return b"".join(self._parts)


def _stamps(times: np.ndarray) -> np.ndarray:
    """(T,) simulation seconds → (T, 8) bytes of builtin_interfaces/Time."""
    seconds, nanoseconds = np.divmod(
        np.round(np.asarray(times, dtype=np.float64) * 1e9).astype(np.int64), 10**9
    )
    stamps = np.empty((seconds.size, 2), dtype="<u4")  # sec (int32, never negative here), nanosec
    stamps[:, 0] = seconds
    stamps[:, 1] = nanoseconds
    return stamps.view(np.uint8)


def fill_template(template: bytes, count: int, fields: Sequence[tuple[int, np.ndarray]]) -> np.ndarray:
    """`count` messages sharing the layout of `template`, with per-message bytes at the offsets:
    one message per row of the (count, len(template)) uint8 array returned.

    Valid for messages whose variable parts have a fixed size (numbers, not strings or
    variable-length sequences), which holds for one skill's samples: names stay fixed. A field
    given as a (count, width) uint8 array may be a strided view (it is not copied first).
    """
    rows = np.empty((count, len(template)), dtype=np.uint8)
    rows[:] = np.frombuffer(template, dtype=np.uint8)
    for offset, values in fields:
        raw = values if values.dtype == np.uint8 else np.ascontiguousarray(values).view(np.uint8)
        raw = raw.reshape(count, -1)
        rows[:, offset : offset + raw.shape[1]] = raw
    return rows


def _float64_rows(values: np.ndarray, count: int) -> np.ndarray:
    return np.ascontiguousarray(np.asarray(values, dtype="<f8").reshape(count, -1))


def joint_states(
    times: np.ndarray, names: Sequence[str], position: np.ndarray, velocity: np.ndarray, effort: np.ndarray
) -> np.ndarray:
    """sensor_msgs/msg/JointState per sample."""
    count = len(times)
    buffer = CdrBuffer()
    stamp = buffer.header(0.0, "")
    buffer.strings(names)
    offsets = [buffer.float64s(np.zeros(len(names))) for _ in range(3)]
    arrays = [position, velocity, effort]
    fields = [(stamp, _stamps(times))] + [
        (o, _float64_rows(a, count)) for o, a in zip(offsets, arrays, strict=True)
    ]
    return fill_template(buffer.data(), count, fields)


def tf_messages(times: np.ndarray, edges: Sequence[tuple[str, str]], poses: np.ndarray) -> np.ndarray:
    """tf2_msgs/msg/TFMessage per sample; poses (T, E, 7) xyz + wxyz of each child in its parent."""
    count = len(times)
    poses = np.asarray(poses, dtype="<f8").reshape(count, len(edges), 7)
    template, stamps, transforms = _tf_template(tuple(edges))
    stamp_bytes = _stamps(times)
    ros_order = np.ascontiguousarray(poses[:, :, [0, 1, 2, 4, 5, 6, 3]])  # ROS quaternion order x, y, z, w
    transform_bytes = ros_order.view(np.uint8).reshape(count, len(edges), 56)
    fields = [(offset, stamp_bytes) for offset in stamps]
    fields += [(offset, transform_bytes[:, k]) for k, offset in enumerate(transforms)]
    return fill_template(template, count, fields)


@lru_cache(maxsize=16)
def _tf_template(edges: tuple[tuple[str, str], ...]) -> tuple[bytes, list[int], list[int]]:
    """A TFMessage of `edges` with the offsets of each transform's stamp and its seven float64s
    (translation xyz, rotation xyzw: adjacent); every skill of an episode has the same edges."""
    buffer = CdrBuffer()
    buffer.uint32(len(edges))
    stamps, transforms = [], []
    for parent, child in edges:
        stamps.append(buffer.header(0.0, parent))
        buffer.string(child)
        transforms.append(buffer.doubles(np.zeros(7)))
    return buffer.data(), stamps, transforms


def wrenches(times: np.ndarray, wrench: np.ndarray) -> np.ndarray:
    """geometry_msgs/msg/WrenchStamped per sample; wrench (T, 6) force xyz, torque xyz (world frame)."""
    count = len(times)
    buffer = CdrBuffer()
    stamp = buffer.header(0.0, "world")
    force = buffer.doubles(np.zeros(3))
    torque = buffer.doubles(np.zeros(3))
    rows = _float64_rows(wrench, count)
    fields = [(stamp, _stamps(times)), (force, rows[:, :3].copy()), (torque, rows[:, 3:6].copy())]
    return fill_template(buffer.data(), count, fields)


def touches(times: np.ndarray, values: np.ndarray) -> np.ndarray:
    """matcha_msgs/msg/Touch per sample; values (T, K) fingertip touch sensor readings."""
    count = len(times)
    rows = _float64_rows(values, count)
    buffer = CdrBuffer()
    stamp = buffer.header(0.0, "")
    buffer.strings([f"touch{k}" for k in range(rows.shape[1])])
    offset = buffer.float64s(np.zeros(rows.shape[1]))
    return fill_template(buffer.data(), count, [(stamp, _stamps(times)), (offset, rows)])


def string_message(text: str) -> bytes:
    """std_msgs/msg/String."""
    buffer = CdrBuffer()
    buffer.string(text)
    return buffer.data()


def weight_message(t: float, object_id: str, mass_g: float) -> bytes:
    """matcha_msgs/msg/Weight."""
    buffer = CdrBuffer()
    buffer.header(t, "world")
    buffer.string(object_id)
    buffer.float64(mass_g)
    return buffer.data()


def knock_recording_message(t: float, recording: KnockRecording) -> bytes:
    """matcha_msgs/msg/KnockRecording: the file a knock played, its sha256 and the crop's start."""
    buffer = CdrBuffer()
    buffer.header(t, "")
    for text in (recording.object_id, recording.clip_id, recording.source, recording.path, recording.sha256):
        buffer.string(text)
    buffer.float64(recording.crop_start_s)
    buffer.float64(recording.gain)
    return buffer.data()


def skill_readings_message(result: SkillResult) -> bytes:
    """matcha_msgs/msg/SkillReadings: one skill's raw readings, sorted by name."""
    buffer = CdrBuffer()
    buffer.header(result.t_end, "")
    buffer.string(result.skill)
    buffer.string(result.object_id)
    buffer.int8(int(result.motion_ok))
    buffer.string(result.failure or "")
    buffer.int8(-1 if result.in_container is None else int(result.in_container))
    buffer.float64(result.t_start)
    buffer.float64(result.t_end)
    readings = result.readings.as_dict() if result.readings is not None else {}
    names = sorted(readings)
    buffer.strings(names)
    buffer.float64s([readings[name] for name in names])
    return buffer.data()

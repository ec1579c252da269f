"""McapRecorder: one MCAP file per episode, written as the episode runs (DESIGN.md §3).

Log time is simulation time in nanoseconds from the scene's reset. The writer flushes a chunk
after the scene, before and after every skill, at the end, and after a chat turn or LLM call when
0.2 s of wall time passed since the last flush, so a process killed mid-episode leaves a file that
reads up to its last flush (mcap's stream reader reads such a file; so does Rerun), and chat/LLM
messages never share a chunk with the bulk sensor data. An exception
inside `with McapRecorder(...)` closes the file with an incomplete outcome carrying the error.
"""

from __future__ import annotations

import hashlib
import json
import re
import time
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType
from typing import IO, Any

import numpy as np
from mcap.writer import CompressionType, Writer

from pipeline.poses import IDENTITY_POSE, relative_pose
from pipeline.record import encoding as cdr
from pipeline.record import schemas as s
from pipeline.record.encoding import log_message, raw_audio, raw_image, spectrogram_image
from pipeline.types import (
    EpisodeOutcome,
    Feedback,
    KnockReadings,
    LLMCall,
    RobotDescription,
    Scene,
    SkillResult,
    Trajectory,
    Turn,
    WeighReadings,
)

RECORDER_VERSION = "1"
DEFAULT_CHUNK_SIZE = 512 * 1024
# chat turns and LLM calls are flushed when this much wall time passed since the last flush (a
# slow LLM call always is); skills, the scene and the outcome are flushed at once
DEFAULT_FLUSH_INTERVAL_S = 0.2
_SECRET_KEY = re.compile(r"api[_-]?key|authorization|secret|password|bearer|access[_-]?token", re.IGNORECASE)


def sim_ns(seconds: float) -> int:
    """Simulation seconds → MCAP log time (integer nanoseconds)."""
    return round(seconds * 1e9)


def to_text(value: Any) -> str:
    """A metadata value as text: strings unchanged, everything else as JSON."""
    if isinstance(value, str):
        return value
    return json.dumps(value, sort_keys=True, default=_json_default)


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot record a value of type {type(value).__name__} as JSON")


def without_secrets(value: Any) -> Any:
    """`value` with every mapping entry whose key names a credential removed (recursively)."""
    if isinstance(value, dict):
        return {k: without_secrets(v) for k, v in value.items() if not _SECRET_KEY.search(str(k))}
    if isinstance(value, list | tuple):
        return [without_secrets(v) for v in value]
    return value


def flatten(mapping: dict[str, Any], prefix: str = "") -> dict[str, str]:
    """Nested parameters → {'section.key': text}; lists and scalars as JSON text."""
    flat: dict[str, str] = {}
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = to_text(value)
    return flat


class McapRecorder:
    """Records one episode into an MCAP file; implements pipeline.types.EpisodeObserver.

    The scene's robot description (`Scene.robot`, made by the world) gives the URDF on
    /robot_description and the rest poses; without one the objects are still placed on /tf, but
    no robot is drawn.
    """

    def __init__(
        self,
        path: Path | str,
        *,
        chunk_size: int = DEFAULT_CHUNK_SIZE,
        compression: CompressionType = CompressionType.ZSTD,
        flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
    ) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._stream: IO[bytes] = self.path.open("wb")
        self._writer = Writer(self._stream, chunk_size=chunk_size, compression=compression)
        self._writer.start(profile="ros2", library=f"matcha-pipeline recorder/{RECORDER_VERSION}")
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._description: RobotDescription | None = None
        self._scene: Scene | None = None
        self._llm_totals = {"llm_calls": 0, "prompt_tokens": 0, "completion_tokens": 0, "llm_latency_s": 0.0}
        self._outcome_written = False
        self._closed = False
        self._wall_start = time.perf_counter()
        self._flush_interval_s = flush_interval_s
        self._last_flush = self._wall_start
        self._chat_pending = False

    # ---- channels -------------------------------------------------------------------------
    def _channel(
        self, topic: str, schema_name: str, schema_encoding: str, schema_data: bytes, encoding: str
    ) -> int:
        channel = self._channels.get(topic)
        if channel is None:
            schema = self._schemas.get(schema_name)
            if schema is None:
                schema = self._writer.register_schema(schema_name, schema_encoding, schema_data)
                self._schemas[schema_name] = schema
            channel = self._writer.register_channel(topic, encoding, schema)
            self._channels[topic] = channel
        return channel

    def _write_protobuf(self, topic: str, message: Any, t: float) -> None:
        descriptor = message.DESCRIPTOR
        channel = self._channel(
            topic, descriptor.full_name, "protobuf", s.protobuf_schema_data(descriptor), "protobuf"
        )
        stamp = sim_ns(t)
        self._writer.add_message(channel, stamp, message.SerializeToString(), stamp)

    def _write_ros2(self, topic: str, schema_name: str, payload: bytes, t: float) -> None:
        self._write_ros2_batch(topic, schema_name, [payload], np.array([t]))

    def _write_ros2_batch(
        self, topic: str, schema_name: str, payloads: Sequence[bytes | memoryview], times: np.ndarray
    ) -> None:
        channel = self._channel(topic, schema_name, "ros2msg", s.ROS2_SCHEMAS[schema_name].encode(), "cdr")
        add = self._writer.add_message
        for payload, stamp in zip(
            payloads, np.round(np.asarray(times) * 1e9).astype(np.int64).tolist(), strict=True
        ):
            add(channel, stamp, payload, stamp)

    def _write_json(
        self, topic: str, schema_name: str, json_schema: str, payload: dict[str, Any], t: float
    ) -> None:
        channel = self._channel(topic, schema_name, "jsonschema", json_schema.encode(), "json")
        stamp = sim_ns(t)
        data = json.dumps(payload, default=_json_default).encode()
        self._writer.add_message(channel, stamp, data, stamp)

    def _flush(self) -> None:
        self._writer.flush()
        self._last_flush = time.perf_counter()
        self._chat_pending = False

    def _flush_if_due(self) -> None:
        """After a chat turn or LLM call: flush when due, else leave it pending (see on_skill)."""
        self._chat_pending = True
        if time.perf_counter() - self._last_flush >= self._flush_interval_s:
            self._flush()

    def _flush_pending_chat(self) -> None:
        """Close the chunk of pending chat/LLM messages, so they never share one with bulk data
        (the index then decompresses only the small chat chunks)."""
        if self._chat_pending:
            self._flush()

    # ---- EpisodeObserver ---------------------------------------------------------------------
    def on_scene(self, scene: Scene, metadata: dict[str, Any]) -> None:
        """Metadata, attachments, the URDF and the initial transforms of the scene."""
        self._scene = scene
        metadata = without_secrets(dict(metadata))
        prompt = metadata.pop("prompt", None) or metadata.pop("prompt_text", None)
        params = metadata.pop("params", None) or metadata.pop("parameters", None) or {}
        if prompt and "prompt_hash" not in metadata:
            metadata["prompt_hash"] = hashlib.sha256(str(prompt).encode()).hexdigest()
        episode = {key: to_text(value) for key, value in metadata.items() if value is not None}
        episode.setdefault("seed", str(scene.seed))
        episode.setdefault("instruction", scene.instruction)
        episode["recorder_version"] = RECORDER_VERSION
        self._writer.add_metadata(s.META_EPISODE, episode)
        self._writer.add_metadata(s.META_PARAMETERS, flatten(params))
        self._writer.add_metadata(s.META_SCENE, scene_metadata(scene))
        self._writer.add_metadata(s.META_GROUND_TRUTH, ground_truth_metadata(scene))
        self._writer.add_attachment(0, 0, s.ATTACHMENT_MJCF, "application/xml", scene.mjcf.encode())
        if prompt:
            self._writer.add_attachment(0, 0, s.ATTACHMENT_PROMPT, "text/plain", to_text(prompt).encode())
        if scene.robot is not None:
            self._description = scene.robot
            urdf = cdr.string_message(self._description.urdf)
            self._write_ros2(s.TOPIC_ROBOT_DESCRIPTION, "std_msgs/msg/String", urdf, 0.0)
            self._write_rest_transforms(self._description)
        else:
            edges = [(s.WORLD_FRAME, obj.object_id) for obj in scene.objects]
            poses = np.array([[*obj.position, 1.0, 0.0, 0.0, 0.0] for obj in scene.objects])
            self._write_transforms(s.TOPIC_TF, edges, np.zeros(1), poses[None])
        self._flush()

    def _write_transforms(
        self, topic: str, edges: list[tuple[str, str]], times: np.ndarray, poses: np.ndarray
    ) -> None:
        """TFMessages of `edges` (parent, child) with poses (T, E, 7) of each child in its parent."""
        self._write_ros2_batch(topic, "tf2_msgs/msg/TFMessage", cdr.tf_messages(times, edges, poses), times)

    def _write_rest_transforms(self, description: RobotDescription) -> None:
        """Static links on /tf_static; every movable link's rest pose on /tf at t = 0."""
        groups: dict[str, list[str]] = {s.TOPIC_TF_STATIC: [], s.TOPIC_TF: []}
        for link in description.parents:
            groups[s.TOPIC_TF if link in description.moving else s.TOPIC_TF_STATIC].append(link)
        for topic, links in groups.items():
            if links:
                edges = [(description.parents[link], link) for link in links]
                poses = description.relative_rest_poses(links)
                self._write_transforms(topic, edges, np.zeros(1), poses[None])

    def on_turn(self, turn: Turn) -> None:
        """One chat line on /chat (speaker in `name`, round in `line`)."""
        self._write_protobuf(s.TOPIC_CHAT, log_message(turn), turn.sim_time)
        self._flush_if_due()

    def on_llm_call(self, call: LLMCall) -> None:
        """The full request and response on /llm (credentials never recorded)."""
        payload = {
            "backend": call.backend,
            "model": call.model,
            "prompt": call.prompt,
            "parameters": without_secrets(call.parameters),
            "response": call.response,
            "latency_s": call.latency_s,
            "prompt_tokens": call.prompt_tokens,
            "completion_tokens": call.completion_tokens,
            "cached": call.cached,
            "sim_time": call.sim_time,
        }
        self._write_json(s.TOPIC_LLM, s.LLM_SCHEMA_NAME, s.LLM_JSON_SCHEMA, payload, call.sim_time)
        self._llm_totals["llm_calls"] += 1
        self._llm_totals["prompt_tokens"] += call.prompt_tokens or 0
        self._llm_totals["completion_tokens"] += call.completion_tokens or 0
        self._llm_totals["llm_latency_s"] += call.latency_s
        self._flush_if_due()

    def on_skill(self, result: SkillResult, feedback: Feedback) -> None:
        """Joint states, transforms, sensors, camera frames, audio and readings of one skill."""
        self._flush_pending_chat()
        trajectory = result.trajectory
        times = np.asarray(trajectory.time, dtype=np.float64)
        if times.size:
            states = cdr.joint_states(
                times, trajectory.joint_names, trajectory.qpos, trajectory.qvel, trajectory.effort
            )
            self._write_ros2_batch(s.TOPIC_JOINT_STATES, "sensor_msgs/msg/JointState", states, times)
            wrenches = cdr.wrenches(times, trajectory.wrist_wrench)
            self._write_ros2_batch(s.TOPIC_WRENCH, "geometry_msgs/msg/WrenchStamped", wrenches, times)
            if np.size(trajectory.fingertip_touch):
                touches = cdr.touches(times, trajectory.fingertip_touch)
                self._write_ros2_batch(s.TOPIC_TOUCH, "matcha_msgs/msg/Touch", touches, times)
            if trajectory.body_names:
                edges, poses = self._body_transforms(trajectory)
                self._write_transforms(s.TOPIC_TF, edges, times, poses)
        for frame in result.frames:
            self._write_protobuf(s.TOPIC_CAMERA_PREFIX + frame.camera, raw_image(frame), frame.time)
        readings = cdr.skill_readings_message(result)
        self._write_ros2(
            s.TOPIC_READINGS_PREFIX + result.skill, "matcha_msgs/msg/SkillReadings", readings, result.t_end
        )
        mass = _mass_grams(result)
        if mass is not None:
            weight = cdr.weight_message(result.t_end, result.object_id, mass)
            self._write_ros2(s.TOPIC_WEIGHT, "matcha_msgs/msg/Weight", weight, result.t_end)
        if feedback.audio is not None and feedback.audio_rate:
            t_audio = (
                result.readings.impact_time if isinstance(result.readings, KnockReadings) else result.t_start
            )
            audio, rate = feedback.audio, feedback.audio_rate
            self._write_protobuf(s.TOPIC_AUDIO, raw_audio(audio, rate, t_audio), t_audio)
            self._write_protobuf(s.TOPIC_SPECTROGRAM, spectrogram_image(audio, rate, t_audio), t_audio)
        self._flush()

    def _body_transforms(self, trajectory: Trajectory) -> tuple[list[tuple[str, str]], np.ndarray]:
        """(parent, child) edges of the sampled bodies and the child-in-parent poses (T, B, 7).

        A parent that is not sampled is taken at its rest pose (static links, the world).
        """
        poses = np.asarray(trajectory.body_poses, dtype=np.float64)
        index = {name: k for k, name in enumerate(trajectory.body_names)}
        parents = self._description.parents if self._description else {}
        rest = self._description.rest_poses if self._description else {}
        edges = [(parents.get(name, s.WORLD_FRAME), name) for name in trajectory.body_names]
        relative = poses.copy()  # children of the world frame keep their world poses
        nested = [k for k, (parent, _) in enumerate(edges) if parent != s.WORLD_FRAME]
        if nested:
            parent_poses = np.empty((poses.shape[0], len(nested), 7))
            for column, k in enumerate(nested):
                parent = edges[k][0]
                parent_poses[:, column] = (
                    poses[:, index[parent]] if parent in index else rest.get(parent, IDENTITY_POSE)
                )
            relative[:, nested] = relative_pose(parent_poses, poses[:, nested])
        return edges, relative

    def on_end(self, outcome: EpisodeOutcome) -> None:
        """The outcome metadata record (with LLM totals); the file stays open until close()."""
        self._flush_pending_chat()
        record = {
            "success": outcome.success,
            "complete": outcome.complete,
            "rounds": outcome.rounds,
            "invalid_commands": outcome.invalid_commands,
            "actions": outcome.actions,
            "target": outcome.target,
            "picked": outcome.picked,
            "end_reason": outcome.end_reason,
            "explanation": outcome.explanation,
            "error": outcome.error,
            "sim_duration_s": outcome.sim_duration_s,
            "wall_duration_s": outcome.wall_duration_s or time.perf_counter() - self._wall_start,
            **self._llm_totals,
        }
        fields = {key: to_text(value) for key, value in record.items() if value is not None}
        self._writer.add_metadata(s.META_OUTCOME, fields)
        self._outcome_written = True
        self._flush()

    # ---- lifetime --------------------------------------------------------------------------
    def close(self) -> None:
        """Write the summary section and close the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
        finally:
            self._stream.close()

    def __enter__(self) -> McapRecorder:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, traceback: TracebackType | None
    ) -> None:
        try:
            if exc is not None and not self._outcome_written:
                self.on_end(self._incomplete_outcome(f"{type(exc).__name__}: {exc}"))
        finally:
            self.close()

    def _incomplete_outcome(self, error: str) -> EpisodeOutcome:
        scene = self._scene
        target = scene.by_id(scene.target_id).name if scene else ""
        return EpisodeOutcome.incomplete(error, target=target, actions={})


def _mass_grams(result: SkillResult) -> float | None:
    return result.readings.mass_g if isinstance(result.readings, WeighReadings) else None


def scene_metadata(scene: Scene) -> dict[str, str]:
    """The 'scene' metadata record: what the agent is shown, plus the target."""
    target = scene.by_id(scene.target_id)
    objects = [
        {
            "object_id": o.object_id,
            "name": o.name,
            "colour": o.colour,
            "shape": o.shape,
            "position": list(o.position),
        }
        for o in scene.objects
    ]
    return {
        "seed": str(scene.seed),
        "instruction": scene.instruction,
        "target_id": scene.target_id,
        "target": target.name,
        "target_material": scene.target_material,
        "names": to_text(scene.names),
        "objects": to_text(objects),
    }


def ground_truth_metadata(scene: Scene) -> dict[str, str]:
    """The 'ground_truth' metadata record: hidden physical truth per object, in scene order."""
    record = {
        "materials": to_text([o.truth.material for o in scene.objects]),
        "masses_kg": to_text([o.truth.mass_kg for o in scene.objects]),
    }
    for obj in scene.objects:
        record[obj.object_id] = to_text(vars(obj.truth))
    return record

"""McapRecorder: one MCAP file per episode, written as the episode runs.

Clocks. A message's MCAP log time (and publish time) is the episode's wall-clock start plus its
simulation time: `start_time_ns` (ns since 1970, taken when the recorder opens, just before the
scene's reset at simulation time 0) is stored in the `episode` metadata record, and log times
are spaced exactly as simulation time. So a plain MCAP viewer (`rerun episode.mcap`, Foxglove)
shows the date the episode was recorded, while the stamps inside the payloads (ROS headers,
foxglove timestamps) and the float fields (`t_start`, `sim_time`) are simulation time, as ROS
does under simulated time (Rerun puts ROS header stamps on its `ros2_duration` timeline).
pipeline.record.reader subtracts the start again: the reader, `matcha show`, `matcha index` and
`matcha browse` (its `sim_time` timeline) all show simulation time.

Flushing. The writer flushes a chunk after the scene, before and after every skill, at the end,
and after a chat turn or LLM call when 0.2 s of wall time passed since the last flush, so a
process killed mid-episode leaves a file that reads up to its last flush (mcap's stream reader
reads such a file; so does Rerun), and chat/LLM messages never share a chunk with the bulk
sensor data. An exception inside `with McapRecorder(...)` closes the file with an incomplete
outcome carrying the error.

Checksums. Besides each chunk's CRC, the file's DataEnd record carries the CRC of everything
before it (metadata and attachments included) and the footer the summary's: a reader checks a
finished file in one pass without decompressing it (pipeline.record.checksums).
"""

from __future__ import annotations

import time
from pathlib import Path
from types import TracebackType
from typing import IO

import numpy as np
from mcap.writer import CompressionType, Writer

from pipeline.record import cdr, foxglove, metadata
from pipeline.record import topics as t
from pipeline.record.schemas import schema_record
from pipeline.record.transforms import Transforms, scene_transforms, trajectory_transforms
from pipeline.types import (
    CameraFrame,
    EpisodeMetadata,
    EpisodeOutcome,
    Feedback,
    KnockReadings,
    LLMCall,
    Scene,
    SkillResult,
    Turn,
    WeighReadings,
)

RECORDER_VERSION = "2"  # 2: log times on the wall clock from `start_time_ns`
DEFAULT_CHUNK_SIZE = 512 * 1024
# chat turns and LLM calls are flushed when this much wall time passed since the last flush (a
# slow LLM call always is); skills, the scene and the outcome are flushed at once
DEFAULT_FLUSH_INTERVAL_S = 0.2


class McapRecorder:
    """Records one episode into an MCAP file; implements pipeline.types.EpisodeObserver.

    The scene's robot description (`Scene.robot`, made by the world) gives the URDF on
    /robot_description and the transform tree; without one the objects are still placed on
    /tf, but no robot is drawn. The scene's camera frame (`Scene.frame`) opens the camera topic.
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
        # the data section's CRC lets a reader check every byte of the file in one pass
        self._writer = Writer(
            self._stream, chunk_size=chunk_size, compression=compression, enable_data_crcs=True
        )
        self._writer.start(profile="ros2", library=f"matcha-pipeline recorder/{RECORDER_VERSION}")
        self.start_time_ns = time.time_ns()
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._scene: Scene | None = None
        self._llm_totals = {"llm_calls": 0, "prompt_tokens": 0, "completion_tokens": 0, "llm_latency_s": 0.0}
        self._outcome_written = False
        self._closed = False
        self._wall_start = time.perf_counter()
        self._flush_interval_s = flush_interval_s
        self._last_flush = self._wall_start
        self._chat_pending = False

    # ---- messages ----------------------------------------------------------------------------
    def _channel(self, topic: t.Topic) -> int:
        channel = self._channels.get(topic.name)
        if channel is None:
            schema = self._schemas.get(topic.schema)
            if schema is None:
                schema = self._writer.register_schema(topic.schema, *schema_record(topic))
                self._schemas[topic.schema] = schema
            channel = self._writer.register_channel(topic.name, topic.encoding, schema)
            self._channels[topic.name] = channel
        return channel

    def _log_time(self, sim_time: float) -> int:
        return self.start_time_ns + round(sim_time * 1e9)

    def _write(self, topic: t.Topic, payload: bytes, sim_time: float) -> None:
        stamp = self._log_time(sim_time)
        self._writer.add_message(self._channel(topic), stamp, payload, stamp)

    def _write_batch(self, topic: t.Topic, messages: np.ndarray, times: np.ndarray) -> None:
        """One message per row of `messages` (uint8), at the simulation times `times`.

        Each payload is sliced as it is written, so no per-message object outlives its write
        (they would only feed the garbage collector's full collections).
        """
        channel, add = self._channel(topic), self._writer.add_message
        size = messages.shape[1]
        data = messages.tobytes()
        stamps = self.start_time_ns + np.round(np.asarray(times) * 1e9).astype(np.int64)
        for start, stamp in zip(range(0, len(data), size), stamps.tolist(), strict=True):
            add(channel, stamp, data[start : start + size], stamp)

    def _write_transforms(self, transforms: Transforms, times: np.ndarray) -> None:
        """TFMessages of `transforms` at `times`; a topic without edges gets nothing."""
        if transforms.edges:
            messages = cdr.tf_messages(times, transforms.edges, transforms.poses)
            self._write_batch(transforms.topic, messages, times)

    def _write_frame(self, frame: CameraFrame) -> None:
        self._write(t.camera_topic(frame.camera), foxglove.raw_image(frame).SerializeToString(), frame.time)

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
    def on_scene(self, scene: Scene, episode: EpisodeMetadata) -> None:
        """Metadata, attachments, the URDF, the transforms and the camera frame at t = 0.

        The episode's `prompt` becomes an attachment, its `params` the parameters record, the rest
        the episode record (credentials are never recorded).
        """
        self._scene = scene
        self._writer.add_metadata(t.META_EPISODE, metadata.episode_record(episode, self.start_time_ns))
        self._writer.add_metadata(t.META_PARAMETERS, metadata.parameters_record(episode.params))
        self._writer.add_metadata(t.META_SCENE, metadata.scene_record(scene))
        self._writer.add_metadata(t.META_GROUND_TRUTH, metadata.ground_truth_record(scene))
        self._writer.add_attachment(0, 0, t.ATTACHMENT_MJCF, "application/xml", scene.mjcf.encode())
        if episode.prompt:
            self._writer.add_attachment(0, 0, t.ATTACHMENT_PROMPT, "text/plain", episode.prompt.encode())
        if scene.robot is not None:
            self._write(t.ROBOT_DESCRIPTION, cdr.string_message(scene.robot.urdf), 0.0)
        for transforms in scene_transforms(scene):
            self._write_transforms(transforms, np.zeros(1))
        if scene.frame is not None:
            self._write_frame(scene.frame)
        self._flush()

    def on_turn(self, turn: Turn) -> None:
        """One chat line on /chat (speaker in `name`, round in `line`)."""
        self._write(t.CHAT, foxglove.log_message(turn).SerializeToString(), turn.sim_time)
        self._flush_if_due()

    def on_llm_call(self, call: LLMCall) -> None:
        """The full request and response on /llm (credentials never recorded)."""
        payload = {
            "backend": call.backend,
            "model": call.model,
            "prompt": call.prompt,
            "parameters": metadata.without_secrets(call.parameters),
            "response": call.response,
            "latency_s": call.latency_s,
            "prompt_tokens": call.prompt_tokens,
            "completion_tokens": call.completion_tokens,
            "cached": call.cached,
            "sim_time": call.sim_time,
        }
        self._write(t.LLM, metadata.to_text(payload).encode(), call.sim_time)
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
            self._write_batch(t.JOINT_STATES, states, times)
            self._write_batch(t.WRENCH, cdr.wrenches(times, trajectory.wrist_wrench), times)
            if np.size(trajectory.fingertip_touch):
                self._write_batch(t.TOUCH, cdr.touches(times, trajectory.fingertip_touch), times)
            if trajectory.body_names:
                robot = self._scene.robot if self._scene else None
                self._write_transforms(trajectory_transforms(robot, trajectory), times)
        for frame in result.frames:
            self._write_frame(frame)
        self._write(t.readings_topic(result.skill), cdr.skill_readings_message(result), result.t_end)
        if isinstance(result.readings, WeighReadings):
            weight = cdr.weight_message(result.t_end, result.object_id, result.readings.mass_g)
            self._write(t.WEIGHT, weight, result.t_end)
        if feedback.audio is not None and feedback.audio_rate:
            # the clip starts at the impact: the first contact of the knock, else the skill's start
            t_audio = (
                result.readings.impact_time if isinstance(result.readings, KnockReadings) else result.t_start
            )
            audio, rate = feedback.audio, feedback.audio_rate
            self._write(t.AUDIO, foxglove.raw_audio(audio, rate, t_audio).SerializeToString(), t_audio)
            spectrogram = foxglove.spectrogram_image(audio, t_audio)
            self._write(t.SPECTROGRAM, spectrogram.SerializeToString(), t_audio)
            if feedback.recording is not None:
                self._write(t.RECORDING, cdr.knock_recording_message(t_audio, feedback.recording), t_audio)
        self._flush()

    def on_end(self, outcome: EpisodeOutcome) -> None:
        """The outcome metadata record (with LLM totals); the file stays open until close()."""
        self._flush_pending_chat()
        self._writer.add_metadata(t.META_OUTCOME, metadata.outcome_record(outcome, self._llm_totals))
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
        return EpisodeOutcome.incomplete(
            error,
            target=scene.by_id(scene.target_id).name if scene else "",
            actions={},
            wall_duration_s=time.perf_counter() - self._wall_start,
        )

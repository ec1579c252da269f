"""Episode MCAP files → one Rerun recording with a blueprint (`matcha browse`).

Rerun's own MCAP loader converts what it understands natively (chat → TextLog, joint states →
Scalars, camera and spectrogram → Image, /tf + URDF → the moving scene) on its
`message_log_time` timeline, the recording's wall clock. On top of that this module adds a
`sim_time` timeline to every chunk (log time minus the episode's `start_time_ns`), plots the
sensor streams Rerun keeps only as structs (wrist wrench, fingertip touch, weight, skill
readings), draws the impact audio as a waveform, and places each episode under its own entity
prefix (with its own transform frames) so that several episodes sit side by side.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import rerun as rr
import rerun.blueprint as rrb
import rerun.chunk as rc
from rerun.blueprint.archetypes import SpatialInformation

from pipeline.record import topics
from pipeline.record.foxglove import audio_samples
from pipeline.record.reader import read_episode
from pipeline.types import WORLD_FRAME

SIM_TIME = "sim_time"
APPLICATION_ID = "matcha"
_FRAME_COLUMNS = ("CoordinateFrame:frame", "Transform3D:child_frame", "Transform3D:parent_frame")
_NOT_3D = ("/camera", "/audio", "/plots")  # images and plots have their own views
SENSOR_TOPICS = (topics.TOPIC_WRENCH, topics.TOPIC_TOUCH, topics.TOPIC_WEIGHT, topics.TOPIC_AUDIO)


@dataclass(frozen=True)
class EpisodeView:
    """Where one episode's entities live in the combined recording."""

    path: Path
    prefix: str  # "" for a single episode, else "/<episode id>"
    title: str
    topics: tuple[str, ...]  # topics present in the file
    start_time_ns: int  # log time of simulation time 0

    def entity(self, path: str) -> str:
        return f"{self.prefix}{path}"

    def frame(self, name: str) -> str:
        return f"{self.prefix.lstrip('/')}/{name}" if self.prefix else name

    def topics_under(self, prefix: str) -> list[str]:
        return sorted(topic for topic in self.topics if topic.startswith(prefix))

    @property
    def camera_topics(self) -> list[str]:
        return self.topics_under(topics.TOPIC_CAMERA_PREFIX)


def episode_views(paths: list[Path]) -> list[EpisodeView]:
    """One view per file; prefixes only when there are several (named by episode id)."""
    views = []
    for path in paths:
        record = read_episode(path, topics=())
        episode = record.episode
        title = episode.episode_id if episode and episode.episode_id else path.stem
        views.append(
            EpisodeView(path, "", title, tuple(record.message_counts), start_time_ns=record.start_time_ns)
        )
    if len(views) > 1:
        used: set[str] = set()
        for k, view in enumerate(views):
            name = _entity_name(view.title)
            name = name if name not in used else f"{name}_{k}"
            used.add(name)
            views[k] = EpisodeView(view.path, f"/{name}", view.title, view.topics, view.start_time_ns)
    return views


def _entity_name(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in text) or "episode"


def _prefix_strings(column: pa.Array, prefix: str) -> pa.Array:
    """Prefix every string inside a list<string> column with `prefix`."""
    values = column.flatten()
    prefixed = pa.array([None if v is None else prefix + v for v in values.to_pylist()], type=pa.string())
    return pa.ListArray.from_arrays(column.offsets, prefixed, mask=column.is_null())


def _with_sim_time_and_prefix(view: EpisodeView) -> Callable[[rc.Chunk], rc.Chunk]:
    def transform(chunk: rc.Chunk) -> rc.Chunk:
        if "message_log_time" not in chunk.timeline_names and not view.prefix:
            return chunk
        batch = chunk.to_record_batch()
        if "message_log_time" in chunk.timeline_names:
            log_time = batch.column(batch.schema.get_field_index("message_log_time")).cast(pa.int64())
            column = pc.subtract(log_time, pa.scalar(view.start_time_ns, pa.int64())).cast(pa.duration("ns"))
            field = pa.field(
                SIM_TIME,
                pa.duration("ns"),
                metadata={
                    b"rerun:kind": b"index",
                    b"rerun:index_name": SIM_TIME.encode(),
                    b"rerun:is_sorted": b"true",
                },
            )
            kinds = [(f.metadata or {}).get(b"rerun:kind") for f in batch.schema]
            position = next((k for k, kind in enumerate(kinds) if kind == b"data"), len(kinds))
            batch = batch.add_column(position, field, column)
        if view.prefix:
            for name in _FRAME_COLUMNS:
                index = batch.schema.get_field_index(name)
                if index >= 0:
                    batch = batch.set_column(
                        index, batch.schema.field(index), _prefix_strings(batch.column(index), view.frame(""))
                    )
        options = {"index": None} if chunk.is_static else {}
        (converted,) = rc.Chunk.from_record_batch(batch, **options)
        return converted.with_entity_path(view.entity(chunk.entity_path))

    return transform


def native_chunks(view: EpisodeView) -> rc.LazyChunkStream:
    """Rerun's conversion of the MCAP file, with sim_time and the episode's prefix."""
    reader = rc.McapReader(view.path, recover=True)
    return reader.stream().map(_with_sim_time_and_prefix(view))


def _scalars(
    rec: rr.RecordingStream, entity: str, times_ns: np.ndarray, values: np.ndarray, names: list[str]
) -> None:
    rec.log(entity, rr.SeriesLines(names=names), static=True)
    rec.send_columns(
        entity,
        indexes=[rr.TimeColumn(SIM_TIME, duration=np.asarray(times_ns, dtype="timedelta64[ns]"))],
        columns=rr.Scalars.columns(scalars=np.asarray(values, dtype=float).reshape(len(times_ns), -1)),
    )


def log_derived(rec: rr.RecordingStream, view: EpisodeView) -> list[str]:
    """Plots of the sensor streams and the audio waveform; returns the entities logged."""
    record = read_episode(
        view.path, topics=[*SENSOR_TOPICS, *view.topics_under(topics.TOPIC_READINGS_PREFIX)]
    )
    logged: list[str] = []
    wrench = record.messages.get(topics.TOPIC_WRENCH, [])
    if wrench:
        times = np.array([t for t, _ in wrench])
        force = np.array([[m.wrench.force.x, m.wrench.force.y, m.wrench.force.z] for _, m in wrench])
        torque = np.array([[m.wrench.torque.x, m.wrench.torque.y, m.wrench.torque.z] for _, m in wrench])
        _scalars(rec, view.entity("/plots/wrench/force"), times, force, ["fx", "fy", "fz"])
        _scalars(rec, view.entity("/plots/wrench/torque"), times, torque, ["tx", "ty", "tz"])
        logged += [view.entity("/plots/wrench/force"), view.entity("/plots/wrench/torque")]
    touch = record.messages.get(topics.TOPIC_TOUCH, [])
    if touch:
        times = np.array([t for t, _ in touch])
        _scalars(
            rec,
            view.entity("/plots/touch"),
            times,
            np.array([m.value for _, m in touch]),
            list(touch[0][1].name),
        )
        logged.append(view.entity("/plots/touch"))
    weight = record.messages.get(topics.TOPIC_WEIGHT, [])
    if weight:
        _scalars(
            rec,
            view.entity("/plots/weight"),
            np.array([t for t, _ in weight]),
            np.array([m.mass_g for _, m in weight]),
            ["mass_g"],
        )
        logged.append(view.entity("/plots/weight"))
    for topic in view.topics_under(topics.TOPIC_READINGS_PREFIX):
        for t, readings in record.messages.get(topic, []):
            for name, value in zip(readings.name, readings.value, strict=True):
                entity = view.entity(f"/plots/readings/{readings.skill}/{name}")
                _scalars(rec, entity, np.array([t]), np.array([value]), [name])
                logged.append(entity)
    for t, audio in record.messages.get(topics.TOPIC_AUDIO, []):
        samples = audio_samples(audio)
        times = t + np.round(np.arange(samples.size) * 1e9 / audio.sample_rate).astype(np.int64)
        _scalars(rec, view.entity("/plots/audio/waveform"), times, samples, ["impact audio"])
        logged.append(view.entity("/plots/audio/waveform"))
    return sorted(set(logged))


def episode_layout(view: EpisodeView) -> rrb.Container:
    """3D scene, camera, chat, joint/sensor/audio plots and the spectrogram of one episode."""
    cameras = [
        rrb.Spatial2DView(origin=view.entity(topic), name=topic.removeprefix(topics.TOPIC_CAMERA_PREFIX))
        for topic in view.camera_topics
    ]
    scene = rrb.Spatial3DView(
        origin=view.entity("/") if view.prefix else "/",
        contents=[view.entity("/**"), *(f"- {view.entity(path)}/**" for path in _NOT_3D)],
        name=f"3D · {view.title}",
        spatial_information=SpatialInformation(target_frame=view.frame(WORLD_FRAME), show_axes=True),
    )
    plots = rrb.Tabs(
        rrb.TimeSeriesView(origin=view.entity("/joint_states/position"), name="joint positions"),
        rrb.TimeSeriesView(origin=view.entity("/joint_states/velocity"), name="joint velocities"),
        rrb.TimeSeriesView(origin=view.entity("/plots/wrench"), name="wrist wrench"),
        rrb.TimeSeriesView(origin=view.entity("/plots/touch"), name="fingertip touch"),
        rrb.TimeSeriesView(origin=view.entity("/plots/weight"), name="weight"),
        rrb.TimeSeriesView(origin=view.entity("/plots/readings"), name="skill readings"),
    )
    audio = rrb.Tabs(
        rrb.TimeSeriesView(origin=view.entity("/plots/audio/waveform"), name="audio waveform"),
        rrb.Spatial2DView(origin=view.entity(topics.TOPIC_SPECTROGRAM), name="spectrogram"),
    )
    return rrb.Vertical(
        rrb.Horizontal(scene, *(cameras or []), column_shares=[2, *([1] * len(cameras))]),
        rrb.TextLogView(origin=view.entity(topics.TOPIC_CHAT), name=f"chat · {view.title}"),
        rrb.Horizontal(plots, audio),
        row_shares=[3, 2, 2],
        name=view.title,
    )


def blueprint(views: list[EpisodeView]) -> rrb.Blueprint:
    """Episodes side by side, playing on the sim_time timeline."""
    return rrb.Blueprint(
        rrb.Horizontal(*(episode_layout(view) for view in views)),
        rrb.TimePanel(timeline=SIM_TIME),
        collapse_panels=True,
    )


def blueprint_entities(views: list[EpisodeView]) -> list[str]:
    """The entity paths the blueprint's 2D, text and plot views are rooted at (for checks)."""
    entities = []
    for view in views:
        entities += [
            view.entity(topics.TOPIC_CHAT),
            view.entity("/joint_states/position"),
            view.entity(topics.TOPIC_SPECTROGRAM),
        ]
        entities += [view.entity(topic) for topic in view.camera_topics]
    return entities


def send_episodes(rec: rr.RecordingStream, views: list[EpisodeView]) -> Iterator[str]:
    """Send every episode's native and derived chunks to `rec`; yields each episode's title."""
    for view in views:
        rec.send_chunks(native_chunks(view))
        log_derived(rec, view)
        yield view.title


def recording_id(views: list[EpisodeView]) -> str:
    return "+".join(view.title for view in views)

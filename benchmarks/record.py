"""Recorder speed figures, printed:

1. recording share of an episode's wall time (target <= 15%): real episodes (run_episode with
   params.yaml, the trained sound model and calibration: the LLM agent answered by the replay
   backend knocks on, touches and weighs an object each and picks up the target, with camera
   frames) are run first, then their events are recorded; share = record / (episode + record).
2. recorder throughput vs a bare `mcap` Writer given the same messages (target >= 80%), two
   baselines: the bare writer gets the recorded files' payloads already encoded (pure container
   writing), or gets them decoded and writes them with the libraries' own writers and encoders
   (mcap-ros2-support's ROS 2 writer, protobuf, json); same chunk size and compression. The recorder starts
   from the pipeline objects (encoding, URDF, flushes included). Best of interleaved repeats,
   in CPU seconds of this process so that other work on a shared machine does not skew it,
   each after a garbage collection so that none pays for the garbage of the one before.
3. `matcha index` speed (target >= 200 episodes/s) over copies of the recorded episodes.

Usage (from the repository root): python -m benchmarks.record [--episodes 3] [--copies 70]
"""

from __future__ import annotations

import argparse
import gc
import json
import shutil
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pipeline.world.gl  # noqa: F401  # isort: skip  (headless GL setup before mujoco)
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
from mcap_ros2.writer import Writer as Ros2Writer

from benchmarks.common import every_skill_script, measure
from pipeline.agent.observers import EpisodeEvents
from pipeline.episodes.episode import run_episode
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec
from pipeline.params import load_params
from pipeline.perception.scene import observe_scene
from pipeline.record.index import build_index
from pipeline.record.reader import MessageDecoders
from pipeline.record.writer import DEFAULT_CHUNK_SIZE, McapRecorder
from pipeline.types import SoundMode


def scripted_episode(runtime: EpisodeRuntime, seed: int, folder: Path) -> EpisodeEvents:
    """A real episode of the LLM agent answered by the replay backend (every skill, LLM calls)."""
    scene, _ = observe_scene(runtime.world, seed)
    script = folder / f"script-{seed}.txt"
    script.write_text("\n".join(every_skill_script(scene)) + "\n", encoding="utf-8")
    events = EpisodeEvents()
    run_episode(EpisodeSpec(f"replay:{script}", SoundMode.DISTINCT, seed), runtime, events)
    return events.relabelled(episode_id=f"bench-s{seed}")


def record(path: Path, episode: EpisodeEvents) -> tuple[float, float]:
    """Record the episode's events; (wall seconds, CPU seconds of this process)."""
    gc.collect()  # no measurement pays for the garbage of the one before

    def write() -> None:
        with McapRecorder(path) as recorder:
            episode.replay(recorder)

    measured = measure(write)
    return measured.wall_s, measured.cpu_s


def _encoder(encoding: str | None) -> Callable[[Any], bytes]:
    """How a library serialises a decoded message of `encoding` (None: the payload is bytes already)."""
    if encoding is None:
        return bytes
    if encoding == "protobuf":
        return lambda message: message.SerializeToString()
    return lambda message: json.dumps(message).encode()


def bare_write(source: Path, target: Path, encode: bool = False) -> tuple[float, int]:
    """Write `source`'s messages with bare mcap writers; CPU seconds and message count.

    encode=False: the payloads are given already encoded (pure container writing);
    encode=True: the messages are given decoded and the libraries write them (mcap-ros2-support's
    writer for ROS 2, protobuf and json into a bare writer), as a writer without this project would.
    """
    decoders = MessageDecoders()
    with source.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        messages = [
            (c.id, m.log_time, decoders.decode(schema, c, m.data) if encode else m.data)
            for schema, c, m in reader.iter_messages(log_time_order=False)
        ]
    gc.collect()
    cpu = time.process_time()
    with target.open("wb") as stream, target.with_suffix(".ros2.mcap").open("wb") as ros2_stream:
        writer = Writer(stream, chunk_size=DEFAULT_CHUNK_SIZE, compression=CompressionType.ZSTD)
        writer.start(profile="ros2")
        ros2 = Ros2Writer(ros2_stream, chunk_size=DEFAULT_CHUNK_SIZE, compression=CompressionType.ZSTD)
        by_library = {k: encode and c.message_encoding == "cdr" for k, c in summary.channels.items()}
        schema_ids = {
            k: writer.register_schema(v.name, v.encoding, v.data) for k, v in summary.schemas.items()
        }
        ros2_schemas = {
            k: ros2.register_msgdef(s.name, s.data.decode())
            for k, s in summary.schemas.items()
            if s.encoding == "ros2msg"
        }
        channel_ids = {
            k: writer.register_channel(c.topic, c.message_encoding, schema_ids[c.schema_id])
            for k, c in summary.channels.items()
            if not by_library[k]
        }
        encoders = {k: _encoder(c.message_encoding if encode else None) for k, c in summary.channels.items()}
        for channel, log_time, message in messages:
            if by_library[channel]:
                topic = summary.channels[channel]
                ros2.write_message(topic.topic, ros2_schemas[topic.schema_id], message, log_time, log_time)
            else:
                writer.add_message(channel_ids[channel], log_time, encoders[channel](message), log_time)
        writer.finish()
        ros2.finish()
    return time.process_time() - cpu, len(messages)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=3)
    parser.add_argument("--copies", type=int, default=70, help="copies of each episode for the index figure")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--root", type=Path, default=Path("."), help="repository with models/ (dvc repro)")
    args = parser.parse_args()
    runtime = EpisodeRuntime(load_params(args.root / "params.yaml"), root=args.root)
    runtime.world, runtime.models  # noqa: B018  (loaded before any episode is timed)
    folder = Path(tempfile.mkdtemp(prefix="bench_record_"))
    try:
        shares, record_cpu, bare_cpu, encoding_cpu, message_counts = [], [], [], [], []
        for seed in range(args.episodes):
            episode = scripted_episode(runtime, seed, folder)
            episode_s = episode.outcome.wall_duration_s  # as run_episode measured it
            path = folder / "episodes" / f"bench-s{seed}.mcap"
            record_runs, bare_runs, encoding_runs = [], [], []
            for _ in range(args.repeats):  # interleaved, best of: the machine is shared and noisy
                record_runs.append(record(path, episode))
                bare_runs.append(bare_write(path, folder / "bare.mcap"))
                encoding_runs.append(bare_write(path, folder / "bare.mcap", encode=True)[0])
            record_wall = min(wall for wall, _ in record_runs)
            record_cpu.append(min(cpu for _, cpu in record_runs))
            bare_s, count = min(bare_runs)
            bare_cpu.append(bare_s)
            encoding_cpu.append(min(encoding_runs))
            shares.append(record_wall / (episode_s + record_wall))
            message_counts.append(count)
            size_mb = path.stat().st_size / 1e6
            print(
                f"episode seed {seed}: episode {episode_s:.3f} s, recording {record_wall:.3f} s wall / "
                f"{record_cpu[-1]:.3f} s CPU ({count} messages, {size_mb:.1f} MB), "
                f"bare mcap writer {bare_s:.3f} s CPU (encoding too: {encoding_cpu[-1]:.3f} s)"
            )
        recorder_rate = sum(message_counts) / sum(record_cpu)
        bare_rate = sum(message_counts) / sum(bare_cpu)
        print(
            f"recording share of episode wall time: median {100 * statistics.median(shares):.1f}%"
            " (target <= 15%)"
        )
        print(
            f"throughput (CPU time): recorder {recorder_rate:,.0f} msg/s, "
            f"bare mcap writer {bare_rate:,.0f} msg/s "
            f"= {100 * recorder_rate / bare_rate:.0f}% (target >= 80%)"
        )
        encoding_rate = sum(message_counts) / sum(encoding_cpu)
        print(
            f"throughput vs a bare writer that also encodes the messages with the libraries' encoders: "
            f"{encoding_rate:,.0f} msg/s, recorder = {100 * recorder_rate / encoding_rate:.0f}%"
        )
        episodes = sorted((folder / "episodes").glob("*.mcap"))
        for copy in range(1, args.copies):
            for path in episodes:
                shutil.copy(path, path.with_name(f"{path.stem}-copy{copy}.mcap"))
        total = len(episodes) * args.copies
        out = folder / "episodes" / "index.parquet"
        start = time.perf_counter()  # the copies repeat their episodes' ids: every file indexed all the same
        build_index(folder / "episodes", out, progress=False, keep_duplicates=True)
        cold = time.perf_counter() - start
        start = time.perf_counter()
        build_index(folder / "episodes", out, progress=False, keep_duplicates=True)
        warm = time.perf_counter() - start
        print(
            f"index: {total} episodes in {cold:.2f} s = {total / cold:,.0f} episodes/s (target >= 200); "
            f"re-index unchanged: {total / warm:,.0f} episodes/s"
        )
    finally:
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()

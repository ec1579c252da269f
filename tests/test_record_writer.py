"""McapRecorder: round trip through the mcap reader, URDF, crash safety."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import rerun.chunk as rc
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from pipeline.record import schemas as s
from pipeline.record import synthetic as syn
from pipeline.poses import quat_multiply, quat_rotate
from pipeline.record.reader import read_episode
from pipeline.world.urdf import robot_description
from pipeline.record.writer import McapRecorder

REPO = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session")
def synthetic_world() -> syn.SyntheticWorld:
    return syn.make_world()


@pytest.fixture(scope="session")
def recorded(
    tmp_path_factory: pytest.TempPathFactory, synthetic_world: syn.SyntheticWorld
) -> tuple[Path, list]:
    """A complete synthetic episode recorded with the world's model; also returns its events."""
    path = tmp_path_factory.mktemp("record") / "episode.mcap"
    scene = syn.make_scene()
    events = []
    with McapRecorder(path, synthetic_world) as recorder:
        recorder.on_scene(scene, syn.episode_metadata(scene))
        for name, argument in syn.episode_events(synthetic_world, scene):
            syn.dispatch(recorder, name, argument)
            events.append((name, argument))
        recorder.on_end(syn.outcome(scene, 9.0))
    return path, events


def _skills(events: list) -> list:
    return [argument[0] for name, argument in events if name == "on_skill"]


def test_every_topic_round_trips_through_the_mcap_reader(recorded: tuple[Path, list]) -> None:
    path, events = recorded
    samples = sum(len(result.trajectory.time) for result in _skills(events))
    frames = sum(len(result.frames) for result in _skills(events))
    with path.open("rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        counts = reader.get_summary().statistics.channel_message_counts
        topics = {c.id: c.topic for c in reader.get_summary().channels.values()}
    by_topic = {topics[k]: v for k, v in counts.items()}
    assert by_topic[s.TOPIC_JOINT_STATES] == samples
    assert by_topic[s.TOPIC_WRENCH] == samples
    assert by_topic[s.TOPIC_TOUCH] == samples
    assert by_topic[s.TOPIC_TF] == samples + 1  # + rest poses at t = 0
    assert by_topic[s.TOPIC_TF_STATIC] == 1
    assert by_topic[s.TOPIC_ROBOT_DESCRIPTION] == 1
    assert by_topic[s.TOPIC_CAMERA_PREFIX + "scene_cam"] == frames
    assert by_topic[s.TOPIC_CHAT] == sum(name == "on_turn" for name, _ in events)
    assert by_topic[s.TOPIC_LLM] == sum(name == "on_llm_call" for name, _ in events)
    assert by_topic[s.TOPIC_AUDIO] == by_topic[s.TOPIC_SPECTROGRAM] == 1
    assert by_topic[s.TOPIC_WEIGHT] == 1
    for skill in ("knock_on", "weigh", "pick_up"):
        assert by_topic[s.TOPIC_READINGS_PREFIX + skill] == 1


def test_joint_states_and_sensors_decode_to_the_trajectory(recorded: tuple[Path, list]) -> None:
    path, events = recorded
    first = _skills(events)[0].trajectory
    record = read_episode(path, topics=[s.TOPIC_JOINT_STATES, s.TOPIC_WRENCH, s.TOPIC_TOUCH])
    log_time, message = record.messages[s.TOPIC_JOINT_STATES][5]
    assert log_time == round(first.time[5] * 1e9)
    assert message.header.stamp.sec * 10**9 + message.header.stamp.nanosec == log_time
    assert list(message.name) == first.joint_names
    np.testing.assert_allclose(message.position, first.qpos[5])
    np.testing.assert_allclose(message.velocity, first.qvel[5])
    np.testing.assert_allclose(message.effort, first.effort[5])
    wrench = record.messages[s.TOPIC_WRENCH][7][1].wrench
    np.testing.assert_allclose([wrench.force.x, wrench.force.y, wrench.force.z], first.wrist_wrench[7, :3])
    np.testing.assert_allclose([wrench.torque.x, wrench.torque.y, wrench.torque.z], first.wrist_wrench[7, 3:])
    np.testing.assert_allclose(record.messages[s.TOPIC_TOUCH][3][1].value, first.fingertip_touch[3])


def test_readings_weight_and_audio_decode(recorded: tuple[Path, list]) -> None:
    path, events = recorded
    knock, weigh, _ = _skills(events)
    audio_in = next(a[1].audio for n, a in events if n == "on_skill" and a[1].audio is not None)
    topics = [s.TOPIC_READINGS_PREFIX + "knock_on", s.TOPIC_WEIGHT, s.TOPIC_AUDIO, s.TOPIC_SPECTROGRAM]
    record = read_episode(path, topics=topics)
    _, readings = record.messages[s.TOPIC_READINGS_PREFIX + "knock_on"][0]
    assert readings.skill == "knock_on" and readings.object_id == "obj0" and readings.motion_ok
    assert dict(zip(readings.name, readings.value, strict=True)) == knock.readings
    assert readings.in_container == -1 and readings.t_end == knock.t_end
    log_time, weight = record.messages[s.TOPIC_WEIGHT][0]
    assert weight.mass_g == weigh.readings["mass_g"] and weight.object_id == "obj1"
    assert log_time == round(weigh.t_end * 1e9)
    audio_time, audio = record.messages[s.TOPIC_AUDIO][0]
    assert audio_time == round(knock.readings["impact_time"] * 1e9) and audio.sample_rate == 16000
    samples = np.frombuffer(audio.data, dtype="<i2") / 32767
    np.testing.assert_allclose(samples, audio_in, atol=1 / 32767)
    _, image = record.messages[s.TOPIC_SPECTROGRAM][0]
    assert image.encoding == "mono8" and image.height == 129 and len(image.data) == image.width * image.height
    pixels = np.frombuffer(image.data, dtype=np.uint8).reshape(image.height, image.width)
    row_2400_hz = image.height - 1 - round(2400 / 8000 * (image.height - 1))  # low frequencies at the bottom
    assert pixels[row_2400_hz].mean() > pixels[5].mean() + 50  # the tone is brighter than 7.8 kHz


def test_tf_chains_back_to_the_recorded_world_poses(recorded: tuple[Path, list]) -> None:
    path, events = recorded
    result = _skills(events)[-1]  # pick_up: the block moves
    trajectory = result.trajectory
    record = read_episode(path, topics=[s.TOPIC_TF])
    sample = len(trajectory.time) - 1
    target_ns = round(trajectory.time[sample] * 1e9)
    message = next(m for t, m in record.messages[s.TOPIC_TF] if t == target_ns)
    edges = {tf.child_frame_id: tf for tf in message.transforms}
    assert edges["link2"].header.frame_id == "link1" and edges["obj0"].header.frame_id == s.WORLD_FRAME

    def pose(edge: object) -> np.ndarray:
        tr, q = edge.transform.translation, edge.transform.rotation
        return np.array([tr.x, tr.y, tr.z, q.w, q.x, q.y, q.z])

    link1, link2 = pose(edges["link1"]), pose(edges["link2"])
    world = syn.make_world()
    base = robot_description(world.model, world.data).rest_poses["base"]  # static parent of link1
    world_link1 = np.concatenate(
        [base[:3] + quat_rotate(base[3:], link1[:3]), quat_multiply(base[3:], link1[3:])]
    )
    world_link2_position = world_link1[:3] + quat_rotate(world_link1[3:], link2[:3])
    np.testing.assert_allclose(world_link2_position, trajectory.body_poses[sample, 1, :3], atol=1e-9)
    np.testing.assert_allclose(pose(edges["obj0"])[:3], trajectory.body_poses[sample, 3, :3], atol=1e-12)
    assert trajectory.body_poses[sample, 3, 2] > trajectory.body_poses[0, 3, 2] + 0.1  # lifted


def test_metadata_and_attachments(recorded: tuple[Path, list]) -> None:
    path, _ = recorded
    record = read_episode(path)
    episode = record.metadata[s.META_EPISODE]
    assert episode["episode_id"] == "bayes-distinct-s0"
    assert episode["seed"] == "0" and episode["agent"] == "bayes" and episode["sound_mode"] == "distinct"
    assert len(episode["prompt_hash"]) == 64
    assert "api_key" not in episode and "prompt" not in episode
    assert record.metadata[s.META_PARAMETERS]["agent.max_rounds"] == "8"
    scene = record.metadata[s.META_SCENE]
    assert json.loads(scene["names"]) == ["yellow block", "blue block", "green block"]
    assert scene["target"] == "yellow block" and scene["target_material"] == "glass"
    objects = json.loads(scene["objects"])
    assert objects[1]["colour"] == "blue" and objects[1]["position"] == [0.45, 0.0, 0.245]
    truth = record.metadata[s.META_GROUND_TRUTH]
    assert json.loads(truth["materials"]) == ["glass", "metal", "plastic"]
    assert json.loads(truth["obj1"])["mass_kg"] == 0.3
    outcome = record.outcome
    assert (
        outcome["success"] == "true" and outcome["complete"] == "true" and outcome["picked"] == "yellow block"
    )
    assert outcome["prompt_tokens"] == str(501 + 502 + 503) and "error" not in outcome
    assert record.attachments[s.ATTACHMENT_MJCF].decode() == syn.SCENE_MJCF
    assert record.attachments[s.ATTACHMENT_PROMPT].decode() == "Human: pick up the glass block ..."


def test_chat_and_llm_calls_read_back_without_secrets(recorded: tuple[Path, list]) -> None:
    path, events = recorded
    record = read_episode(path)
    turns = [argument for name, argument in events if name == "on_turn"]
    assert record.turns == turns
    calls = record.llm_calls
    assert [c["response"] for c in calls] == [a.response for n, a in events if n == "on_llm_call"]
    assert calls[0]["parameters"] == {"temperature": 0.0} and calls[0]["prompt_tokens"] == 501


def test_urdf_mirrors_the_mjcf_tree() -> None:
    world = syn.make_world()
    description = robot_description(world.model, world.data)
    robot = ET.fromstring(description.urdf)
    links = {link.get("name") for link in robot.iter("link")}
    assert links == {"world", "table", "base", "link1", "link2", "finger", "obj0", "obj1", "obj2"}
    joints = {j.find("child").get("link"): j for j in robot.iter("joint")}
    assert joints["link1"].get("type") == "revolute" and joints["link1"].get("name") == "shoulder"
    assert joints["finger"].get("type") == "prismatic"
    assert joints["obj0"].get("type") == "floating" and joints["table"].get("type") == "fixed"
    assert joints["link2"].find("parent").get("link") == "link1"
    assert joints["link2"].find("origin").get("xyz") == "0.3 0 0"
    # the capsule becomes a cylinder and two spheres
    shapes = [v.find("geometry")[0].tag for v in robot.find("link[@name='link1']").iter("visual")]
    assert shapes == ["cylinder", "sphere", "sphere"]
    box = robot.find("link[@name='obj1']/visual")
    assert box.find("geometry/box").get("size") == "0.05 0.05 0.05"
    assert box.find("material/color").get("rgba") == "0 0 1 1"
    assert robot.find("link[@name='world']/visual/geometry/box") is not None  # the floor plane
    np.testing.assert_allclose(description.rest_poses["obj2"][:3], [0.45, 0.2, 0.245])
    assert description.parents["finger"] == "link2" and description.parents["base"] == "world"


def test_exception_inside_the_episode_leaves_an_incomplete_file(tmp_path: Path) -> None:
    world, scene = syn.make_world(), syn.make_scene()
    path = tmp_path / "crash.mcap"
    with pytest.raises(ZeroDivisionError), McapRecorder(path, world) as recorder:
        recorder.on_scene(scene, syn.episode_metadata(scene))
        for name, argument in syn.episode_events(world, scene):
            syn.dispatch(recorder, name, argument)
            if name == "on_skill":
                _ = 1 / 0
    record = read_episode(path)
    assert not record.truncated
    assert record.outcome["complete"] == "false" and record.outcome["end_reason"] == "error"
    assert "ZeroDivisionError" in record.outcome["error"]
    assert record.message_counts[s.TOPIC_JOINT_STATES] > 0 and len(record.turns) == 2


_WRITER_SCRIPT = """
import sys, time
from pipeline.record import synthetic as syn
from pipeline.record.writer import McapRecorder
world, scene = syn.make_world(), syn.make_scene()
recorder = McapRecorder(sys.argv[1], world)
recorder.on_scene(scene, syn.episode_metadata(scene))
skills = 0
for name, argument in syn.episode_events(world, scene):
    syn.dispatch(recorder, name, argument)
    skills += name == "on_skill"
    if skills == 2:
        print("two skills written", flush=True)
        time.sleep(120)
"""


def test_killed_writer_leaves_a_file_readable_up_to_the_cut(tmp_path: Path) -> None:
    path = tmp_path / "killed.mcap"
    process = subprocess.Popen(
        [sys.executable, "-c", _WRITER_SCRIPT, str(path)], cwd=REPO, stdout=subprocess.PIPE, text=True
    )
    try:
        assert process.stdout.readline().strip() == "two skills written"
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait(30)
    record = read_episode(path, topics=None)
    assert record.truncated and record.outcome is None
    assert record.metadata[s.META_EPISODE]["episode_id"] == "bayes-distinct-s0"
    assert s.ATTACHMENT_MJCF in record.attachments
    assert [t.speaker for t in record.turns] == ["human", "ai", "feedback", "ai"]
    assert record.message_counts[s.TOPIC_JOINT_STATES] == 2 * 300  # two 3 s skills at 100 Hz
    assert record.message_counts[s.TOPIC_READINGS_PREFIX + "weigh"] == 1
    store = rc.McapReader(path, recover=True).stream().collect()  # Rerun reads it too
    chat_rows = sum(
        c.num_rows for c in store.stream().to_chunks() if c.entity_path == s.TOPIC_CHAT and not c.is_static
    )
    assert chat_rows == 4

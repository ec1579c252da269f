"""McapRecorder on a real episode: round trip through the mcap reader, the impact audio, crash safety."""

from __future__ import annotations

import dataclasses
import json
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rerun.chunk as rc
import soundfile as sf
from helpers_episodes import scripted_episode
from mcap.reader import make_reader

from pipeline.agent.observers import EpisodeEvents
from pipeline.cli import main
from pipeline.digests import file_sha256
from pipeline.poses import quat_multiply, quat_rotate
from pipeline.record import topics as t
from pipeline.record.foxglove import audio_samples
from pipeline.record.metadata import START_TIME_KEY
from pipeline.record.reader import read_episode
from pipeline.record.writer import McapRecorder
from pipeline.types import WORLD_FRAME, EndReason, Skill

pytestmark = pytest.mark.usefixtures("episode_models")  # real episodes need trained models

REPO = Path(__file__).resolve().parent.parent
SEED = 3


@pytest.fixture(scope="module")
def episode() -> EpisodeEvents:
    """A real episode through all four skills, with LLM calls (see helpers_episodes)."""
    return scripted_episode(SEED)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory, episode: EpisodeEvents) -> Path:
    path = tmp_path_factory.mktemp("record") / "episode.mcap"
    with McapRecorder(path) as recorder:
        episode.replay(recorder)
    return path


def test_every_topic_round_trips_through_the_mcap_reader(recorded: Path, episode: EpisodeEvents) -> None:
    results = [result for result, _ in episode.skills]
    samples = sum(len(result.trajectory.time) for result in results)
    frames = sum(len(result.frames) for result in results)
    with recorded.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    topics = {c.id: c.topic for c in summary.channels.values()}
    by_topic = {topics[k]: v for k, v in summary.statistics.channel_message_counts.items()}
    assert by_topic[t.TOPIC_JOINT_STATES] == by_topic[t.TOPIC_WRENCH] == by_topic[t.TOPIC_TOUCH] == samples
    assert by_topic[t.TOPIC_TF] == samples + 1  # + the moving frames' rest poses at t = 0
    assert by_topic[t.TOPIC_TF_STATIC] == by_topic[t.TOPIC_ROBOT_DESCRIPTION] == 1
    assert by_topic[t.TOPIC_CAMERA_PREFIX + "scene_cam"] == frames + 1  # + the scene's frame at t = 0
    assert by_topic[t.TOPIC_CHAT] == len(episode.turns)
    assert by_topic[t.TOPIC_LLM] == len(episode.llm_calls) == 5
    assert by_topic[t.TOPIC_AUDIO] == by_topic[t.TOPIC_SPECTROGRAM] == by_topic[t.TOPIC_RECORDING] == 1
    assert by_topic[t.TOPIC_WEIGHT] == 1
    for skill in Skill:
        assert by_topic[t.TOPIC_READINGS_PREFIX + skill] == 1


def test_joint_states_and_sensors_decode_to_the_trajectory(recorded: Path, episode: EpisodeEvents) -> None:
    touch, _ = episode.skill(Skill.TOUCH)
    first = episode.skills[0][0].trajectory
    record = read_episode(recorded, topics=[t.TOPIC_JOINT_STATES, t.TOPIC_WRENCH, t.TOPIC_TOUCH])
    sim_ns, message = record.messages[t.TOPIC_JOINT_STATES][5]
    assert sim_ns == round(first.time[5] * 1e9)
    assert message.header.stamp.sec * 10**9 + message.header.stamp.nanosec == sim_ns
    assert list(message.name) == first.joint_names
    np.testing.assert_allclose(message.position, first.qpos[5])
    np.testing.assert_allclose(message.velocity, first.qvel[5])
    np.testing.assert_allclose(message.effort, first.effort[5])
    wrench = record.messages[t.TOPIC_WRENCH][7][1].wrench
    np.testing.assert_allclose([wrench.force.x, wrench.force.y, wrench.force.z], first.wrist_wrench[7, :3])
    np.testing.assert_allclose([wrench.torque.x, wrench.torque.y, wrench.torque.z], first.wrist_wrench[7, 3:])
    offset = len(first.time) + 20  # a sample of the touch skill, the second one
    np.testing.assert_allclose(
        record.messages[t.TOPIC_TOUCH][offset][1].value, touch.trajectory.fingertip_touch[20]
    )


def test_readings_weight_and_spectrogram_decode(recorded: Path, episode: EpisodeEvents) -> None:
    knock, feedback = episode.skill(Skill.KNOCK_ON)
    weigh, _ = episode.skill(Skill.WEIGH)
    topics = [t.TOPIC_READINGS_PREFIX + "knock_on", t.TOPIC_WEIGHT, t.TOPIC_AUDIO, t.TOPIC_SPECTROGRAM]
    record = read_episode(recorded, topics=topics)
    _, readings = record.messages[t.TOPIC_READINGS_PREFIX + "knock_on"][0]
    assert readings.skill == "knock_on" and readings.object_id == knock.object_id and readings.motion_ok
    assert dict(zip(readings.name, readings.value, strict=True)) == knock.readings.as_dict()
    assert readings.in_container == -1 and readings.t_end == knock.t_end
    sim_ns, weight = record.messages[t.TOPIC_WEIGHT][0]
    assert weight.mass_g == weigh.readings.mass_g and weight.object_id == weigh.object_id
    assert sim_ns == round(weigh.t_end * 1e9)
    _, audio = record.messages[t.TOPIC_AUDIO][0]
    assert audio.sample_rate == feedback.audio_rate
    np.testing.assert_allclose(audio_samples(audio), feedback.audio, atol=1 / 32767)
    _, image = record.messages[t.TOPIC_SPECTROGRAM][0]
    assert image.encoding == "mono8" and image.height == 129 and len(image.data) == image.width * image.height
    pixels = np.frombuffer(image.data, dtype=np.uint8).reshape(image.height, image.width)
    assert pixels.max() == 255 and pixels.min() < 128  # 80 dB of range from the loudest bin


def test_the_knock_names_the_recording_it_played(
    recorded: Path, episode: EpisodeEvents, shared_test_clips: Path, capsys: pytest.CaptureFixture
) -> None:
    knock, feedback = episode.skill(Skill.KNOCK_ON)
    played = feedback.recording
    ((sim_ns, message),) = read_episode(recorded).knock_recordings  # a summary topic: `show` reads it
    assert sim_ns == round(knock.readings.impact_time * 1e9)
    fields = ("object_id", "clip_id", "source", "path", "sha256", "crop_start_s", "gain")
    assert {name: getattr(message, name) for name in fields} == dataclasses.asdict(played)
    assert message.object_id == knock.object_id and message.clip_id == feedback.evidence["clip_id"]
    # an evaluation episode under the paper protocol: one of the release's 15 test clips, cropped
    assert message.source == "audio.test_source" and message.clip_id.startswith("test-")
    assert message.sha256 == file_sha256(shared_test_clips / message.path)
    duration = sf.info(shared_test_clips / message.path).duration
    assert 0.0 <= message.crop_start_s <= duration / 10
    assert main(["show", str(recorded)]) == 0
    shown = capsys.readouterr().out
    assert "knocks: the recordings played" in shown and message.path in shown


def test_impact_audio_starts_at_the_first_contact_of_a_real_knock(
    recorded: Path, episode: EpisodeEvents
) -> None:
    knock, _ = episode.skill(Skill.KNOCK_ON)
    record = read_episode(recorded, topics=[t.TOPIC_AUDIO, t.TOPIC_TOUCH])
    audio_ns, _ = record.messages[t.TOPIC_AUDIO][0]
    assert audio_ns == round(knock.readings.impact_time * 1e9)
    assert knock.readings.impact_time > knock.t_start + 0.5  # the approach takes time: not the skill's start
    touches = [
        (ns, max(m.value)) for ns, m in record.messages[t.TOPIC_TOUCH] if ns <= round(knock.t_end * 1e9)
    ]
    first_contact = next(ns for ns, value in touches if value > 0)
    assert audio_ns == first_contact  # the clip starts where the recorded fingertip first touches


def _pose(edge: object) -> np.ndarray:
    tr, q = edge.transform.translation, edge.transform.rotation
    return np.array([tr.x, tr.y, tr.z, q.w, q.x, q.y, q.z])


def test_tf_chains_back_to_the_recorded_world_poses(recorded: Path, episode: EpisodeEvents) -> None:
    pick, _ = episode.skill(Skill.PICK_UP)
    trajectory = pick.trajectory
    record = read_episode(recorded, topics=[t.TOPIC_TF, t.TOPIC_TF_STATIC])
    sample = len(trajectory.time) - 1
    message = next(m for ns, m in record.messages[t.TOPIC_TF] if ns == round(trajectory.time[sample] * 1e9))
    edges = {tf.child_frame_id: tf for tf in record.messages[t.TOPIC_TF_STATIC][0][1].transforms}
    edges |= {tf.child_frame_id: tf for tf in message.transforms}

    def world_pose(frame: str) -> np.ndarray:
        if frame == WORLD_FRAME:
            return np.array([0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
        parent, local = world_pose(edges[frame].header.frame_id), _pose(edges[frame])
        position = parent[:3] + quat_rotate(parent[3:], local[:3])
        return np.concatenate([position, quat_multiply(parent[3:], local[3:])])

    for k, name in enumerate(trajectory.body_names):
        np.testing.assert_allclose(world_pose(name)[:3], trajectory.body_poses[sample, k, :3], atol=1e-9)
    target = trajectory.body_names.index(pick.object_id)
    assert edges[pick.object_id].header.frame_id == WORLD_FRAME
    assert edges["link2"].header.frame_id == "link1"
    assert trajectory.body_poses[:, target, 2].max() > trajectory.body_poses[0, target, 2] + 0.05  # lifted


def test_metadata_and_attachments(recorded: Path, episode: EpisodeEvents) -> None:
    record = read_episode(recorded)
    scene, metadata = episode.scene, episode.metadata
    recorded_episode = record.metadata[t.META_EPISODE]
    assert recorded_episode["episode_id"] == f"replay-distinct-s{SEED}" and recorded_episode["seed"] == str(
        SEED
    )
    assert recorded_episode["prompt_hash"] == metadata.prompt_hash  # as the episode gave it
    assert "prompt" not in recorded_episode and "params" not in recorded_episode
    assert int(recorded_episode[START_TIME_KEY]) == record.start_time_ns > 1.6e18  # a wall clock
    params = metadata.params
    assert record.metadata[t.META_PARAMETERS]["protocols.extended.max_rounds"] == str(
        params["protocols"]["extended"]["max_rounds"]
    )
    recorded_scene = record.metadata[t.META_SCENE]
    assert json.loads(recorded_scene["names"]) == scene.names
    assert recorded_scene["target"] == scene.by_id(scene.target_id).name
    assert recorded_scene["target_material"] == scene.target_material
    objects = json.loads(recorded_scene["objects"])
    assert [o["position"] for o in objects] == [list(o.position) for o in scene.objects]
    truth = record.metadata[t.META_GROUND_TRUTH]
    assert json.loads(truth["materials"]) == [o.truth.material for o in scene.objects]
    assert json.loads(truth[scene.objects[1].object_id])["mass_kg"] == scene.objects[1].truth.mass_kg
    outcome = record.outcome
    assert outcome == episode.outcome  # the typed outcome, read back whole
    written = record.metadata[t.META_OUTCOME]
    assert written["success"] == "true" and "error" not in written and written["llm_calls"] == "5"
    assert written["command_lines"] == "4" and recorded_episode["llm_mode"] == "completion"  # replay's
    assert record.attachments[t.ATTACHMENT_MJCF].decode() == scene.mjcf
    assert record.attachments[t.ATTACHMENT_PROMPT].decode() == metadata.prompt
    assert record.episode == dataclasses.replace(metadata, params={})  # the parameters: a record of their own


def test_chat_and_llm_calls_read_back_without_secrets(tmp_path: Path, episode: EpisodeEvents) -> None:
    path = tmp_path / "secrets.mcap"
    call = episode.llm_calls[0]
    with McapRecorder(path) as recorder:
        params = {**episode.metadata.params, "openai": {"api_key": "sk-never", "base_url": "http://x"}}
        recorder.on_scene(episode.scene, dataclasses.replace(episode.metadata, params=params))
        for turn in episode.turns:
            recorder.on_turn(turn)
        recorder.on_llm_call(
            dataclasses.replace(call, parameters={**call.parameters, "api_key": "sk-secret"})
        )
    record = read_episode(path)
    assert [(u.round, u.speaker, u.text) for u in record.turns] == [
        (u.round, u.speaker, u.text) for u in episode.turns
    ]
    np.testing.assert_allclose(
        [u.sim_time for u in record.turns], [u.sim_time for u in episode.turns], atol=1e-9
    )
    assert "api_key" not in record.metadata[t.META_EPISODE]
    recorded_params = record.metadata[t.META_PARAMETERS]
    assert recorded_params["openai.base_url"] == "http://x" and "openai.api_key" not in recorded_params
    assert record.llm_calls[0]["parameters"] == json.loads(json.dumps(call.parameters))
    assert record.llm_calls[0]["response"] == call.response and record.llm_calls[0]["prompt"] == call.prompt


def test_exception_inside_the_episode_leaves_an_incomplete_file(
    tmp_path: Path, episode: EpisodeEvents
) -> None:
    path = tmp_path / "crash.mcap"
    with pytest.raises(ZeroDivisionError), McapRecorder(path) as recorder:
        episode.replay(recorder, skills=1)
        _ = 1 / 0
    record = read_episode(path)
    assert not record.truncated
    assert not record.outcome.complete and record.outcome.end_reason is EndReason.ERROR
    assert "ZeroDivisionError" in record.outcome.error
    knock, _ = episode.skill(Skill.KNOCK_ON)
    assert record.message_counts[t.TOPIC_JOINT_STATES] == len(knock.trajectory.time)
    assert [turn.speaker for turn in record.turns] == ["human", "ai"]


_WRITER_SCRIPT = """
import sys, time
sys.path.insert(0, "tests")
from helpers_episodes import scripted_episode, use_models_of
from pipeline.record.writer import McapRecorder

use_models_of(sys.argv[3])
episode = scripted_episode(int(sys.argv[2]))
recorder = McapRecorder(sys.argv[1])
episode.replay(recorder, skills=2)
print("two skills written", flush=True)
time.sleep(120)
"""


def test_killed_writer_leaves_a_file_readable_up_to_the_cut(
    tmp_path: Path, episode: EpisodeEvents, episode_models: Path
) -> None:
    path = tmp_path / "killed.mcap"
    process = subprocess.Popen(
        [sys.executable, "-c", _WRITER_SCRIPT, str(path), str(SEED), str(episode_models)],
        cwd=REPO,
        stdout=subprocess.PIPE,
        text=True,
    )
    try:
        assert process.stdout.readline().strip() == "two skills written"
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait(30)
    record = read_episode(path, topics=None)
    assert record.truncated and record.outcome is None
    assert record.metadata[t.META_EPISODE]["episode_id"] == f"replay-distinct-s{SEED}"
    assert t.ATTACHMENT_MJCF in record.attachments
    assert [turn.speaker for turn in record.turns] == ["human", "ai", "feedback", "ai"]
    two_skills = [result for result, _ in episode.skills[:2]]
    assert record.message_counts[t.TOPIC_JOINT_STATES] == sum(len(r.trajectory.time) for r in two_skills)
    assert record.message_counts[t.TOPIC_READINGS_PREFIX + "touch"] == 1
    store = rc.McapReader(path, recover=True).stream().collect()  # Rerun reads it too
    chat_rows = sum(
        c.num_rows for c in store.stream().to_chunks() if c.entity_path == t.TOPIC_CHAT and not c.is_static
    )
    assert chat_rows == 4

"""Recording a real episode as `matcha generate` does (run_episode → McapRecorder), and the world's URDF."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import mujoco
import numpy as np
import pytest
import rerun.chunk as rc
from helpers_episodes import runtime

from pipeline.agent.observers import EpisodeEvents, FanOut
from pipeline.episodes.episode import run_episode
from pipeline.episodes.spec import EpisodeSpec
from pipeline.record import topics as t
from pipeline.record.index import build_index
from pipeline.record.reader import read_episode
from pipeline.record.writer import McapRecorder
from pipeline.types import WORLD_FRAME, SoundMode
from pipeline.world.urdf import body_name

pytestmark = pytest.mark.usefixtures("episode_models")  # real episodes need trained models


@pytest.fixture(scope="module")
def world_episode(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, EpisodeEvents]:
    """The bayes planner on seed 0, recorded straight from the running episode."""
    spec = EpisodeSpec("bayes", SoundMode.DISTINCT, 0)
    path = tmp_path_factory.mktemp("world") / f"{spec.episode_id}.mcap"
    log = EpisodeEvents()
    with McapRecorder(path) as recorder:
        run_episode(spec, runtime(), FanOut(recorder, log))
    return path, log


def test_rerun_draws_the_world_urdf_and_moves_it_with_tf(world_episode: tuple[Path, EpisodeEvents]) -> None:
    path, episode = world_episode
    scene = episode.scene
    store = rc.McapReader(path).stream().collect()
    entities = {chunk.entity_path for chunk in store.stream().to_chunks()}
    drawn = {e.split("/visual_geometries/")[1].split("/")[0] for e in entities if "/visual_geometries/" in e}
    objects = {o.object_id for o in scene.objects}
    assert objects <= drawn and len(drawn & set(runtime().world.link_names)) >= 5
    children = set()
    for chunk in store.stream().to_chunks():
        batch = chunk.to_record_batch()
        if chunk.entity_path == t.TOPIC_TF and "Transform3D:child_frame" in batch.schema.names:
            children |= {c[0] for c in batch.column("Transform3D:child_frame").to_pylist() if c}
    assert objects <= children and {"link1", "link6", "finger_left"} <= children
    assert "/joint_states/position" in entities and "/camera/scene_cam" in entities


def test_recorded_world_episode_reads_back_and_indexes(world_episode: tuple[Path, EpisodeEvents]) -> None:
    path, episode = world_episode
    outcome, scenario = episode.outcome, episode.scene
    record = read_episode(path, topics=[t.TOPIC_JOINT_STATES, t.TOPIC_TF])
    assert record.message_counts[t.TOPIC_READINGS_PREFIX + "knock_on"] == outcome.actions["knock_on"]
    _, first = record.messages[t.TOPIC_JOINT_STATES][0]
    assert list(first.name) == runtime().world.joint_names
    lifted = [
        tf.transform.translation.z
        for _, message in record.messages[t.TOPIC_TF]
        for tf in message.transforms
        if tf.child_frame_id == scenario.target_id and tf.header.frame_id == WORLD_FRAME
    ]
    assert outcome.picked and lifted and max(lifted) > lifted[0] + 0.02  # the pick_up lifts the target
    assert record.sim_end_ns == pytest.approx(outcome.sim_duration_s * 1e9, abs=2e7)
    episodes, turns = build_index(path.parent, path.parent / "index.parquet", progress=False)
    row = episodes.iloc[0]
    assert (
        row["episode_id"] == "paper-bayes-distinct-s0"
        and row["actions_knock_on"] == outcome.actions["knock_on"]
    )
    assert row["setting"] == "paper-bayes-distinct" and row["protocol"] == "paper"
    assert list(row["materials"]) == [o.truth.material for o in scenario.objects]
    assert row["target_material"] == scenario.target_material and row["success"] == outcome.success
    assert len(turns) == len(read_episode(path).turns) > 4


def test_urdf_mirrors_the_world_model() -> None:
    world = runtime().world
    world.reset(0)
    model = world.model
    description = world.robot_description()
    robot = ET.fromstring(description.urdf)
    links = {link.get("name") for link in robot.iter("link")}
    assert links == {body_name(model, k) for k in range(model.nbody)}
    joints = {j.find("child").get("link"): j for j in robot.iter("joint")}
    for k in range(1, model.nbody):
        name = body_name(model, k)
        assert joints[name].find("parent").get("link") == body_name(model, model.body_parentid[k])
        assert description.parents[name] == body_name(model, model.body_parentid[k])
    assert joints["link1"].get("type") == "revolute" and joints["link1"].get("name") == "joint1"
    assert joints["finger_left"].get("type") == "prismatic"
    assert joints["obj0"].get("type") == "floating" and joints["base_link"].get("type") == "fixed"
    assert "base_link" not in description.moving and {"link1", "obj0"} <= description.moving
    capsules = [g for g in range(model.ngeom) if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE]
    link = body_name(model, model.geom_bodyid[capsules[0]])
    shapes = [v.find("geometry")[0].tag for v in robot.find(f"link[@name='{link}']").iter("visual")]
    assert shapes[:3] == ["cylinder", "sphere", "sphere"]  # a capsule is a cylinder and two spheres
    for k in range(model.nbody):  # rest poses: where the bodies are now
        np.testing.assert_allclose(description.rest_poses[body_name(model, k)][:3], world.data.xpos[k])

"""Recording a real MuJoCo episode (pipeline.world.World): URDF, transforms and joints in Rerun."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rerun.chunk as rc

from pipeline.params import load_params
from pipeline.record import schemas as s
from pipeline.record.index import build_index
from pipeline.record.reader import read_episode
from pipeline.record.writer import McapRecorder
from pipeline.types import EpisodeOutcome, Feedback, Turn
from pipeline.world.world import World


@pytest.fixture(scope="module")
def world_episode(tmp_path_factory: pytest.TempPathFactory, repo_root: Path) -> tuple[Path, World, list]:
    """knock_on a distractor, then pick_up the target, recorded as the episode runner would."""
    world = World(load_params(repo_root / "params.yaml").world)
    path = tmp_path_factory.mktemp("world") / "sound_rule-distinct-s7.mcap"
    scene = world.reset(7)
    results = []
    with McapRecorder(path, world) as recorder:
        metadata = {"episode_id": "sound_rule-distinct-s7", "seed": 7, "setting": "sound_rule-distinct"}
        recorder.on_scene(scene, {**metadata, "agent": "sound_rule", "sound_mode": "distinct"})
        recorder.on_turn(Turn(0, "human", scene.instruction, 0.0))
        distractor = next(o for o in scene.objects if o.object_id != scene.target_id)
        for round_, (skill, obj) in enumerate(
            [("knock_on", distractor), ("pick_up", scene.by_id(scene.target_id))], 1
        ):
            recorder.on_turn(Turn(round_, "ai", f"> robot.{skill}({obj.name})", world.sim_time))
            result = world.execute(skill, obj.object_id)
            results.append(result)
            recorder.on_skill(result, Feedback("It sounds dull.", "sound"))
            recorder.on_turn(Turn(round_, "feedback", "It sounds dull.", world.sim_time))
        picked = scene.by_id(scene.target_id).name
        recorder.on_end(
            EpisodeOutcome(
                success=bool(results[-1].in_container),
                complete=True,
                rounds=2,
                invalid_commands=0,
                actions={"knock_on": 1, "pick_up": 1},
                target=picked,
                picked=picked,
                end_reason="picked",
                sim_duration_s=world.sim_time,
            )
        )
    yield path, world, results
    world.close()


def test_rerun_draws_the_world_urdf_and_moves_it_with_tf(world_episode: tuple[Path, World, list]) -> None:
    path, world, results = world_episode
    store = rc.McapReader(path, timeline_type="duration_ns").stream().collect()
    entities = {chunk.entity_path for chunk in store.stream().to_chunks()}
    drawn = {e.split("/visual_geometries/")[1].split("/")[0] for e in entities if "/visual_geometries/" in e}
    objects = {o.object_id for o in world.scene.objects}
    assert objects <= drawn and len(drawn & set(world.link_names)) >= 5
    children = set()
    for chunk in store.stream().to_chunks():
        if (
            chunk.entity_path == s.TOPIC_TF
            and "Transform3D:child_frame" in chunk.to_record_batch().schema.names
        ):
            children |= {c[0] for c in chunk.to_record_batch().column("Transform3D:child_frame").to_pylist()}
    assert objects <= children and set(results[0].trajectory.body_names) <= children
    assert "/joint_states/position" in entities and "/camera/" + results[0].frames[0].camera in entities


def test_recorded_world_episode_reads_back_and_indexes(world_episode: tuple[Path, World, list]) -> None:
    path, world, results = world_episode
    record = read_episode(path, topics=[s.TOPIC_JOINT_STATES, s.TOPIC_TF])
    samples = sum(len(r.trajectory.time) for r in results)
    assert record.message_counts[s.TOPIC_JOINT_STATES] == samples
    _, first = record.messages[s.TOPIC_JOINT_STATES][0]
    assert list(first.name) == results[0].trajectory.joint_names
    np.testing.assert_allclose(first.position, results[0].trajectory.qpos[0])
    target = world.scene.target_id
    lifted = [
        tf.transform.translation.z
        for _, message in record.messages[s.TOPIC_TF]
        for tf in message.transforms
        if tf.child_frame_id == target and tf.header.frame_id == s.WORLD_FRAME
    ]
    assert lifted and max(lifted) > lifted[0] + 0.02  # the pick_up lifts the target
    episodes, turns = build_index(path.parent, path.parent / "index.parquet", progress=False)
    row = episodes.iloc[0]
    assert row["episode_id"] == "sound_rule-distinct-s7" and row["actions_knock_on"] == 1
    assert list(row["materials"]) == [o.truth.material for o in world.scene.objects]
    assert row["target_material"] == world.scene.target_material and len(turns) == 5

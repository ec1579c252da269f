"""The four skills under physics on every material; failures, pick success detection, determinism."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from pipeline.params import load_params
from pipeline.world.materials import MATERIALS
from pipeline.world.mjcf import CONTAINER_POS
from pipeline.world.scenario import sample_scenario
from pipeline.world.skills import rests_inside
from pipeline.world.world import World


@pytest.fixture(scope="module")
def world_params(repo_root):
    return load_params(repo_root / "params.yaml").world


def covering_seeds() -> list[int]:
    """A few scenario seeds whose objects together include every material."""
    seeds, seen = [], set()
    for seed in range(200):
        new = {o.truth.material for o in sample_scenario(seed).objects} - seen
        if len(new) >= 2 or (new and len(seen) >= 3):
            seeds.append(seed)
            seen |= new
        if seen == set(MATERIALS):
            return seeds
    raise AssertionError("no covering seeds")


@pytest.fixture(scope="module")
def measured(world_params):
    """knock_on, touch and weigh on every object of scenes covering all materials."""
    world = World(world_params, render=False)
    rows = []
    for seed in covering_seeds():
        scene = world.reset(seed)
        for obj in scene.objects:
            rows.append(
                (
                    obj,
                    {skill: world.execute(skill, obj.object_id) for skill in ("knock_on", "touch", "weigh")},
                )
            )
    world.close()
    return rows


def by_material(measured, skill, reading):
    out: dict[str, list[float]] = {}
    for obj, results in measured:
        out.setdefault(obj.truth.material, []).append(results[skill].readings.as_dict()[reading])
    return out


def test_every_skill_runs_on_every_material(measured, world_params):
    assert {obj.truth.material for obj, _ in measured} == set(MATERIALS)
    for obj, results in measured:
        for skill, result in results.items():
            assert result.motion_ok, (obj.truth.material, skill, result.failure)
            assert result.failure is None and result.t_end > result.t_start
        knock = results["knock_on"].readings
        assert knock.impact_speed == pytest.approx(world_params.knock_speed, rel=0.2)
        assert knock.peak_force > 0 and knock.contact_time > 0
        assert results["touch"].readings.contact_force >= 0.9 * world_params.touch_force
        assert results["weigh"].readings.mass_g == pytest.approx(obj.truth.mass_kg * 1000, rel=0.05)


def test_knock_is_stronger_on_hard_than_on_soft_objects(measured):
    hard = [r["knock_on"].readings.peak_force for o, r in measured if not o.truth.soft]
    soft = [r["knock_on"].readings.peak_force for o, r in measured if o.truth.soft]
    assert min(hard) > 5 * max(soft)


def test_touch_orders_stiffness_and_temperature(measured):
    hard = [r["touch"].readings.stiffness for o, r in measured if not o.truth.soft]
    soft = [r["touch"].readings.stiffness for o, r in measured if o.truth.soft]
    assert max(soft) < min(hard)
    cold = by_material(measured, "touch", "temperature_drop_c")
    assert min(cold["metal"]) > max(cold["glass"]) > max(cold["fibre"])
    friction = by_material(measured, "touch", "friction")
    assert max(friction["glass"]) < min(friction["ceramic"])


def test_trajectory_records_every_control_step(measured, world_params):
    result = measured[0][1]["weigh"]
    traj = result.trajectory
    steps = len(traj.time)
    control_dt = world_params.timestep * world_params.control_every
    assert steps == pytest.approx((result.t_end - result.t_start) / control_dt, abs=1)
    assert np.all(np.diff(traj.time) > 0)
    joints = len(traj.joint_names)
    assert traj.qpos.shape == traj.qvel.shape == traj.effort.shape == (steps, joints)
    assert traj.ee_pose.shape == (steps, 7) and traj.wrist_wrench.shape == (steps, 6)
    assert traj.body_poses.shape == (steps, len(traj.body_names), 7)
    assert traj.fingertip_touch.shape[0] == steps and traj.fingertip_touch.max() > 0
    # the weighed object rises with the hand
    obj_index = traj.body_names.index(result.object_id)
    assert traj.body_poses[:, obj_index, 2].max() > traj.body_poses[0, obj_index, 2] + 0.05
    assert np.abs(traj.wrist_wrench[:, 2]).max() > 0


def test_same_seed_gives_the_same_readings(world_params):
    world = World(world_params, render=False)
    runs = []
    for _ in range(2):
        scene = world.reset(11)
        target = scene.objects[0].object_id
        runs.append((scene, [world.execute(s, target).readings for s in ("touch", "weigh")]))
    world.close()
    assert runs[0][0] == runs[1][0]
    assert runs[0][1] == runs[1][1]


def test_pick_up_the_target_lands_in_the_container(world_params):
    world = World(world_params, render=True)
    scene = world.reset(3)
    result = world.execute("pick_up", scene.target_id)
    assert result.motion_ok and result.in_container is True
    pos = world.data.body(scene.target_id).xpos
    assert np.abs(pos[:2] - CONTAINER_POS).max() < 0.066
    assert len(result.frames) == 1 and result.frames[0].rgb.shape == (240, 320, 3)
    world.close()


def _teleport(world: World, object_id: str, xyz: tuple[float, float, float]) -> None:
    adr = world.model.joint(f"{object_id}_free").qposadr[0]
    world.data.qpos[adr : adr + 7] = [*xyz, 1, 0, 0, 0]
    world.data.qvel[:] = 0
    mujoco.mj_forward(world.model, world.data)
    mujoco.mj_step(world.model, world.data, nstep=300)


def test_success_detection_inside_versus_beside_the_container(world_params):
    world = World(world_params, render=False)
    scene = world.reset(5)
    object_id = scene.objects[0].object_id
    _teleport(world, object_id, (CONTAINER_POS[0], CONTAINER_POS[1], 0.03))
    assert rests_inside(world.model, world.data, object_id)
    _teleport(world, object_id, (CONTAINER_POS[0] + 0.12, CONTAINER_POS[1], 0.021))
    assert not rests_inside(world.model, world.data, object_id)
    world.close()


def test_unreachable_object_is_reported_not_raised(world_params):
    world = World(world_params, render=False)
    scene = world.reset(5)
    object_id = scene.objects[1].object_id
    _teleport(world, object_id, (1.05, 0.0, 0.021))
    for skill in ("knock_on", "touch", "weigh", "pick_up"):
        result = world.execute(skill, object_id)
        assert not result.motion_ok and "out of reach" in result.failure
    assert result.in_container is False
    world.close()


def test_bad_skill_or_object_is_a_clear_error(world_params):
    world = World(world_params, render=False)
    with pytest.raises(RuntimeError, match=r"before World\.reset"):
        world.execute("touch", "obj0")
    world.reset(1)
    with pytest.raises(ValueError, match="unknown skill 'lick'"):
        world.execute("lick", "obj0")
    with pytest.raises(KeyError, match="obj0, obj1, obj2"):
        world.execute("touch", "obj9")
    world.close()


def test_an_object_too_heavy_to_hold_slips_and_is_reported(world_params):
    world = World(world_params, render=False)
    scene = world.reset(5)
    obj = scene.objects[0]
    body = world.model.body(obj.object_id).id
    world.model.body_mass[body] = 4.0  # 39 N: more than the fingers' friction can hold
    world.model.body_inertia[body] *= 4.0 / obj.truth.mass_kg
    weigh = world.execute("weigh", obj.object_id)
    assert not weigh.motion_ok and "slipped" in weigh.failure and weigh.readings is None
    pick = world.execute("pick_up", obj.object_id)
    assert not pick.motion_ok and pick.in_container is False
    world.close()

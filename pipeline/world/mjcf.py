"""The self-written MJCF of the tabletop world: table, 6-DOF arm with parallel gripper, container,
the scenario's objects and a fixed scene camera."""

from __future__ import annotations

import numpy as np

from pipeline.world.materials import COLOUR_RGBA, contact_of
from pipeline.world.scenario import ObjectSpec, Scenario

ARM_JOINTS = ("joint1", "joint2", "joint3", "joint4", "joint5", "joint6")
FINGER_JOINTS = ("finger_left", "finger_right")
LINKS = ("base_link", "link1", "link2", "link3", "link4", "link5", "link6", "finger_left", "finger_right")
FINGER_GEOMS = ("finger_left_geom", "finger_right_geom")  # rubber inner faces that grasp
TIP_GEOMS = ("tip_left_geom", "tip_right_geom")  # smooth fingertip probes that knock and touch
FINGER_FRICTION = 1.0  # rubber pads: the grasp holds with max(this, object friction)
TOUCH_SENSORS = ("tip_touch_left", "tip_touch_right", "pad_touch_left", "pad_touch_right")
CAMERA = "scene_cam"
CAMERA_POS = np.array([0.95, 0.0, 0.55])
CAMERA_TARGET = np.array([0.36, -0.08, 0.0])
CONTAINER_POS = (0.20, -0.38)
CONTAINER_INNER_HALF = 0.066  # inner half width of the open box
CONTAINER_WALL_HEIGHT = 0.07
GRIPPER_OPEN = 0.035  # finger joint position (m) of an open gripper


def camera_xyaxes(pos: np.ndarray, target: np.ndarray) -> str:
    """MJCF `xyaxes` of a camera at `pos` looking at `target` with world z up."""
    forward = (target - pos) / np.linalg.norm(target - pos)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    return " ".join(f"{v:.5f}" for v in (*right, *up))


def _object_body(spec: ObjectSpec) -> str:
    contact = contact_of(spec.truth)
    h = spec.half_size
    geom = f'type="box" size="{h} {h} {h}"' if spec.shape == "block" else f'type="cylinder" size="{h} {h}"'
    rgba = " ".join(f"{c:g}" for c in COLOUR_RGBA[spec.colour])
    return f"""
    <body name="{spec.object_id}" pos="{spec.xy[0]} {spec.xy[1]} {h}">
      <freejoint name="{spec.object_id}_free"/>
      <geom name="{spec.object_id}_geom" {geom} rgba="{rgba}" mass="{spec.truth.mass_kg:.6f}" priority="1"
            solref="{contact.solref}" solimp="{contact.solimp}"
            friction="{spec.truth.friction:g} 0.005 0.0001" condim="4"/>
    </body>"""


def _finger_pairs(spec: ObjectSpec) -> str:
    """Finger–object contacts with the object's softness. Grasping faces hold with rubber friction
    and stiff friction (so soft objects do not creep out); the fingertip probes feel the object's own
    friction."""
    contact = contact_of(spec.truth)
    grip_mu = max(FINGER_FRICTION, spec.truth.friction)
    soft = f'solref="{contact.solref}" solimp="{contact.solimp}" solreffriction="0.004 1"'
    grasp = [
        f'<pair geom1="{g}" geom2="{spec.object_id}_geom" condim="4"'
        f' friction="{grip_mu:g} {grip_mu:g} 0.005 0.0001 0.0001" {soft}/>'
        for g in FINGER_GEOMS
    ]
    mu = spec.truth.friction
    probe = [
        f'<pair geom1="{g}" geom2="{spec.object_id}_geom" condim="3"'
        f' friction="{mu:g} {mu:g} 0.005 0.0001 0.0001" {soft}/>'
        for g in TIP_GEOMS
    ]
    return "\n    ".join(grasp + probe)


def _container() -> str:
    x, y = CONTAINER_POS
    inner, wall_h, t = CONTAINER_INNER_HALF, CONTAINER_WALL_HEIGHT / 2, 0.004
    side = inner + t
    walls = [(side, 0, t, side), (-side, 0, t, side), (0, side, side, t), (0, -side, side, t)]
    wall_xml = "\n      ".join(
        f'<geom name="container_wall{i}" type="box" pos="{px:g} {py:g} {wall_h:g}"'
        f' size="{sx:g} {sy:g} {wall_h:g}"'
        ' rgba="0.45 0.33 0.22 1"/>'
        for i, (px, py, sx, sy) in enumerate(walls)
    )
    return f"""
    <body name="container" pos="{x} {y} 0">
      <geom name="container_floor" type="box" pos="0 0 0.003" size="{side} {side} 0.003"
            rgba="0.45 0.33 0.22 1"/>
      {wall_xml}
    </body>"""


ARM = """
    <body name="base_link" pos="0 0 0" childclass="arm">
      <geom type="cylinder" size="0.07 0.025" pos="0 0 0.025" mass="3"/>
      <body name="link1" pos="0 0 0.05" gravcomp="1">
        <joint name="joint1" axis="0 0 1" range="-3.1 3.1"/>
        <geom type="capsule" fromto="0 0 0 0 0 0.1" size="0.04" mass="1.0"/>
        <body name="link2" pos="0 0 0.1" gravcomp="1">
          <joint name="joint2" axis="0 1 0" range="-2.0 2.0"/>
          <geom type="capsule" fromto="0 0 0 0 0 0.3" size="0.03" mass="1.0"/>
          <body name="link3" pos="0 0 0.3" gravcomp="1">
            <joint name="joint3" axis="0 1 0" range="-2.6 2.6"/>
            <geom type="capsule" fromto="0 0 0 0 0 0.28" size="0.025" mass="0.7"/>
            <body name="link4" pos="0 0 0.28" gravcomp="1">
              <joint name="joint4" axis="0 1 0" range="-2.6 2.6"/>
              <geom type="sphere" size="0.03" mass="0.2"/>
              <body name="link5" pos="0 0 0" gravcomp="1">
                <joint name="joint5" axis="1 0 0" range="-2.0 2.0"/>
                <inertial pos="0 0 0" mass="0.05" diaginertia="1e-5 1e-5 1e-5"/>
                <body name="link6" pos="0 0 0.04" gravcomp="1">
                  <joint name="joint6" axis="0 0 1" range="-3.1 3.1"/>
                  <site name="ft_site" pos="0 0 0" size="0.01" rgba="1 0 1 0"/>
                  <geom name="palm" type="box" pos="0 0 0.015" size="0.03 0.055 0.015" mass="0.2"/>
                  <site name="tcp" pos="0 0 0.075" size="0.005" rgba="0 1 0 0"/>
                  <site name="tip" pos="0 0 0.092" size="0.005" rgba="0 1 1 0"/>
                  <body name="finger_left" pos="0 0 0.03" gravcomp="1">
                    <joint name="finger_left" type="slide" axis="0 1 0" range="0 0.045"
                          armature="0.001" damping="2"/>
                    <geom name="finger_left_geom" type="box" pos="0 0.0065 0.03" size="0.012 0.006 0.03"
                          mass="0.03"
                          friction="1.0 0.005 0.0001" condim="4" rgba="0.2 0.2 0.2 1"/>
                    <geom name="tip_left_geom" type="box" pos="0 0.0075 0.0605" size="0.012 0.005 0.0015"
                          mass="0.002"
                          friction="0.1 0.005 0.0001" condim="3" rgba="0.75 0.75 0.78 1"/>
                    <site name="tip_touch_left" type="box" pos="0 0.0065 0.06" size="0.014 0.008 0.004"
                          rgba="1 0 0 0"/>
                    <site name="pad_touch_left" type="box" pos="0 0 0.035" size="0.014 0.0015 0.03"
                          rgba="0 0 1 0"/>
                  </body>
                  <body name="finger_right" pos="0 0 0.03" gravcomp="1">
                    <joint name="finger_right" type="slide" axis="0 -1 0" range="0 0.045" armature="0.001"
                           damping="2"/>
                    <geom name="finger_right_geom" type="box" pos="0 -0.0065 0.03" size="0.012 0.006 0.03"
                          mass="0.03" friction="1.0 0.005 0.0001" condim="4" rgba="0.2 0.2 0.2 1"/>
                    <geom name="tip_right_geom" type="box" pos="0 -0.0075 0.0605" size="0.012 0.005 0.0015"
                          mass="0.002" friction="0.1 0.005 0.0001" condim="3" rgba="0.75 0.75 0.78 1"/>
                    <site name="tip_touch_right" type="box" pos="0 -0.0065 0.06" size="0.014 0.008 0.004"
                          rgba="1 0 0 0"/>
                    <site name="pad_touch_right" type="box" pos="0 0 0.035" size="0.014 0.0015 0.03"
                          rgba="0 0 1 0"/>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>"""


def build_mjcf(scenario: Scenario, timestep: float, width: int, height: int) -> str:
    """The MJCF XML of `scenario` with the given physics timestep and offscreen frame size.

    No light casts a shadow, so the renderer gets no shadow map (`shadowsize="0"`: the default
    4096² map took 50 ms of software GL a scene to allocate, for the same pixels)."""
    objects = "".join(_object_body(spec) for spec in scenario.objects)
    pairs = "\n    ".join(_finger_pairs(spec) for spec in scenario.objects)
    xyaxes = camera_xyaxes(CAMERA_POS, CAMERA_TARGET)
    cam_pos = " ".join(f"{v:g}" for v in CAMERA_POS)
    return f"""<mujoco model="matcha_world_seed{scenario.seed}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{timestep:g}" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual>
    <global offwidth="{max(width, 640)}" offheight="{max(height, 480)}"/>
    <quality offsamples="0" shadowsize="0"/>
  </visual>
  <default>
    <joint armature="0.01" damping="0.5"/>
    <geom condim="3" friction="0.8 0.005 0.0001" solref="0.004 1"/>
    <default class="arm"><geom rgba="0.62 0.62 0.68 1" contype="1" conaffinity="1"/></default>
  </default>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1=".92 .92 .92" rgb2=".82 .82 .82"
          width="64" height="64"/>
    <material name="table" texture="grid" texrepeat="8 8"/>
  </asset>
  <worldbody>
    <light pos="0.5 0 1.5" dir="0 0 -1" diffuse="0.75 0.75 0.75" castshadow="false"/>
    <light pos="1.3 0.4 1.0" dir="-1 -0.3 -0.8" diffuse="0.35 0.35 0.35" castshadow="false"/>
    <geom name="table" type="box" pos="0.35 0 -0.02" size="0.55 0.6 0.02" material="table"/>
    <camera name="{CAMERA}" pos="{cam_pos}" xyaxes="{xyaxes}" fovy="45"/>
    {_container()}
    {ARM}
    {objects}
  </worldbody>
  <contact>
    {pairs}
    <exclude body1="finger_left" body2="finger_right"/>
    <exclude body1="base_link" body2="link1"/>
    <exclude body1="base_link" body2="link2"/>
    <exclude body1="link4" body2="link6"/>
  </contact>
  <equality>
    <joint joint1="finger_right" joint2="finger_left" polycoef="0 1 0 0 0"/>
  </equality>
  <actuator>
    <position name="joint1" joint="joint1" kp="1500" dampratio="1" forcerange="-80 80"/>
    <position name="joint2" joint="joint2" kp="1500" dampratio="1" forcerange="-80 80"/>
    <position name="joint3" joint="joint3" kp="1500" dampratio="1" forcerange="-60 60"/>
    <position name="joint4" joint="joint4" kp="400" dampratio="1" forcerange="-20 20"/>
    <position name="joint5" joint="joint5" kp="400" dampratio="1" forcerange="-20 20"/>
    <position name="joint6" joint="joint6" kp="400" dampratio="1" forcerange="-20 20"/>
    <position name="gripper" joint="finger_left" kp="600" dampratio="1" forcerange="-12 12"
          ctrlrange="0 0.045"/>
  </actuator>
  <sensor>
    <force name="wrist_force" site="ft_site"/>
    <torque name="wrist_torque" site="ft_site"/>
    <touch name="tip_touch_left" site="tip_touch_left"/>
    <touch name="tip_touch_right" site="tip_touch_right"/>
    <touch name="pad_touch_left" site="pad_touch_left"/>
    <touch name="pad_touch_right" site="pad_touch_right"/>
  </sensor>
</mujoco>
"""

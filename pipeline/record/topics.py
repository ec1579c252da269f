"""The topic table of the episode record, and the names of its metadata records and attachments.

Three encodings share one file, each chosen for what Rerun 0.41 shows natively:
- ROS 2 (`cdr` messages, `ros2msg` schemas, pipeline.record.cdr): joint states, transforms, the
  URDF, wrench, touch, weight, per-skill readings and the recording each knock played;
- foxglove protobuf (pipeline.record.foxglove): the chat as `foxglove.Log` (Rerun: TextLog),
  camera frames and the spectrogram as `foxglove.RawImage` (Rerun: Image), the impact audio as
  `foxglove.RawAudio`;
- JSON with a JSON schema: the full LLM request/response on `/llm`.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Topic:
    """One row of the topic table: where a message goes, its schema and its message encoding."""

    name: str
    schema: str
    encoding: str  # "cdr", "protobuf" or "json"


TOPIC_CHAT = "/chat"
TOPIC_LLM = "/llm"
TOPIC_JOINT_STATES = "/joint_states"
TOPIC_TF = "/tf"
TOPIC_TF_STATIC = "/tf_static"
TOPIC_ROBOT_DESCRIPTION = "/robot_description"
TOPIC_CAMERA_PREFIX = "/camera/"  # + camera name, e.g. /camera/scene_cam
TOPIC_AUDIO = "/audio/impact"
TOPIC_SPECTROGRAM = "/audio/spectrogram"
TOPIC_RECORDING = "/audio/recording"  # which recorded clip each knock played
TOPIC_WRENCH = "/wrist/wrench"
TOPIC_TOUCH = "/fingertip/touch"
TOPIC_WEIGHT = "/weight"
TOPIC_READINGS_PREFIX = "/skills/"  # + skill name: one SkillReadings message per skill executed

LLM_SCHEMA_NAME = "matcha.LLMCall"

CHAT = Topic(TOPIC_CHAT, "foxglove.Log", "protobuf")
LLM = Topic(TOPIC_LLM, LLM_SCHEMA_NAME, "json")
JOINT_STATES = Topic(TOPIC_JOINT_STATES, "sensor_msgs/msg/JointState", "cdr")
TF = Topic(TOPIC_TF, "tf2_msgs/msg/TFMessage", "cdr")
TF_STATIC = Topic(TOPIC_TF_STATIC, "tf2_msgs/msg/TFMessage", "cdr")
ROBOT_DESCRIPTION = Topic(TOPIC_ROBOT_DESCRIPTION, "std_msgs/msg/String", "cdr")
AUDIO = Topic(TOPIC_AUDIO, "foxglove.RawAudio", "protobuf")
SPECTROGRAM = Topic(TOPIC_SPECTROGRAM, "foxglove.RawImage", "protobuf")
RECORDING = Topic(TOPIC_RECORDING, "matcha_msgs/msg/KnockRecording", "cdr")
WRENCH = Topic(TOPIC_WRENCH, "geometry_msgs/msg/WrenchStamped", "cdr")
TOUCH = Topic(TOPIC_TOUCH, "matcha_msgs/msg/Touch", "cdr")
WEIGHT = Topic(TOPIC_WEIGHT, "matcha_msgs/msg/Weight", "cdr")


def camera_topic(camera: str) -> Topic:
    """The topic of one camera's RGB frames."""
    return Topic(TOPIC_CAMERA_PREFIX + camera, "foxglove.RawImage", "protobuf")


def readings_topic(skill: str) -> Topic:
    """The topic of one skill's SkillReadings messages."""
    return Topic(TOPIC_READINGS_PREFIX + skill, "matcha_msgs/msg/SkillReadings", "cdr")


# ---- metadata records and attachments ------------------------------------------------------
META_EPISODE = "episode"
META_PARAMETERS = "parameters"
META_SCENE = "scene"
META_GROUND_TRUTH = "ground_truth"
META_OUTCOME = "outcome"
ATTACHMENT_MJCF = "scene.xml"
ATTACHMENT_PROMPT = "prompt.txt"

"""Message schemas of the episode record: ROS 2 .msg definitions, the /llm JSON schema, and the
protobuf schema data of the foxglove messages (topics and encodings: pipeline.record.topics)."""

from __future__ import annotations

import json

from foxglove_schemas_protobuf.Log_pb2 import Log
from foxglove_schemas_protobuf.RawAudio_pb2 import RawAudio
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage
from google.protobuf import descriptor_pb2
from google.protobuf.descriptor import Descriptor, FileDescriptor

from pipeline.record.topics import LLM_SCHEMA_NAME, Topic

# ---- ROS 2 message definitions (concatenated .msg text, as rosbag2 stores them) ----------
_SEP = "\n" + "=" * 80 + "\n"
_TIME = "MSG: builtin_interfaces/Time\nint32 sec\nuint32 nanosec"
_HEADER = "MSG: std_msgs/Header\nbuiltin_interfaces/Time stamp\nstring frame_id"
_VECTOR3 = "MSG: geometry_msgs/Vector3\nfloat64 x\nfloat64 y\nfloat64 z"
_QUATERNION = "MSG: geometry_msgs/Quaternion\nfloat64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1"
_TRANSFORM = "MSG: geometry_msgs/Transform\nVector3 translation\nQuaternion rotation"
_TRANSFORM_STAMPED = (
    "MSG: geometry_msgs/TransformStamped\nstd_msgs/Header header\nstring child_frame_id\nTransform transform"
)
_WRENCH = "MSG: geometry_msgs/Wrench\nVector3 force\nVector3 torque"


def _join(main: str, *dependencies: str) -> str:
    return main + "".join(_SEP + dependency for dependency in dependencies)


ROS2_SCHEMAS: dict[str, str] = {
    "sensor_msgs/msg/JointState": _join(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\nfloat64[] effort",
        _HEADER,
        _TIME,
    ),
    "tf2_msgs/msg/TFMessage": _join(
        "geometry_msgs/TransformStamped[] transforms",
        _TRANSFORM_STAMPED,
        _HEADER,
        _TIME,
        _TRANSFORM,
        _VECTOR3,
        _QUATERNION,
    ),
    "std_msgs/msg/String": "string data",
    "geometry_msgs/msg/WrenchStamped": _join(
        "std_msgs/Header header\nWrench wrench", _HEADER, _TIME, _WRENCH, _VECTOR3
    ),
    # project messages (Rerun keeps them as queryable structs; `matcha browse` plots them)
    "matcha_msgs/msg/Touch": _join("std_msgs/Header header\nstring[] name\nfloat64[] value", _HEADER, _TIME),
    "matcha_msgs/msg/Weight": _join(
        "std_msgs/Header header\nstring object_id\nfloat64 mass_g", _HEADER, _TIME
    ),
    "matcha_msgs/msg/KnockRecording": _join(
        "std_msgs/Header header\nstring object_id\nstring clip_id\nstring source\nstring path\n"
        "string sha256\nfloat64 crop_start_s\nfloat64 gain",
        _HEADER,
        _TIME,
    ),
    "matcha_msgs/msg/SkillReadings": _join(
        "std_msgs/Header header\nstring skill\nstring object_id\nbool motion_ok\nstring failure\n"
        "int8 in_container\nfloat64 t_start\nfloat64 t_end\nstring[] name\nfloat64[] value",
        _HEADER,
        _TIME,
    ),
}

# ---- JSON schema of /llm --------------------------------------------------------------------
LLM_JSON_SCHEMA = json.dumps(
    {
        "type": "object",
        "title": LLM_SCHEMA_NAME,
        "properties": {
            "backend": {"type": "string"},
            "model": {"type": "string"},
            "prompt": {"type": ["string", "array"]},
            "parameters": {"type": "object"},
            "response": {"type": "string"},
            "latency_s": {"type": "number"},
            "prompt_tokens": {"type": ["integer", "null"]},
            "completion_tokens": {"type": ["integer", "null"]},
            "cached": {"type": "boolean"},
            "sim_time": {"type": "number"},
        },
    }
)


def protobuf_schema_data(descriptor: Descriptor) -> bytes:
    """The serialized FileDescriptorSet of a protobuf message type and everything it imports.

    This is the `protobuf` schema encoding of the MCAP spec: readers (Rerun, Foxglove, mcap
    tooling) rebuild the message type from it without the generated code.
    """
    files = descriptor_pb2.FileDescriptorSet()
    seen: set[str] = set()

    def add(file: FileDescriptor) -> None:
        if file.name in seen:
            return
        seen.add(file.name)
        for dependency in file.dependencies:
            add(dependency)
        file.CopyToProto(files.file.add())

    add(descriptor.file)
    return files.SerializeToString()


_PROTOBUF_MESSAGES: dict[str, Descriptor] = {
    message.DESCRIPTOR.full_name: message.DESCRIPTOR for message in (Log, RawAudio, RawImage)
}
JSON_SCHEMAS = {LLM_SCHEMA_NAME: LLM_JSON_SCHEMA}
_SCHEMA_ENCODINGS = {"cdr": "ros2msg", "protobuf": "protobuf", "json": "jsonschema"}


def schema_record(topic: Topic) -> tuple[str, bytes]:
    """The MCAP schema encoding and schema data of a topic's messages."""
    if topic.encoding == "cdr":
        data = ROS2_SCHEMAS[topic.schema].encode()
    elif topic.encoding == "protobuf":
        data = protobuf_schema_data(_PROTOBUF_MESSAGES[topic.schema])
    else:
        data = JSON_SCHEMAS[topic.schema].encode()
    return _SCHEMA_ENCODINGS[topic.encoding], data

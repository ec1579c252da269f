"""The metadata records of an episode file, written by the recorder and read by the index.

Every record is a flat {name: text} map (MCAP metadata): strings as they are, everything else
as JSON. `episode` identifies the episode and carries the clock origin of the file
(`start_time_ns`, see pipeline.record.writer), `parameters` the flattened params.yaml, `scene`
what the agent is shown, `ground_truth` the hidden physics, `outcome` how the episode ended.
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from pipeline.record.topics import META_EPISODE
from pipeline.types import EndReason, EpisodeMetadata, EpisodeOutcome, Scene

START_TIME_KEY = "start_time_ns"  # in the episode record: wall clock (ns since 1970) at sim time 0
_SECRET_KEY = re.compile(r"api[_-]?key|authorization|secret|password|bearer|access[_-]?token", re.IGNORECASE)


def to_text(value: Any) -> str:
    """A metadata value as text: strings unchanged, everything else as JSON."""
    if isinstance(value, str):
        return value
    return _ENCODER.encode(value)


def json_default(value: Any) -> Any:
    """JSON for the numpy values and paths that records and /llm payloads may hold."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"cannot record a value of type {type(value).__name__} as JSON")


# built once (json.dumps with options builds an encoder per call)
_ENCODER = json.JSONEncoder(sort_keys=True, default=json_default)


def without_secrets(value: Any) -> Any:
    """`value` with every mapping entry whose key names a credential removed (recursively)."""
    if isinstance(value, dict):
        return {k: without_secrets(v) for k, v in value.items() if not _SECRET_KEY.search(str(k))}
    if isinstance(value, list | tuple):
        return [without_secrets(v) for v in value]
    return value


def flatten(mapping: dict[str, Any], prefix: str = "") -> dict[str, str]:
    """Nested parameters → {'section.key': text}; lists and scalars as JSON text."""
    flat: dict[str, str] = {}
    for key, value in mapping.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and value:
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = to_text(value)
    return flat


def parameters_record(params: dict[str, Any]) -> dict[str, str]:
    """The 'parameters' record: the nested parameters flattened, without any credential (a
    dotted name holds the names of all its sections, so one check per name suffices)."""
    return {name: text for name, text in flatten(params).items() if not _SECRET_KEY.search(name)}


# the EpisodeMetadata fields that have records of their own (an attachment, the parameters record)
_KEPT_APART = ("prompt", "params")
_INTEGER_FIELDS = ("seed", "objects")


def episode_record(episode: EpisodeMetadata, start_time_ns: int) -> dict[str, str]:
    """The 'episode' record: the episode's identity fields (no prompt, no parameters, no secrets)."""
    fields = {
        f.name: getattr(episode, f.name) for f in dataclasses.fields(episode) if f.name not in _KEPT_APART
    }
    record = {key: to_text(value) for key, value in without_secrets(fields).items() if value is not None}
    record[START_TIME_KEY] = str(start_time_ns)
    return record


def parse_episode(record: dict[str, str], prompt: str = "") -> EpisodeMetadata:
    """The EpisodeMetadata an 'episode' record (and the prompt attachment) says; a field the file
    lacks (written before it existed) takes its default."""
    known = {f.name for f in dataclasses.fields(EpisodeMetadata)} - set(_KEPT_APART)
    values: dict[str, Any] = {key: text for key, text in record.items() if key in known}
    for key in _INTEGER_FIELDS:
        if key in values:
            values[key] = int(json_field(record, key, 0))
    for key in ("episode_id", "setting", "protocol", "agent", "model", "sound_mode", "instruction"):
        values.setdefault(key, "")
    values.setdefault("seed", -1)
    return EpisodeMetadata(**values, prompt=prompt)


def parse_outcome(record: dict[str, str]) -> EpisodeOutcome:
    """The EpisodeOutcome an 'outcome' record says (an invalid field is an error naming it)."""
    lines = json_field(record, "command_lines", None)  # absent from recordings made before it was counted
    return EpisodeOutcome(
        success=bool(json_field(record, "success", False)),
        complete=bool(json_field(record, "complete", False)),
        rounds=int(json_field(record, "rounds", 0)),
        invalid_commands=int(json_field(record, "invalid_commands", 0)),
        command_lines=None if lines is None else int(lines),
        actions={str(k): int(v) for k, v in json_field(record, "actions", {}).items()},
        target=record.get("target", ""),
        picked=record.get("picked"),
        end_reason=EndReason(record.get("end_reason", EndReason.ERROR)),
        explanation=record.get("explanation"),
        error=record.get("error"),
        sim_duration_s=float(json_field(record, "sim_duration_s", 0.0)),
        wall_duration_s=float(json_field(record, "wall_duration_s", float("nan"))),
    )


def scene_record(scene: Scene) -> dict[str, str]:
    """The 'scene' record: what the agent is shown, plus the target."""
    objects = [
        {
            "object_id": o.object_id,
            "name": o.name,
            "colour": o.colour,
            "shape": o.shape,
            "position": list(o.position),
        }
        for o in scene.objects
    ]
    return {
        "seed": str(scene.seed),
        "instruction": scene.instruction,
        "target_id": scene.target_id,
        "target": scene.by_id(scene.target_id).name,
        "target_material": scene.target_material,
        "names": to_text(scene.names),
        "objects": to_text(objects),
    }


def ground_truth_record(scene: Scene) -> dict[str, str]:
    """The 'ground_truth' record: hidden physical truth per object, in scene order."""
    record = {
        "materials": to_text([o.truth.material for o in scene.objects]),
        "masses_kg": to_text([o.truth.mass_kg for o in scene.objects]),
    }
    for obj in scene.objects:
        record[obj.object_id] = to_text(vars(obj.truth))
    return record


def outcome_record(outcome: EpisodeOutcome, llm_totals: dict[str, float]) -> dict[str, str]:
    """The 'outcome' record: the EpisodeOutcome's fields and the episode's LLM totals."""
    record = {
        "success": outcome.success,
        "complete": outcome.complete,
        "rounds": outcome.rounds,
        "invalid_commands": outcome.invalid_commands,
        "command_lines": outcome.command_lines,
        "actions": outcome.actions,
        "target": outcome.target,
        "picked": outcome.picked,
        "end_reason": outcome.end_reason,
        "explanation": outcome.explanation,
        "error": outcome.error,
        "sim_duration_s": outcome.sim_duration_s,
        "wall_duration_s": outcome.wall_duration_s,
        **llm_totals,
    }
    return {key: to_text(value) for key, value in record.items() if value is not None}


def json_field(record: dict[str, str], key: str, default: Any) -> Any:
    """A JSON field of a record (`default` when absent); invalid JSON is an error naming the field."""
    text = record.get(key)
    if text is None:
        return default
    try:
        return json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"metadata field {key!r} is not valid JSON: {text[:80]!r}") from error


def start_time_ns(metadata: dict[str, dict[str, str]]) -> int:
    """The clock origin of a file's log times: 0 for a file without an episode record (it has no
    messages) and for files of recorder version 1, whose log times were simulation time."""
    episode = metadata.get(META_EPISODE)
    if episode is None:
        return 0
    return int(json_field(episode, START_TIME_KEY, 0))

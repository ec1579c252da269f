"""Which episode to run, and the names its recording goes by."""

from __future__ import annotations

import re
from dataclasses import dataclass

from pipeline.agent.spec import AgentSpec, parse_agent_spec
from pipeline.types import EpisodeId, Protocol, SoundMode

_UNSAFE = re.compile(r"[^A-Za-z0-9._+-]")


def safe_name(agent: str) -> str:
    """An agent spec as a file and folder name: every character outside [A-Za-z0-9._+-] becomes '_'.

    'openai:gpt-4o-mini' → 'openai_gpt-4o-mini', 'gguf:/models/m.gguf' → 'gguf__models_m.gguf'
    (Windows, object stores and shells choke on ':' and '/'); the spec itself stays in the metadata.
    """
    return _UNSAFE.sub("_", agent.strip())


def setting_name(protocol: Protocol | str, agent: AgentSpec | str, sound_mode: SoundMode | str) -> str:
    """The name of a setting (protocol × agent × sound mode): its folder and its rows in the report."""
    return f"{Protocol(protocol)}-{safe_name(str(agent))}-{SoundMode(sound_mode)}"


def episode_id(setting: str, seed: int) -> EpisodeId:
    """The id of one episode of a setting; the recording is `<episode id>.mcap`."""
    return EpisodeId(f"{setting}-s{seed}")


@dataclass(frozen=True)
class EpisodeSpec:
    """Which episode to run: agent (a spec string is parsed here, once), sound description mode,
    seed and protocol."""

    agent: AgentSpec
    sound_mode: SoundMode
    seed: int
    protocol: Protocol = Protocol.PAPER

    def __post_init__(self) -> None:
        if not isinstance(self.agent, AgentSpec):
            object.__setattr__(self, "agent", parse_agent_spec(str(self.agent)))
        object.__setattr__(self, "sound_mode", SoundMode(self.sound_mode))
        object.__setattr__(self, "protocol", Protocol(self.protocol))
        if self.seed < 0:
            raise ValueError(f"seed must not be negative, got {self.seed}")

    @property
    def setting(self) -> str:
        return setting_name(self.protocol, self.agent, self.sound_mode)

    @property
    def episode_id(self) -> EpisodeId:
        return episode_id(self.setting, self.seed)

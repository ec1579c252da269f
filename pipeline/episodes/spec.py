"""Which episode to run, and the names its recording goes by."""

from __future__ import annotations

from dataclasses import dataclass

from pipeline.types import EpisodeId, SoundMode


def setting_name(agent: str, sound_mode: SoundMode | str) -> str:
    """The name of a setting (agent × sound mode): its output folder and its rows in the report."""
    return f"{agent}-{SoundMode(sound_mode)}"


def episode_id(setting: str, seed: int) -> EpisodeId:
    """The id of one episode of a setting; the recording is `<episode id>.mcap`."""
    return EpisodeId(f"{setting}-s{seed}")


@dataclass(frozen=True)
class EpisodeSpec:
    """Which episode to run: agent spec, sound description mode and seed."""

    agent: str
    sound_mode: SoundMode
    seed: int

    def __post_init__(self) -> None:
        object.__setattr__(self, "sound_mode", SoundMode(self.sound_mode))
        if self.seed < 0:
            raise ValueError(f"seed must not be negative, got {self.seed}")

    @property
    def setting(self) -> str:
        return setting_name(self.agent, self.sound_mode)

    @property
    def episode_id(self) -> EpisodeId:
        return episode_id(self.setting, self.seed)

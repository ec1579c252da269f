"""The task as a Gymnasium environment (`matcha/ChatTabletop-v0`, registered on import) and a
wrapper that records any agent's episodes as the pipeline's MCAP files.

    import gymnasium
    import pipeline.gym  # or gymnasium.make("pipeline.gym:matcha/ChatTabletop-v0", ...)

    env = gymnasium.make("matcha/ChatTabletop-v0", protocol="paper", sound_mode="distinct")
    env = pipeline.gym.RecordEpisode(env, "runs/mine", agent="mine")
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from pipeline.gym.env import ChatTabletopEnv
from pipeline.gym.record import RecordEpisode

ENV_ID = "matcha/ChatTabletop-v0"

if ENV_ID not in registry:
    register(id=ENV_ID, entry_point="pipeline.gym.env:ChatTabletopEnv")

__all__ = ["ENV_ID", "ChatTabletopEnv", "RecordEpisode"]

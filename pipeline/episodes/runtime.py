"""What one process keeps alive across episodes: the world, the perception models and the agents."""

from __future__ import annotations

from pathlib import Path

from pipeline.agent.base import Agent
from pipeline.agent.spec import build_agent
from pipeline.params import Params
from pipeline.paths import DATASET_DIR, PERCEPTION_CALIBRATION, SOUND_MODEL
from pipeline.perception.perceiver import Perceiver
from pipeline.types import Protocol, SoundMode
from pipeline.world.world import World


class EpisodeRuntime:
    """Builds the expensive parts once (MuJoCo world, calibration, sound model, clips, agents)."""

    def __init__(self, params: Params, *, render: bool = True, root: str | Path = ".") -> None:
        self.params = params
        self.render = render
        self.root = Path(root)
        self._world: World | None = None
        self._perceiver: Perceiver | None = None
        self._agents: dict[tuple[str, Protocol], Agent] = {}

    @property
    def world(self) -> World:
        """The MuJoCo world (built on first use)."""
        if self._world is None:
            self._world = World(self.params.world, render=self.render)
        return self._world

    def perceiver(self, sound_mode: SoundMode, seed: int, protocol: Protocol) -> Perceiver:
        """A perceiver for this protocol, description mode and episode seed; the calibration, the
        sound model and the clips are loaded once and shared."""
        weight_mode = self.params.agent.weight_mode
        if self._perceiver is None:
            self._perceiver = Perceiver(
                self.root / PERCEPTION_CALIBRATION,
                self.root / SOUND_MODEL,
                self.root / DATASET_DIR,
                sound_mode=sound_mode,
                weight_mode=weight_mode,
                seed=seed,
                protocol=protocol,
            )
        loaded = self._perceiver
        return Perceiver.from_parts(
            loaded.calibration, loaded.classifier, loaded.sounds, sound_mode, weight_mode, seed, protocol
        )

    def agent(self, spec: str, protocol: Protocol) -> Agent:
        """The agent for `spec` under `protocol` (built once; `start` resets it per episode)."""
        key = (spec, Protocol(protocol))
        if key not in self._agents:
            self._agents[key] = build_agent(
                spec,
                self.params.agent,
                protocol=key[1],
                likelihood_path=self.root / PERCEPTION_CALIBRATION,
            )
        return self._agents[key]

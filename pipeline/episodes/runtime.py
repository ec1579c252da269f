"""What one process keeps alive across episodes: the world, the perception models, the protocols
and the agents."""

from __future__ import annotations

from functools import cached_property
from pathlib import Path

from pipeline.agent.base import Agent
from pipeline.agent.spec import AgentSpec, build_agent
from pipeline.params import Params
from pipeline.paths import PERCEPTION_CALIBRATION
from pipeline.perception.perceiver import Perceiver, PerceptionModels
from pipeline.protocols import ProtocolRules, protocol_rules
from pipeline.types import ClipPool, Protocol, SoundMode
from pipeline.world.world import World


class EpisodeRuntime:
    """Builds the expensive parts once: the MuJoCo world, the perception models of clip `pool`, each
    protocol and each agent (all on first use, so a process loads only what its episodes need)."""

    def __init__(
        self,
        params: Params,
        *,
        render: bool = True,
        root: str | Path = ".",
        pool: ClipPool = ClipPool.EVALUATION,
    ) -> None:
        self.params = params
        self.render = render
        self.root = Path(root)
        self.pool = ClipPool(pool)
        self._protocols: dict[Protocol, ProtocolRules] = {}
        self._agents: dict[tuple[AgentSpec, Protocol], Agent] = {}

    @cached_property
    def world(self) -> World:
        """The MuJoCo world."""
        return World(self.params.world, render=self.render)

    @cached_property
    def models(self) -> PerceptionModels:
        """The calibration, the sound model and the clips of this runtime's pool."""
        return PerceptionModels.load(self.root, self.pool)

    def protocol(self, name: Protocol) -> ProtocolRules:
        """The protocol `name` with this run's parameters."""
        name = Protocol(name)
        if name not in self._protocols:
            self._protocols[name] = protocol_rules(name, self.params.protocols)
        return self._protocols[name]

    def perceiver(self, protocol: ProtocolRules, sound_mode: SoundMode, seed: int) -> Perceiver:
        """The perceiver of one episode (cheap: the models are shared)."""
        return Perceiver(self.models, protocol.sentences, protocol.description_context(seed, sound_mode))

    def agent(self, spec: AgentSpec, protocol: ProtocolRules) -> Agent:
        """The agent for `spec` under `protocol` (built once; `start` resets it per episode)."""
        key = (spec, protocol.name)
        if key not in self._agents:
            setup = protocol.agent_setup(self.params.agent, self.root / PERCEPTION_CALIBRATION)
            self._agents[key] = build_agent(spec, setup)
        return self._agents[key]

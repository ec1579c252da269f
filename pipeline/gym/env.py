"""`matcha/ChatTabletop-v0`: the task as a Gymnasium environment, one agent line per step.

The environment drives the same episode as `matcha episode`: `reset` sets it up with
`pipeline.episodes.episode.start_episode` (scene, metadata, perceiver, the protocol's chat session),
every `step` hands the line to that session (`ChatSession.step`: the protocol's command rules, the
skill in MuJoCo, the sentence), and the outcome is the episode's own (`LiveEpisode.outcome`). So
the same seed and the same lines give the same transcript as `matcha episode --agent replay:<file>`.

An action is the agent's text, at most `ACTION_MAX_CHARACTERS` (a longer one, or a longer
explanation, is a ValueError before anything runs: so every reply quoting it stays inside the
observation space, and the prompts grow by at most one action and its reply per step); the
protocol reads its line from it (`ChatRules.answer_line`, as it reads an LLM's completion). Reward
is 1 on the step whose pick puts the target in the container, else 0. `terminated`: the episode
ended by a pick (forced or not) or, under the extended protocol, by too many rejected commands;
`truncated`: the protocol's round limit.

The explanation. Once a step has ended the episode, its observation text holds the protocol's
closing question (the extended protocol asks one; the paper's "Explain why." is the pick's
feedback), and `env.unwrapped.explain(text)` records the agent's answer and returns the outcome.
Explaining is optional: the next `reset` or `close` ends the episode without one. An episode left
before it ended (reset or close mid-way) is recorded as incomplete.
"""

from __future__ import annotations

import dataclasses
import numbers
from pathlib import Path
from typing import Any, ClassVar

import gymnasium
import numpy as np

from pipeline.agent.observers import FanOut, NullObserver
from pipeline.agent.rules import chat_turns
from pipeline.agent.spec import EXTERNAL_KIND, parse_agent_spec
from pipeline.episodes.episode import AgentIdentity, LiveEpisode, code_version, start_episode
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec
from pipeline.gym.spaces import ACTION_MAX_CHARACTERS, AnyText, ObservationLayout
from pipeline.params import Params, load_params
from pipeline.printable import excerpt
from pipeline.types import (
    ClipPool,
    EndReason,
    EpisodeObserver,
    EpisodeOutcome,
    Feedback,
    Protocol,
    SkillResult,
    SoundMode,
)
from pipeline.world.scenario import OBJECT_COUNTS

MAX_SEED = 2**31  # seeds drawn by `reset()` without one lie in [0, MAX_SEED)


def _check_agent_text(text: Any, what: str) -> None:
    """A TypeError or ValueError unless `text` lies in the action space: a string of at most
    ACTION_MAX_CHARACTERS (so that every reply quoting it, and every prompt, stays bounded)."""
    if not isinstance(text, str):
        raise TypeError(f"{what} is the agent's text (str), got {type(text).__name__}")
    if len(text) > ACTION_MAX_CHARACTERS:
        raise ValueError(
            f"{what} is at most {ACTION_MAX_CHARACTERS} characters (ACTION_MAX_CHARACTERS, the action "
            f"space), got {len(text)}: nothing was done, the episode waits for a shorter one"
        )


class EpisodeAbandoned(RuntimeError):
    """The episode was left (reset or close) before it ended."""


class _LastSkill(NullObserver):
    """Keeps what the last executed skill measured and said."""

    def __init__(self) -> None:
        self.result: SkillResult | None = None
        self.feedback: Feedback | None = None

    def clear(self) -> None:
        self.result = self.feedback = None

    def on_skill(self, result: SkillResult, feedback: Feedback) -> None:
        self.result, self.feedback = result, feedback


def object_count(objects: Any) -> int:
    """The `objects` argument as a count of objects on the table; anything but a whole number among
    `OBJECT_COUNTS` (2.7, "many", True) is a ValueError naming the argument and the allowed values."""
    if isinstance(objects, numbers.Integral) and not isinstance(objects, bool) and objects in OBJECT_COUNTS:
        return int(objects)
    allowed = ", ".join(map(str, OBJECT_COUNTS))
    raise ValueError(f"objects must be one of {allowed} (a whole number), got {excerpt(repr(objects), 40)}")


class ChatTabletopEnv(gymnasium.Env[dict[str, Any], str]):
    """The Matcha tabletop under one protocol and sound mode (module docstring; spaces:
    `pipeline.gym.spaces`).

    `root` is a checkout where `dvc repro` made the models (sound model, calibration, clips);
    `params` a parameter file (relative to `root`) or a `Params` value; `objects` overrides
    `world.objects`. `agent` names who drives it in recordings (`external:<agent>`; see
    `use_agent` and `pipeline.gym.RecordEpisode`).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["rgb_array"], "render_fps": 1}

    def __init__(
        self,
        protocol: str = "paper",
        sound_mode: str = "distinct",
        objects: int | None = None,
        root: str | Path = ".",
        params: str | Path | Params = "params.yaml",
        render_mode: str | None = None,
        clip_pool: str = "evaluation",
        agent: str = "gymnasium",
    ) -> None:
        modes = self.metadata["render_modes"]
        if render_mode is not None and render_mode not in modes:
            raise ValueError(f"render_mode {render_mode!r} is not supported; modes: {', '.join(modes)}")
        self.render_mode = render_mode
        self.root = Path(root)
        loaded = params if isinstance(params, Params) else load_params(self._under_root(Path(params)))
        if objects is not None:
            world = dataclasses.replace(loaded.world, objects=object_count(objects))
            loaded = dataclasses.replace(loaded, world=world)
        self.protocol = Protocol.parse(str(protocol), "protocol")
        self.sound_mode = SoundMode.parse(str(sound_mode), "sound mode")
        pool = ClipPool.parse(str(clip_pool), "clip pool")
        self.runtime = EpisodeRuntime(loaded, render=True, root=self.root, pool=pool)
        self.rules = self.runtime.protocol(self.protocol)
        self.layout = ObservationLayout.of(loaded)
        self.action_space = AnyText(ACTION_MAX_CHARACTERS)
        self.observation_space = self.layout.space()
        self.observers: list[EpisodeObserver] = []
        self.use_agent(agent)
        self._last_skill = _LastSkill()
        self._live: LiveEpisode | None = None
        self._outcome: EpisodeOutcome | None = None  # set once the live episode's outcome was sent
        self._frame: np.ndarray | None = None
        self._closed = False

    def _under_root(self, path: Path) -> Path:
        return path if path.is_absolute() else self.root / path

    # ---- who drives it, who listens ---------------------------------------------------------
    def use_agent(
        self,
        name: str,
        *,
        model: str | None = None,
        prompt: str | None = None,
        llm_server: str | None = None,
        llm_mode: str = "",
    ) -> None:
        """Name the agent of the next episodes (`external:<name>` in recordings and settings).

        `model` is what the recording calls the model (default: `name`), `prompt` the prompt text
        the agent reads (default: the protocol's, which `info["prompt"]` hands out; "" for none),
        `llm_server` where its answers come from, `llm_mode` how it reads the prompt: `completion`
        (`info["completion_prompt"]`) or `chat` (`info["messages"]`); "" when not said.
        """
        self.agent = parse_agent_spec(f"{EXTERNAL_KIND}:{name}")
        text = self.rules.prompt.text if prompt is None else prompt
        self.identity = AgentIdentity(model or name, text, llm_server, llm_mode)

    def add_observer(self, observer: EpisodeObserver) -> None:
        """Send every event of the next episodes to `observer` too (a recorder, a printer)."""
        self.observers.append(observer)

    @property
    def episode(self) -> LiveEpisode | None:
        """The episode in progress (or just ended), if any."""
        return self._live

    # ---- Gymnasium API ---------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Start the episode of `seed` (None: a seed drawn from the environment's generator)."""
        super().reset(seed=seed)
        if options:
            raise ValueError(f"reset takes no options, got {sorted(options)}")
        self._end_live_episode()
        episode_seed = int(seed) if seed is not None else int(self.np_random.integers(MAX_SEED))
        spec = EpisodeSpec(self.agent, self.sound_mode, episode_seed, self.protocol)
        observer = FanOut(self._last_skill, *self.observers)
        self._live, self._outcome, self._frame = None, None, None
        try:
            live = start_episode(spec, self.runtime, observer, self.identity, code_version())
        except Exception as error:  # whoever saw the scene hears that the episode failed
            observer.on_end(EpisodeOutcome.incomplete(f"{type(error).__name__}: {error}"))
            raise
        self._live = live
        self._frame = live.frame.rgb
        first = live.session.transcript.turns[-1]
        observation = self.layout.observation(self.rules.chat.turn_line(first), self._frame, None, None)
        return observation, self._info(live)

    def step(self, action: str) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        """One agent line: the protocol reads and resolves it, the skill runs, the reply comes back."""
        live = self._require_running()
        _check_agent_text(action, "an action")
        session = live.session
        line = self.rules.chat.answer_line(action)
        said = len(session.transcript.turns)
        self._last_skill.clear()
        try:
            session.step(line)
            if session.over:
                session.ask_explanation()
        except Exception as error:  # recorded as the episode's failure, then raised to the caller
            self._send_outcome(live.crashed(error))
            raise
        replies = session.transcript.turns[said + 1 :]
        result, feedback = self._last_skill.result, self._last_skill.feedback
        if result is not None and result.frames:
            self._frame = result.frames[-1].rgb
        text = "\n".join(self.rules.chat.turn_line(turn) for turn in replies)
        observation = self.layout.observation(text, self._frame, result, feedback)
        end = session.end_reason
        reward = 1.0 if session.over and session.success else 0.0
        info = self._info(live)
        info.update(
            line=line,
            skill=None if result is None else str(result.skill),
            object=None if result is None else live.scene.by_id(result.object_id).name,
            readings={} if result is None or result.readings is None else result.readings.as_dict(),
            audio_samples=0 if feedback is None or feedback.audio is None else int(np.size(feedback.audio)),
            end_reason=None if end is None else str(end),
            success=bool(session.success),
            picked=session.picked,
        )
        truncated = end is EndReason.MAX_ROUNDS
        return observation, reward, end is not None and not truncated, truncated, info

    def explain(self, text: str) -> EpisodeOutcome:
        """Answer the closing question of the ended episode with the agent's `text` (the protocol
        reads its line) and send the outcome; returns it."""
        live = self._live
        if live is None or self._outcome is not None:
            raise RuntimeError("no episode awaits an explanation: call reset() and step until it ends")
        if not live.session.over:
            raise RuntimeError(
                f"the episode is not over ({live.session.rounds} round(s) so far): explain() answers "
                "the closing question after the step that terminated or truncated it"
            )
        _check_agent_text(text, "an explanation")
        outcome = live.outcome(live.session.finish(self.rules.chat.answer_line(text)))
        self._send_outcome(outcome)
        return outcome

    def render(self) -> np.ndarray | None:
        """The scene camera after the last step (`render_mode="rgb_array"`), else None."""
        if self.render_mode != "rgb_array" or self._frame is None:
            return None
        return np.array(self._frame, copy=True)

    def close(self) -> None:
        """End the episode in progress (its outcome goes to the observers) and free the renderer."""
        if self._closed:
            return
        self._closed = True
        self._end_live_episode()
        world = self.runtime.__dict__.get("world")  # built on first use: nothing to free otherwise
        if world is not None:
            world.close()
        super().close()

    # ---- the episode's end -----------------------------------------------------------------
    def _require_running(self) -> LiveEpisode:
        live = self._live
        if live is None:
            raise RuntimeError("call reset() before step()")
        if live.session.over or self._outcome is not None:
            raise RuntimeError(
                f"the episode is over ({live.session.end_reason or 'failed'}): call reset() for the next one"
            )
        return live

    def _end_live_episode(self) -> None:
        """Send the outcome of the episode in progress: as it stands when it ended, else incomplete."""
        live = self._live
        if live is None or self._outcome is not None:
            return
        if live.session.over:
            self._send_outcome(live.outcome(live.session.result()))
        else:
            rounds = live.session.rounds
            left = EpisodeAbandoned(f"the episode was left after {rounds} round(s), before it ended")
            self._send_outcome(live.crashed(left))

    def _send_outcome(self, outcome: EpisodeOutcome) -> None:
        self._outcome = outcome
        FanOut(self._last_skill, *self.observers).on_end(outcome)

    def _info(self, live: LiveEpisode) -> dict[str, Any]:
        """What an agent may want besides the observation: the scene, and its next prompt as the
        project's LLM agents would send it (completion text or chat messages) with the protocol's
        token limit and temperature."""
        session, chat, prompt = live.session, self.rules.chat, self.rules.prompt
        transcript = session.transcript
        decoding = chat.decoding(transcript, session.over)
        return {
            "episode_id": live.spec.episode_id,
            "seed": live.spec.seed,
            "protocol": str(self.protocol),
            "sound_mode": str(self.sound_mode),
            "objects": list(transcript.names),
            "instruction": transcript.instruction,
            "target_material": transcript.target_material,
            "round": session.rounds,
            "invalid_commands": session.invalid,
            "prompt": prompt.text,
            "completion_prompt": chat.completion_prompt(prompt.text, transcript),
            "messages": prompt.chat(chat_turns(chat, transcript)),
            "max_tokens": decoding.max_tokens,
            "temperature": decoding.temperature,
            "audio_rate": self.layout.audio_rate,
        }

"""`RecordEpisode`: every episode of the environment, whoever drives it, as the MCAP file `generate` writes.

The recorder is the project's (`pipeline.record.writer.McapRecorder`), fed by the episode itself
(the environment's observers: scene and metadata, chat turns, skills with their trajectories,
frames and audio, the outcome), so `matcha index` and `matcha evaluate` score the folder like any
setting. Each file is `<folder>/<episode id>.mcap` (`<protocol>-external_<agent>-<sound mode>-s<seed>`),
written under a hidden temporary name and renamed once the episode's outcome is in; a process killed
mid-episode leaves that file, which `matcha index` counts as the episode, incomplete.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import gymnasium

from pipeline.atomic import unique_temporary_path
from pipeline.gym.env import ChatTabletopEnv
from pipeline.record.writer import McapRecorder
from pipeline.types import EpisodeMetadata, EpisodeOutcome, Feedback, LLMCall, Scene, SkillResult, Turn


class RecordEpisode(gymnasium.Wrapper):
    """Records the episodes of a `ChatTabletopEnv` into `folder`, the agent named `agent`.

    `model`, `prompt`, `llm_server` and `llm_mode` go into the recordings' metadata
    (`ChatTabletopEnv.use_agent`: the prompt defaults to the protocol's, the one `info["prompt"]`
    hands out; pass what your agent read, "" for none, and how, `completion` or `chat`, so the report
    files the row under the right table: only the official prompt read as completion text stands
    beside the paper's rows). `episode_trigger(index)`
    says which episodes (counted from 0) to record, every one by default. An existing recording of
    the same episode is an error unless `overwrite=True`.
    """

    def __init__(
        self,
        env: gymnasium.Env,
        folder: str | Path,
        agent: str,
        *,
        model: str | None = None,
        prompt: str | None = None,
        llm_server: str | None = None,
        llm_mode: str = "",
        episode_trigger: Callable[[int], bool] | None = None,
        overwrite: bool = False,
    ) -> None:
        super().__init__(env)
        base = env.unwrapped
        if not isinstance(base, ChatTabletopEnv):
            raise TypeError(f"RecordEpisode records a ChatTabletopEnv, not a {type(base).__name__}")
        base.use_agent(agent, model=model, prompt=prompt, llm_server=llm_server, llm_mode=llm_mode)
        self.folder = Path(folder)
        self.episode_trigger = episode_trigger or (lambda index: True)
        self.overwrite = overwrite
        self.episodes = 0  # episodes started so far
        self.recorded: list[Path] = []  # the files written, in order
        self._path: Path | None = None
        self._temporary: Path | None = None
        self._recorder: McapRecorder | None = None
        base.add_observer(self)

    def explain(self, text: str) -> EpisodeOutcome:
        """`ChatTabletopEnv.explain`: the agent's answer to the closing question; the file is complete."""
        return self.env.unwrapped.explain(text)

    # ---- EpisodeObserver: the base environment's events ---------------------------------------
    def on_scene(self, scene: Scene, metadata: EpisodeMetadata) -> None:
        index, self.episodes = self.episodes, self.episodes + 1
        if not self.episode_trigger(index):
            return
        path = self.folder / f"{metadata.episode_id}.mcap"
        self._refuse_to_overwrite(path, "nothing was recorded")
        self.folder.mkdir(parents=True, exist_ok=True)
        self._path, self._temporary = path, unique_temporary_path(path)
        self._recorder = McapRecorder(self._temporary)
        self._recorder.on_scene(scene, metadata)

    def on_turn(self, turn: Turn) -> None:
        if self._recorder is not None:
            self._recorder.on_turn(turn)

    def on_llm_call(self, call: LLMCall) -> None:
        if self._recorder is not None:
            self._recorder.on_llm_call(call)

    def on_skill(self, result: SkillResult, feedback: Feedback) -> None:
        if self._recorder is not None:
            self._recorder.on_skill(result, feedback)

    def on_end(self, outcome: EpisodeOutcome) -> None:
        recorder, path, temporary = self._recorder, self._path, self._temporary
        if recorder is None or path is None or temporary is None:
            return
        self._recorder = self._path = self._temporary = None
        try:
            recorder.on_end(outcome)
        finally:
            recorder.close()
        self._refuse_to_overwrite(path, f"it appeared while the episode ran; the recording is {temporary}")
        temporary.replace(path)
        self.recorded.append(path)

    def _refuse_to_overwrite(self, path: Path, what: str) -> None:
        if path.exists() and not self.overwrite:
            raise FileExistsError(
                f"{path} already exists ({what}); record into another folder or pass overwrite=True"
            )

"""The Gymnasium environment (`pipeline.gym`): Gymnasium's own checker, the transcript of
`matcha episode` byte for byte, observations against the recording, rewards and episode ends.

Real episodes (MuJoCo, the trained sound model and calibration of a calibrated repository copy)."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from helpers_audio import REPO_PARAMS

import pipeline.gym
from pipeline.export.actions import read_media
from pipeline.gym import ENV_ID, RecordEpisode
from pipeline.gym.env import object_count
from pipeline.gym.spaces import ACTION_MAX_CHARACTERS
from pipeline.params import load_params
from pipeline.printable import printable
from pipeline.protocols import protocol_rules
from pipeline.record import topics as t
from pipeline.record.foxglove import PCM_SCALE, audio_samples
from pipeline.record.reader import read_episode
from pipeline.types import Protocol

SEED = 1004
PROTOCOLS = tuple(str(protocol) for protocol in Protocol)


@pytest.fixture(scope="module")
def root(episode_models: Path) -> Path:
    return episode_models


def make(root: Path, protocol: str = "paper", **kwargs) -> gymnasium.Env:
    return gymnasium.make(
        ENV_ID,
        protocol=protocol,
        sound_mode="distinct",
        objects=3,
        root=root,
        render_mode="rgb_array",
        **kwargs,
    )


def play(env: gymnasium.Env, lines: list[str]) -> list[tuple]:
    """Step through `lines` until the episode ends; the last line left over is the explanation.
    Returns every step's (observation, reward, terminated, truncated, info)."""
    steps = []
    for line in lines[:-1]:
        steps.append(env.step(line))
        if steps[-1][2] or steps[-1][3]:
            break
    env.unwrapped.explain(lines[-1])
    return steps


def script(names: list[str]) -> list[str]:
    """Every skill, a line without a command, an unknown object and the explanation."""
    return [
        f"> robot.knock_on({names[0]})",
        "Let me think.",
        f"> robot.touch(the {names[1]})",
        f"> robot.weigh({names[2]})",
        f"> robot.touch({names[1]})",
        f"> robot.pick_up({names[1]})",
        "It felt and weighed like the material asked for.",
    ]


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_gymnasiums_checker_passes_without_a_warning(root: Path, protocol: str) -> None:
    env = make(root, protocol)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    assert [str(w.message) for w in caught if "WARN" in str(w.message)] == []
    assert env.unwrapped.spec.id == ENV_ID
    env.close()


def test_registered_on_import_and_by_module_name(root: Path) -> None:
    assert ENV_ID in gymnasium.registry
    env = gymnasium.make(f"pipeline.gym:{ENV_ID}", root=root)
    assert isinstance(env.unwrapped, pipeline.gym.ChatTabletopEnv)
    env.close()


@pytest.mark.parametrize("protocol", PROTOCOLS)
def test_the_same_seed_and_lines_give_the_transcript_of_matcha_episode(
    root: Path, tmp_path: Path, protocol: str
) -> None:
    env = RecordEpisode(make(root, protocol), tmp_path / "env", agent="replayed")
    _, info = env.reset(seed=SEED)
    lines = script(info["objects"])
    play(env, lines)
    env.close()
    turns = env.unwrapped.episode.session.transcript.turns
    replay = tmp_path / "lines.txt"
    replay.write_text("\n".join(lines) + "\n", encoding="utf-8")
    cli = tmp_path / "cli.mcap"
    command = [sys.executable, "-m", "pipeline.cli", "episode", "--agent", f"replay:{replay}"]
    command += ["--sound-mode", "distinct", "--seed", str(SEED), "--protocol", protocol, "--out", str(cli)]
    run = subprocess.run(command, cwd=root, capture_output=True, text=True, timeout=300, check=False)
    assert run.returncode == 0, run.stderr
    printed = run.stdout.splitlines()[:-1]  # the last line is the JSON summary
    turn_line = protocol_rules(protocol, load_params(root / "params.yaml").protocols).chat.turn_line
    assert printed == [printable(turn_line(turn)) for turn in turns]
    ours, theirs = (read_episode(path, topics=None) for path in (env.recorded[0], cli))
    assert [(u.round, u.speaker, u.text.encode(), u.sim_time) for u in ours.turns] == [
        (u.round, u.speaker, u.text.encode(), u.sim_time) for u in theirs.turns
    ]
    assert {u.speaker for u in ours.turns} >= {"ai", "feedback", "system", "explanation"}
    fields = ("success", "rounds", "invalid_commands", "actions", "picked", "end_reason", "explanation")
    assert ours.outcome is not None and theirs.outcome is not None
    assert [getattr(ours.outcome, f) for f in fields] == [getattr(theirs.outcome, f) for f in fields]
    assert {**theirs.message_counts, t.TOPIC_LLM: 0} == {**ours.message_counts, t.TOPIC_LLM: 0}
    skills = [topic for topic in theirs.message_counts if topic.startswith(t.TOPIC_READINGS_PREFIX)]
    assert len(skills) == 4  # the same physics: every skill's readings, to the last bit
    for topic in (*skills, t.TOPIC_WEIGHT):
        assert repr(ours.messages[topic]) == repr(theirs.messages[topic]), topic
    assert ours.metadata[t.META_EPISODE]["agent"] == "external:replayed"
    assert ours.metadata[t.META_GROUND_TRUTH] == theirs.metadata[t.META_GROUND_TRUTH]


def test_observations_carry_what_the_recording_holds(root: Path, tmp_path: Path) -> None:
    env = RecordEpisode(make(root), tmp_path, agent="observer")
    observation, info = env.reset(seed=SEED)
    assert (
        observation["text"].startswith('Human: "pick up the ') and info["objects"][0] in observation["text"]
    )
    assert observation["image"].shape == (240, 320, 3) and observation["image"].any()
    assert info["completion_prompt"].startswith(info["prompt"]) and info["max_tokens"] == 16
    assert info["messages"][0]["role"] == "system" and info["target_material"] in info["instruction"]
    assert observation in env.observation_space
    steps = play(env, script(info["objects"]))
    assert np.array_equal(env.render(), steps[-1][0]["image"])  # the camera after the last step
    env.close()
    media = read_media(read_episode(env.recorded[0]))
    executed = [step for step in steps if step[4]["skill"] is not None]
    assert [step[4]["skill"] for step in executed] == [action.skill for action in media.actions]
    assert np.array_equal(media.scene_frame, observation["image"])
    for (obs, reward, *_ends, info), action in zip(executed, media.actions, strict=True):
        assert obs in env.observation_space and reward == (1.0 if info["success"] else 0.0)
        assert obs["text"] == f"Human: {action.reply}" and info["object"] in action.line + action.reply
        assert np.array_equal(obs["image"], action.frame)
        assert np.allclose(obs["wrench"], action.wrench, rtol=1e-6) and obs["wrench_present"] == 1
        np.testing.assert_equal(info["readings"], action.readings)  # friction may be NaN
        if action.skill == "knock_on":
            heard = obs["audio"][: info["audio_samples"]]
            assert obs["audio_present"] == 1 and info["audio_samples"] == action.audio.size
            assert np.abs(heard - action.audio / PCM_SCALE).max() <= 0.5 / PCM_SCALE + 1e-7
            assert not obs["audio"][info["audio_samples"] :].any()
        else:
            assert obs["audio_present"] == 0 and not obs["audio"].any()
        assert obs["fingertip_present"] == (action.skill == "touch")
        if action.skill == "touch":
            assert obs["fingertip"][0] == np.float32(action.readings["contact_force"])
        assert obs["weight_present"] == (action.skill == "weigh")
        if action.skill == "weigh":
            assert obs["weight"][0] == np.float32(action.readings["mass_g"])
    thinking = next(step for step in steps if step[4]["skill"] is None)
    assert thinking[0]["text"] == "" and thinking[0]["wrench_present"] == 0  # the paper's: no reply
    recorded = read_episode(env.recorded[0], topics=(t.TOPIC_AUDIO,)).messages[t.TOPIC_AUDIO]
    assert np.allclose(audio_samples(recorded[0][1]), media.actions[0].audio / PCM_SCALE)


def test_a_pick_terminates_and_is_rewarded_when_the_target_lands_in_the_container(root: Path) -> None:
    env = make(root)
    rewards = []
    for seed in range(SEED, SEED + 3):
        env.reset(seed=seed)
        target = env.unwrapped.episode.target  # the hidden truth, to make the pick a success
        observation, reward, terminated, truncated, info = env.step(f"> robot.pick_up({target})")
        assert terminated and not truncated and info["end_reason"] == "picked"
        assert reward == (1.0 if info["success"] else 0.0) and observation["text"] == "Human: Explain why."
        assert info["max_tokens"] == 128  # the explanation's tokens, as the protocol gives them
        rewards.append(reward)
    assert 1.0 in rewards
    env.close()


def test_the_round_limit_truncates_and_rejections_terminate(root: Path) -> None:
    env = make(root, "paper")
    env.reset(seed=SEED)
    ends = [env.step("I am not sure yet.")[2:4] for _ in range(15)]
    assert ends == [(False, False)] * 14 + [(False, True)]
    assert env.unwrapped.explain("I ran out of rounds.").end_reason == "max_rounds"
    env.close()
    env = make(root, "extended")
    env.reset(seed=SEED)
    steps = [env.step("robot.fly(away)") for _ in range(5)]
    assert [step[2:4] for step in steps] == [(False, False)] * 4 + [(True, False)]
    assert steps[-1][4]["end_reason"] == "max_invalid" and steps[-1][1] == 0.0
    assert steps[-1][0]["text"].endswith("Explain in one sentence what you found out.")
    env.close()


def test_a_line_longer_than_the_action_space_is_refused_and_every_observation_stays_in_its_space(
    root: Path,
) -> None:
    """A 1 MiB line came back quoted in the rejection, outside the observation space, and into
    every later prompt; now it is refused before anything runs, and the longest allowed line is
    quoted within the space."""
    env = make(root, "extended")
    _, info = env.reset(seed=SEED)
    huge = "robot.fly(" + "x" * 2**20 + ")"
    with pytest.raises(ValueError, match=f"at most {ACTION_MAX_CHARACTERS} characters"):
        env.step(huge)
    assert env.unwrapped.episode.session.rounds == 0  # nothing ran
    longest = "y" * ACTION_MAX_CHARACTERS
    observation, _, terminated, _, after = env.step(longest)
    assert not terminated and longest in observation["text"]  # the rejection quotes it ...
    assert env.observation_space.contains(observation)  # ... inside the space
    grown = len(after["completion_prompt"]) - len(info["completion_prompt"])
    assert grown < 2 * ACTION_MAX_CHARACTERS + 1000  # the line, and the rejection quoting it
    while not terminated:
        observation, _, terminated, _, _ = env.step("robot.fly(away)")
        assert env.observation_space.contains(observation)
    with pytest.raises(ValueError, match="ACTION_MAX_CHARACTERS"):
        env.unwrapped.explain(huge)
    assert env.unwrapped.explain("I found nothing.").end_reason == "max_invalid"
    env.close()


def test_misuse_is_refused_with_a_clear_error(root: Path) -> None:
    env = make(root).unwrapped
    with pytest.raises(RuntimeError, match="reset"):
        env.step("> robot.touch(x)")
    env.reset(seed=SEED)
    with pytest.raises(TypeError, match="str"):
        env.step(3)
    with pytest.raises(RuntimeError, match="not over"):
        env.explain("too early")
    with pytest.raises(ValueError, match="options"):
        env.reset(seed=SEED, options={"objects": 2})
    env.reset(seed=SEED)
    env.step(f"> robot.pick_up({env.episode.target})")
    with pytest.raises(RuntimeError, match="over"):
        env.step("> robot.touch(x)")
    env.explain("done")
    with pytest.raises(RuntimeError, match="explanation"):
        env.explain("again")
    env.close()
    with (
        pytest.warns(UserWarning, match="render_mode='ansi'"),  # Gymnasium's own warning, then ours
        pytest.raises(ValueError, match="render_mode 'ansi' is not supported; modes: rgb_array"),
    ):
        gymnasium.make(ENV_ID, render_mode="ansi", root=root)
    with pytest.raises(ValueError, match="protocol 'papers'; valid: paper, extended"):
        gymnasium.make(ENV_ID, protocol="papers", root=root)
    with pytest.raises(ValueError, match="objects"):
        gymnasium.make(ENV_ID, objects=7, root=root)


@pytest.mark.parametrize("objects", [2.7, "many", True, 7])  # 2.7 was 2, "many" an int() error, True 1
def test_a_bad_object_count_is_named_with_the_allowed_values(tmp_path: Path, objects: object) -> None:
    with pytest.raises(ValueError, match=r"^objects must be one of 2, 3, 4 \(a whole number\), got "):
        gymnasium.make(ENV_ID, objects=objects, root=tmp_path, params=load_params(REPO_PARAMS))
    assert object_count(np.int64(4)) == 4  # a numpy integer is a whole number

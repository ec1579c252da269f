"""What Rerun makes of an episode file: native MCAP loading, `matcha browse --save`, `matcha show`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rerun.chunk as rc
from helpers_episodes import planner_episode, scripted_episode

from pipeline.agent.observers import EpisodeEvents
from pipeline.cli import main
from pipeline.record import rerun_view
from pipeline.record.writer import McapRecorder
from pipeline.types import Skill

pytestmark = pytest.mark.usefixtures("episode_models")  # real episodes need trained models

SEED = 3


@pytest.fixture(scope="module")
def episodes() -> list[EpisodeEvents]:
    """A real episode through all four skills, and a planner's wrong pick after a knock (the random
    planner's: under the paper protocol the sound rule picks right)."""
    return [scripted_episode(SEED), planner_episode("random", 5)]


@pytest.fixture(scope="module")
def episode_files(tmp_path_factory: pytest.TempPathFactory, episodes: list[EpisodeEvents]) -> list[Path]:
    folder = tmp_path_factory.mktemp("rerun")
    paths = []
    for k, episode in enumerate(episodes):
        path = folder / f"episode{k}.mcap"
        with McapRecorder(path) as recorder:
            episode.replay(recorder)
        paths.append(path)
    return paths


@pytest.fixture(scope="module")
def native(episode_files: list[Path]) -> rc.ChunkStore:
    return rc.McapReader(episode_files[0]).stream().collect()


def _entities(store: rc.ChunkStore) -> set[str]:
    return {chunk.entity_path for chunk in store.stream().to_chunks()}


def _column(store: rc.ChunkStore, timeline: str, entity: str, component: str) -> list:
    """Every row's value of `component` on `entity` (chunk by chunk: rows sharing a time are kept)."""
    rows: list[tuple[int, list]] = []
    for chunk in store.stream().to_chunks():
        if chunk.entity_path != entity or chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        if component not in batch.schema.names:
            continue
        times = batch.column(timeline).cast("int64").to_pylist()
        rows += [
            (t, v) for t, v in zip(times, batch.column(component).to_pylist(), strict=True) if v is not None
        ]
    return [value for _, value in sorted(rows, key=lambda row: row[0])]


def test_rerun_reads_chat_as_text_log(native: rc.ChunkStore, episodes: list[EpisodeEvents]) -> None:
    texts = [t[0] for t in _column(native, "message_log_time", "/chat", "TextLog:text")]
    assert texts == [f"{turn.speaker}: {turn.text}" for turn in episodes[0].turns]
    levels = {level[0] for level in _column(native, "message_log_time", "/chat", "TextLog:level")}
    assert levels == {"INFO"}


def test_rerun_plots_joint_states_as_scalars(native: rc.ChunkStore, episodes: list[EpisodeEvents]) -> None:
    positions = np.array(_column(native, "message_log_time", "/joint_states/position", "Scalars:scalars"))
    qpos = np.concatenate([result.trajectory.qpos for result, _ in episodes[0].skills])
    np.testing.assert_allclose(positions, qpos, atol=1e-12)


def test_rerun_shows_camera_and_spectrogram_as_images(
    native: rc.ChunkStore, episodes: list[EpisodeEvents]
) -> None:
    entities = _entities(native)
    for entity in ("/camera/scene_cam", "/audio/spectrogram"):
        assert entity in entities
        assert _column(native, "message_log_time", entity, "Image:format"), entity
    buffers = _column(native, "message_log_time", "/camera/scene_cam", "Image:buffer")
    assert len(buffers) == 1 + len(episodes[0].skills)  # the scene's frame, then one per skill
    assert bytes(buffers[0][0]) == episodes[0].scene.frame.rgb.tobytes()


def test_rerun_reads_tf_as_transforms_and_draws_the_urdf(
    native: rc.ChunkStore, episodes: list[EpisodeEvents]
) -> None:
    robot = episodes[0].scene.robot
    children = {c[0] for c in _column(native, "message_log_time", "/tf", "Transform3D:child_frame")}
    assert children == set(robot.moving)
    static = {c[0] for c in _column(native, "message_log_time", "/tf_static", "Transform3D:child_frame")}
    assert static == set(robot.parents) - robot.moving and "base_link" in static
    geometry = {e for e in _entities(native) if "/visual_geometries/" in e}
    drawn = {e.split("/visual_geometries/")[1].split("/")[0] for e in geometry}
    assert {o.object_id for o in episodes[0].scene.objects} | {"link2", "finger_left"} <= drawn


def test_browse_save_writes_an_rrd_with_the_blueprint_entities(
    episode_files: list[Path], episodes: list[EpisodeEvents], tmp_path: Path
) -> None:
    out = tmp_path / "one.rrd"
    assert main(["browse", str(episode_files[0]), "--save", str(out)]) == 0
    store = rc.RrdReader(out).store().stream().collect()
    entities = _entities(store)
    views = rerun_view.episode_views([episode_files[0]])
    assert set(rerun_view.blueprint_entities(views)) <= entities
    derived = {"/plots/wrench/force", "/plots/touch", "/plots/weight", "/plots/audio/waveform"}
    assert derived <= entities
    _, knock = episodes[0].skill(Skill.KNOCK_ON)
    waveform = _column(store, rerun_view.SIM_TIME, "/plots/audio/waveform", "Scalars:scalars")
    np.testing.assert_allclose([v[0] for v in waveform], knock.audio, atol=1 / 32767)
    chat = _column(store, rerun_view.SIM_TIME, "/chat", "TextLog:text")
    assert len(chat) == len(episodes[0].turns)  # the native entity now also plays on the sim_time timeline


def test_browse_puts_several_episodes_side_by_side(episode_files: list[Path], tmp_path: Path) -> None:
    out = tmp_path / "two.rrd"
    assert main(["browse", *map(str, episode_files), "--save", str(out)]) == 0
    store = rc.RrdReader(out).store().stream().collect()
    entities = _entities(store)
    for episode_id in (f"replay-distinct-s{SEED}", "paper-random-distinct-s5"):
        assert f"/{episode_id}/chat" in entities and f"/{episode_id}/plots/wrench/force" in entities
        frames = _column(store, rerun_view.SIM_TIME, f"/{episode_id}/tf", "Transform3D:parent_frame")
        assert {f[0] for f in frames} >= {f"{episode_id}/world", f"{episode_id}/link1"}
    views = rerun_view.episode_views(episode_files)
    assert set(rerun_view.blueprint_entities(views)) <= entities


def test_browse_without_display_needs_save_or_serve(
    episode_files: list[Path], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture
) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    assert main(["browse", str(episode_files[0])]) == 2
    assert "--save" in capsys.readouterr().err
    assert main(["browse", "missing.mcap", "--save", "x.rrd"]) == 2
    assert "missing.mcap" in capsys.readouterr().err


def test_show_prints_transcript_metadata_and_outcome(
    episode_files: list[Path], episodes: list[EpisodeEvents], capsys: pytest.CaptureFixture
) -> None:
    assert main(["show", str(episode_files[1])]) == 0
    out = capsys.readouterr().out
    rule = episodes[1]
    assert "paper-random-distinct-s5" in out and rule.turns[1].text in out and rule.turns[2].text in out
    assert "FAILURE" in out and rule.outcome.picked in out
    first = rule.scene.objects[0]
    assert first.truth.material in out and f"{1000 * first.truth.mass_kg:.0f}" in out  # the ground truth

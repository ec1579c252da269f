"""What Rerun makes of an episode file: native MCAP loading, `matcha browse --save`, `matcha show`."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rerun.chunk as rc

from pipeline.cli import main
from pipeline.record import rerun_view
from pipeline.record import synthetic as syn
from pipeline.record.writer import McapRecorder


@pytest.fixture(scope="session")
def episode_files(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """Two recorded synthetic episodes (the second a failure)."""
    folder = tmp_path_factory.mktemp("rerun")
    paths = []
    for k, changes in enumerate([{}, {"success": False, "picked": "blue block"}]):
        world, scene = syn.make_world(), syn.make_scene(seed=k)
        path = folder / f"episode{k}.mcap"
        with McapRecorder(path, world) as recorder:
            syn.play_episode(recorder, world, scene, f"bayes-distinct-s{k}", changes)
        paths.append(path)
    return paths


@pytest.fixture(scope="session")
def native(episode_files: list[Path]) -> rc.ChunkStore:
    return rc.McapReader(episode_files[0], timeline_type="duration_ns").stream().collect()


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


def test_rerun_reads_chat_as_text_log(native: rc.ChunkStore) -> None:
    texts = [t[0] for t in _column(native, "message_log_time", "/chat", "TextLog:text")]
    assert texts[0].startswith("human: pick up the glass block")
    assert "ai: > robot.knock_on(yellow block)" in texts and "feedback: It weighs 300g." in texts
    levels = {level[0] for level in _column(native, "message_log_time", "/chat", "TextLog:level")}
    assert levels == {"INFO"}


def test_rerun_plots_joint_states_as_scalars(native: rc.ChunkStore) -> None:
    positions = np.array(_column(native, "message_log_time", "/joint_states/position", "Scalars:scalars"))
    assert positions.shape == (900, 3)
    world = syn.make_world()
    first = syn.skill_result(world, "knock_on", "obj0", 0.0, 3.0, 100.0, 0)
    np.testing.assert_allclose(positions[:300], first.trajectory.qpos, atol=1e-12)


def test_rerun_shows_camera_and_spectrogram_as_images(native: rc.ChunkStore) -> None:
    entities = _entities(native)
    for entity in ("/camera/scene_cam", "/audio/spectrogram"):
        assert entity in entities
        formats = _column(native, "message_log_time", entity, "Image:format")
        assert formats, entity
    buffer = _column(native, "message_log_time", "/camera/scene_cam", "Image:buffer")[0][0]
    assert len(buffer) == 240 * 320 * 3


def test_rerun_reads_tf_as_transforms_and_draws_the_urdf(native: rc.ChunkStore) -> None:
    children = {c[0] for c in _column(native, "message_log_time", "/tf", "Transform3D:child_frame")}
    assert {"link1", "link2", "finger", "obj0", "obj1", "obj2"} <= children
    static = {c[0] for c in _column(native, "message_log_time", "/tf_static", "Transform3D:child_frame")}
    assert {"table", "base"} <= static
    geometry = {e for e in _entities(native) if "/visual_geometries/" in e}
    assert {e.split("/visual_geometries/")[1].split("/")[0] for e in geometry} >= {
        "obj0",
        "obj1",
        "table",
        "link2",
    }


def test_browse_save_writes_an_rrd_with_the_blueprint_entities(
    episode_files: list[Path], tmp_path: Path
) -> None:
    out = tmp_path / "one.rrd"
    assert main(["browse", str(episode_files[0]), "--save", str(out)]) == 0
    store = rc.RrdReader(out).store().stream().collect()
    entities = _entities(store)
    views = rerun_view.episode_views([episode_files[0]])
    assert set(rerun_view.blueprint_entities(views)) <= entities
    derived = {"/plots/wrench/force", "/plots/touch", "/plots/weight", "/plots/audio/waveform"}
    assert derived <= entities
    waveform = _column(store, rerun_view.SIM_TIME, "/plots/audio/waveform", "Scalars:scalars")
    assert len(waveform) == 8000 and max(abs(v[0]) for v in waveform) > 0.3
    chat = _column(store, rerun_view.SIM_TIME, "/chat", "TextLog:text")
    assert len(chat) == 8  # the native entity now also plays on the sim_time timeline


def test_browse_puts_several_episodes_side_by_side(episode_files: list[Path], tmp_path: Path) -> None:
    out = tmp_path / "two.rrd"
    assert main(["browse", *map(str, episode_files), "--save", str(out)]) == 0
    store = rc.RrdReader(out).store().stream().collect()
    entities = _entities(store)
    for episode_id in ("bayes-distinct-s0", "bayes-distinct-s1"):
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
    episode_files: list[Path], capsys: pytest.CaptureFixture
) -> None:
    assert main(["show", str(episode_files[1])]) == 0
    out = capsys.readouterr().out
    assert "bayes-distinct-s1" in out and "robot.knock_on(yellow block)" in out
    assert "It weighs 300g." in out and "FAILURE" in out and "blue block" in out
    assert "glass" in out and "150" in out  # ground truth table: material and mass of obj0

"""`python -m benchmarks.sound --test-seeds`: params.yaml's final model per split seed, scored on the
release's 15 test clips (a measurement only), on a tiny recipe."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from benchmarks.sound import score_seeds, seeds_summary
from benchmarks.workspace import REPO_ROOT, merge
from pipeline.audio.manifest import MANIFEST_FILE, read_manifest

TINY_RECIPE = {
    "augment": {"copies": 1},
    "train": {"epochs": 2, "ensemble": 1},
}


@pytest.fixture
def tiny_params(tmp_path: Path, shared_clips: Path, shared_test_clips: Path) -> Path:
    """params.yaml with a tiny recipe and the shared clips as absolute paths."""
    document = yaml.safe_load((REPO_ROOT / "params.yaml").read_text(encoding="utf-8"))
    audio = {"source": str(shared_clips), "test_source": str(shared_test_clips)}
    path = tmp_path / "params.yaml"
    path.write_text(yaml.safe_dump(merge(document, {"audio": audio, **TINY_RECIPE}), sort_keys=False))
    return path


def test_each_split_seed_gets_its_final_models_k_of_15_and_the_clips_it_missed(
    tiny_params: Path, tmp_path: Path, shared_test_clips: Path
) -> None:
    root = tmp_path / "bench"
    scores = score_seeds(tiny_params, [1, 2], root)

    assert [scored.seed for scored in scores] == [1, 2]
    release_test_clips = len(list(shared_test_clips.rglob("*.wav")))
    splits = []
    for scored in scores:
        manifest = read_manifest(root / f"dataset-{scored.seed}" / MANIFEST_FILE)
        test_ids = set(manifest.loc[manifest["split"] == "test", "clip_id"])
        assert scored.clips == len(test_ids) == release_test_clips == 15
        assert 0 <= scored.correct <= scored.clips
        assert len(scored.missed) == scored.clips - scored.correct
        assert {clip["clip_id"] for clip in scored.missed} <= test_ids
        assert all(clip["material"] != clip["predicted"] for clip in scored.missed)
        assert scored.wall_s > 0 and scored.cpu_s > 0
        splits.append(manifest.loc[manifest["split"] != "test"].set_index("clip_id")["split"])
    assert not splits[0].equals(splits[1]), "each split seed draws its own train and val clips"

    summary = seeds_summary(scores)
    assert summary.startswith("split seeds 1 2: ")
    for scored in scores:
        assert f"{scored.correct}/15" in summary
    assert f"min {min(s.correct for s in scores)}/15" in summary
    assert "(the paper: 14/15" in summary


def test_the_command_prints_each_seed_and_the_summary_and_takes_no_other_mode(tiny_params: Path) -> None:
    command = [sys.executable, "-m", "benchmarks.sound", "--params", str(tiny_params), "--test-seeds", "3"]
    run = subprocess.run(command, cwd=REPO_ROOT, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    lines = run.stdout.splitlines()
    assert lines[0].startswith("split seed 3: ") and "/15 test clips (" in lines[0]
    assert lines[-1].startswith("split seeds 3: ") and "(the paper: 14/15" in lines[-1]
    assert all(line.startswith("  missed test-") for line in lines[1:-1])

    both = subprocess.run([*command, "--compare"], cwd=REPO_ROOT, capture_output=True, text=True, timeout=60)
    assert both.returncode == 2 and "not allowed with argument" in both.stderr

"""`matcha generate`: record the episodes of one setting (agent × sound mode), in parallel."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

from tqdm import tqdm

from pipeline.agent.spec import agent_model_files
from pipeline.atomic import write_atomically
from pipeline.episodes.job import EpisodeWorkerFactory
from pipeline.episodes.output import episode_path, fingerprint, prepare_output
from pipeline.episodes.spec import EpisodeSpec
from pipeline.executors import make_executor
from pipeline.params import Params, as_plain
from pipeline.paths import DATASET_DIR, PERCEPTION_CALIBRATION, SOUND_MODEL

# what episodes are made from (the generate stage's deps in dvc.yaml list the same): a change
# makes a setting's recordings stale, so a re-run regenerates instead of resuming
EPISODE_PARAM_SECTIONS = ("agent", "world")
FINGERPRINT_PACKAGES = ("pipeline", "training")
SHOWN_ERRORS = 5


@dataclass(frozen=True)
class GeneratePlan:
    """The episodes of one setting to run and how: the effective `generate` options."""

    specs: list[EpisodeSpec]
    workers: int
    executor: str


def input_fingerprint(params: Params, agent_files: list[Path] | None = None) -> dict:
    """What a setting's recordings depend on: episode parameters, model files, clip manifest, code
    and the agent's own model files (`agent_files`: those of a fine-tuned agent)."""
    root = Path(__file__).resolve().parents[2]
    inputs = [SOUND_MODEL, PERCEPTION_CALIBRATION, DATASET_DIR / "clips.parquet", *(agent_files or [])]
    episode_params = {name: as_plain(params.section(name)) for name in EPISODE_PARAM_SECTIONS}
    return fingerprint(episode_params, inputs, [root / name for name in FINGERPRINT_PACKAGES])


def record_episodes(
    plan: GeneratePlan, todo: list[EpisodeSpec], params: Params, out_dir: Path, setting: str
) -> tuple[int, list[tuple[str, str]]]:
    """Run the episodes on the executor with a progress bar; write each recording as it arrives.

    Returns the number of successful episodes and (episode id, error) of the incomplete ones.
    """
    failures: list[tuple[str, str]] = []
    successes = 0
    with (
        make_executor(plan.executor, plan.workers, params.ray) as executor,
        tqdm(total=len(todo), desc=setting, unit="episode", dynamic_ncols=True, file=sys.stderr) as progress,
    ):
        for _index, result in executor.run(EpisodeWorkerFactory(params), todo):
            if result.mcap:
                write_atomically(episode_path(out_dir, result.episode_id), result.mcap)
            if result.complete:
                successes += result.success
            else:
                failures.append((result.episode_id, result.error or "unknown error"))
            progress.update(1)
            progress.set_postfix(success=successes, incomplete=len(failures), refresh=False)
    return successes, failures


def generate_setting(plan: GeneratePlan, params: Params, out_dir: Path, setting: str) -> int:
    """Record the planned episodes of one setting into `out_dir` (resuming); 1 when some are incomplete."""
    agent_files = agent_model_files(plan.specs[0].agent, params.agent) if plan.specs else []
    current = input_fingerprint(params, agent_files)
    done, notes = prepare_output(out_dir, [spec.episode_id for spec in plan.specs], current)
    for note in notes:
        print(f"matcha generate: {note}", file=sys.stderr)
    todo = [spec for spec in plan.specs if spec.episode_id not in done]
    print(
        f"{setting}: {len(plan.specs)} episodes planned, {len(plan.specs) - len(todo)} already complete, "
        f"running {len(todo)} with {plan.workers} {plan.executor} worker(s) into {out_dir}",
        file=sys.stderr,
    )
    successes, failures = record_episodes(plan, todo, params, out_dir, setting) if todo else (0, [])
    print(
        f"{setting}: {len(todo) - len(failures)} of {len(todo)} episodes complete ({successes} successful), "
        f"{len(failures)} incomplete",
        file=sys.stderr,
    )
    for episode_id, error in failures[:SHOWN_ERRORS]:
        print(f"  {episode_id}: {error}", file=sys.stderr)
    if failures:
        print(
            f"matcha generate: {len(failures)} episode(s) incomplete; run the same command again to "
            "retry them (complete episodes are kept)",
            file=sys.stderr,
        )
        return 1
    return 0

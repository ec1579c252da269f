"""`matcha generate`: record the episodes of one setting (agent × sound mode), in parallel.

Episodes whose LLM server never answered are counted in a row across the setting; after
`stop_after_failures` of them the setting stops, leaving the seeds not yet run to the next run.
One run at a time writes a folder (`pipeline.episodes.lock`); a second one refuses, naming the first.
Everything printed that came from elsewhere (errors quoting a server, file names) is `printable`.
"""

from __future__ import annotations

import sys
from contextlib import closing, nullcontext
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from pipeline.agent.spec import agent_model_files
from pipeline.atomic import write_atomically
from pipeline.episodes.episode import code_version
from pipeline.episodes.job import EpisodeWorkerFactory
from pipeline.episodes.lock import FolderBusy, LockUnusable, folder_lock
from pipeline.episodes.output import (
    OutputConflict,
    clean_partials,
    episode_path,
    fingerprint,
    partial_folder,
    prepare_output,
)
from pipeline.episodes.spec import EpisodeSpec
from pipeline.executors import make_executor
from pipeline.executors.base import Executor
from pipeline.params import Params, as_plain
from pipeline.paths import DATASET_DIR, PERCEPTION_CALIBRATION, SOUND_FOLDS, SOUND_MODEL
from pipeline.printable import printable
from pipeline.types import ClipPool, Protocol
from pipeline.world.gl import RENDERING_ENVIRONMENT

# what episodes are made from (the generate stage's deps in dvc.yaml list the same): a change
# makes a setting's recordings stale, so a re-run regenerates instead of resuming
EPISODE_PARAM_SECTIONS = ("agent", "protocols", "world")
POOL_MODELS = {ClipPool.EVALUATION: SOUND_MODEL, ClipPool.HELD_OUT: SOUND_FOLDS}
FINGERPRINT_PACKAGES = ("pipeline", "training")
SHOWN_ERRORS = 5
CONFLICT_STATUS = 2  # the output folder is not ours: nothing ran


@dataclass(frozen=True)
class GeneratePlan:
    """The episodes of one setting to run and how: the effective `generate` options."""

    specs: list[EpisodeSpec]
    workers: int
    executor: str
    stop_after_failures: int = 3  # LLM-server-down episodes in a row that stop the setting
    replace: bool = False  # move recordings that are not this setting's aside instead of refusing
    pool: ClipPool = ClipPool.EVALUATION  # the clips knocks play (demonstrations: the held-out ones)


def input_fingerprint(
    params: Params, setting: str, agent_files: list[Path] | None = None, pool: ClipPool = ClipPool.EVALUATION
) -> dict:
    """What a setting's recordings depend on: episode parameters, the sound model of the clip pool,
    calibration, clip manifest, code and the setting's own files (`agent_files`: those of a
    fine-tuned agent, the paraphrase table of a `paraphrased` setting)."""
    root = Path(__file__).resolve().parents[2]
    inputs = [POOL_MODELS[pool], PERCEPTION_CALIBRATION, DATASET_DIR / "clips.parquet", *(agent_files or [])]
    episode_params = {name: as_plain(params.section(name)) for name in EPISODE_PARAM_SECTIONS}
    return fingerprint(setting, episode_params, inputs, [root / name for name in FINGERPRINT_PACKAGES])


@dataclass
class BatchResult:
    """What a batch of episodes came to: successes, (episode id, error) of the incomplete ones,
    the episodes that ran, and whether the setting stopped early because its LLM server was down."""

    successes: int = 0
    failures: list[tuple[str, str]] = field(default_factory=list)
    ran: int = 0
    stopped: bool = False


def plan_executor(plan: GeneratePlan, params: Params) -> Executor:
    """The executor `plan` asks for, its workers set up to render."""
    return make_executor(plan.executor, plan.workers, params.ray, RENDERING_ENVIRONMENT)


def record_episodes(
    plan: GeneratePlan,
    todo: list[EpisodeSpec],
    params: Params,
    out_dir: Path,
    setting: str,
    executor: Executor | None = None,
) -> BatchResult:
    """Run the episodes on `executor` (default: a new one of the plan's) with a progress bar; write
    each recording as it arrives.

    Stops early (episodes in flight still finish) once `plan.stop_after_failures` episodes in a row
    found their LLM server down.
    """
    batch = BatchResult()
    down_in_a_row = 0
    factory = EpisodeWorkerFactory(params, partial_folder(out_dir.resolve()), code_version(), plan.pool)
    with (
        plan_executor(plan, params) if executor is None else nullcontext(executor) as executor,
        tqdm(total=len(todo), desc=setting, unit="episode", dynamic_ncols=True, file=sys.stderr) as progress,
        closing(executor.run(factory, todo)) as results,  # a stop releases the workers before the executor
    ):
        for _index, result in results:
            if result.mcap:
                write_atomically(episode_path(out_dir, result.episode_id), result.mcap)
            batch.ran += 1
            if result.complete:
                batch.successes += result.success
            else:
                batch.failures.append((result.episode_id, result.error or "unknown error"))
            down_in_a_row = down_in_a_row + 1 if result.server_down else 0
            progress.update(1)
            progress.set_postfix(success=batch.successes, incomplete=len(batch.failures), refresh=False)
            if down_in_a_row >= plan.stop_after_failures:
                batch.stopped = True
                break
    return batch


def _say(message: str) -> None:
    print(f"matcha generate: {printable(message)}", file=sys.stderr)


def generate_setting(
    plan: GeneratePlan, params: Params, out_dir: Path, setting: str, executor: Executor | None = None
) -> int:
    """Record the planned episodes of one setting into `out_dir` (resuming), holding its lock; on
    `executor` when given (a caller recording several settings keeps its workers), else on a new one.

    Returns 0 when all are complete, 1 when some are incomplete or the setting stopped early,
    CONFLICT_STATUS when `out_dir` holds recordings that are not this setting's or another run is
    writing it (nothing ran).
    """
    try:
        with folder_lock(out_dir) as lock_notes:
            for note in lock_notes:
                _say(note)
            return _generate_locked(plan, params, out_dir, setting, executor)
    except (FolderBusy, LockUnusable) as busy:
        _say(str(busy))
        return CONFLICT_STATUS


def _generate_locked(
    plan: GeneratePlan, params: Params, out_dir: Path, setting: str, executor: Executor | None
) -> int:
    agent_files = agent_model_files(plan.specs[0].agent, params.agent) if plan.specs else []
    if plan.specs and plan.specs[0].protocol is Protocol.PARAPHRASED:  # a changed table: stale wording
        agent_files.append(params.protocols.paraphrased.table)
    try:
        done, notes = prepare_output(
            out_dir,
            setting,
            [spec.episode_id for spec in plan.specs],
            input_fingerprint(params, setting, agent_files, plan.pool),
            replace=plan.replace,
        )
    except OutputConflict as conflict:
        _say(str(conflict))
        return CONFLICT_STATUS
    for note in notes:
        _say(note)
    todo = [spec for spec in plan.specs if spec.episode_id not in done]
    print(
        f"{setting}: {len(plan.specs)} episodes planned, {len(plan.specs) - len(todo)} already complete, "
        f"running {len(todo)} with {plan.workers} {plan.executor} worker(s) into {out_dir}",
        file=sys.stderr,
    )
    batch = record_episodes(plan, todo, params, out_dir, setting, executor) if todo else BatchResult()
    clean_partials(out_dir)
    failures = batch.failures
    print(
        f"{setting}: {batch.ran - len(failures)} of {batch.ran} episodes complete "
        f"({batch.successes} successful), {len(failures)} incomplete",
        file=sys.stderr,
    )
    for episode_id, error in failures[:SHOWN_ERRORS]:
        print(f"  {episode_id}: {printable(error)}", file=sys.stderr)
    if batch.stopped:
        print(
            f"matcha generate: {setting}: stopped after {plan.stop_after_failures} episode(s) in a row "
            f"found the LLM server down (generate.stop_after_failures); {len(todo) - batch.ran} episode(s) "
            "not run. Start the server and run the same command again to resume",
            file=sys.stderr,
        )
        return 1
    if failures:
        print(
            f"matcha generate: {len(failures)} episode(s) incomplete; run the same command again to "
            "retry them (complete episodes are kept)",
            file=sys.stderr,
        )
        return 1
    return 0

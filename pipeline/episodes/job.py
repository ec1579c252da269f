"""The job `matcha generate` runs in every worker: record one episode into MCAP bytes.

Each worker builds one `EpisodeRuntime` (world, perceivers, agents) and reuses it for all its
episodes. An episode is recorded into the output folder's hidden partial folder (so a killed run
leaves its scratch file where the next run cleans it) and its bytes are returned, so the driver
alone writes the recordings (atomically) — the same on a local pool and on a Ray cluster whose
nodes do not share a disk with the driver. Scratch files have names of their own per process
(`<episode id>.<pid>-<random>.mcap`), so no two workers, of one run or of two, share one. The
driver's code version is recorded, whatever the executor.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from pipeline.agent.backends.base import LLMServerDown
from pipeline.episodes.episode import run_episode
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec
from pipeline.params import Params
from pipeline.record.writer import McapRecorder
from pipeline.types import ClipPool, EpisodeId, EpisodeOutcome

TORCH_THREADS = 1  # the same in every worker, so results do not depend on the worker count


@dataclass(frozen=True)
class EpisodeResult:
    """One recorded episode: its MCAP bytes and the outcome's headline.

    `server_down` says the episode failed because its LLM server never answered.
    """

    episode_id: EpisodeId
    complete: bool
    success: bool
    error: str | None
    mcap: bytes
    wall_s: float
    server_down: bool = False


def server_was_down(outcome: EpisodeOutcome) -> bool:
    """Whether an incomplete outcome comes from an `LLMServerDown` (run_episode names the exception
    type first in `error`)."""
    return not outcome.complete and (outcome.error or "").startswith(f"{LLMServerDown.__name__}:")


def limit_torch_threads(threads: int) -> None:
    """`threads` torch threads in this process, without importing torch where it is not loaded yet
    (the sound model is read at the first knock, and most workers never knock)."""
    torch = sys.modules.get("torch")
    if torch is not None:
        torch.set_num_threads(threads)
    else:
        os.environ["OMP_NUM_THREADS"] = str(threads)  # read by torch when it is imported


class EpisodeWorker:
    """Runs episodes in one process with one runtime; call it with an EpisodeSpec."""

    def __init__(self, params: Params, partial_dir: Path, version: str, pool: ClipPool) -> None:
        limit_torch_threads(TORCH_THREADS)
        self.runtime = EpisodeRuntime(params, pool=pool)
        self.partial_dir = partial_dir
        self.version = version

    def close(self) -> None:
        """Free the world's renderer (an executor calls this before it builds another job)."""
        world = self.runtime.__dict__.get("world")  # built on first use: nothing to free otherwise
        if world is not None:
            world.close()

    def _scratch_path(self, spec: EpisodeSpec) -> Path:
        """A new, empty scratch file in the partial folder that only this call writes."""
        self.partial_dir.mkdir(parents=True, exist_ok=True)
        handle, name = tempfile.mkstemp(
            prefix=f"{spec.episode_id}.{os.getpid()}-", suffix=".mcap", dir=self.partial_dir
        )
        os.close(handle)
        return Path(name)

    def __call__(self, spec: EpisodeSpec) -> EpisodeResult:
        started = time.perf_counter()
        path: Path | None = None
        try:
            path = self._scratch_path(spec)
            with McapRecorder(path) as recorder:
                outcome = run_episode(spec, self.runtime, recorder, self.version)
            data = path.read_bytes()
        except Exception as error:  # the recorder itself failed: report it, keep the batch going
            return EpisodeResult(spec.episode_id, False, False, f"recording failed: {error}", b"", 0.0)
        finally:
            if path is not None:
                path.unlink(missing_ok=True)
        return EpisodeResult(
            spec.episode_id,
            outcome.complete,
            outcome.success,
            outcome.error,
            data,
            time.perf_counter() - started,
            server_was_down(outcome),
        )


@dataclass(frozen=True)
class EpisodeWorkerFactory:
    """Job factory for the executors: builds one EpisodeWorker per worker process (picklable).

    `partial_dir` is where workers record before the driver writes the final file; `version` is the
    driver's code version, recorded in every episode; `pool` which clips the knocks play.
    """

    params: Params
    partial_dir: Path
    version: str
    pool: ClipPool = ClipPool.EVALUATION

    def __call__(self) -> EpisodeWorker:
        return EpisodeWorker(self.params, self.partial_dir, self.version, self.pool)

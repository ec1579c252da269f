"""The job `matcha generate` runs in every worker: record one episode into MCAP bytes.

Each worker builds one `EpisodeRuntime` (world, perceivers, agents) and reuses it for all its
episodes. An episode is recorded into the worker's scratch folder and its bytes are returned, so
the driver alone writes the output folder (atomically) — the same on a local pool and on a
Ray cluster whose nodes do not share a disk with the driver.
"""

from __future__ import annotations

import os
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from pipeline.episodes.episode import run_episode
from pipeline.episodes.runtime import EpisodeRuntime
from pipeline.episodes.spec import EpisodeSpec
from pipeline.params import Params
from pipeline.record.writer import McapRecorder
from pipeline.types import EpisodeId

TORCH_THREADS = 1  # the same in every worker, so results do not depend on the worker count


@dataclass(frozen=True)
class EpisodeResult:
    """One recorded episode: its MCAP bytes and the outcome's headline."""

    episode_id: EpisodeId
    complete: bool
    success: bool
    error: str | None
    mcap: bytes
    wall_s: float


class EpisodeWorker:
    """Runs episodes in one process with one runtime; call it with an EpisodeSpec."""

    def __init__(self, params: Params) -> None:
        import torch

        torch.set_num_threads(TORCH_THREADS)
        self.runtime = EpisodeRuntime(params)
        self._scratch = tempfile.TemporaryDirectory(prefix=f"matcha-worker-{os.getpid()}-")

    def __call__(self, spec: EpisodeSpec) -> EpisodeResult:
        started = time.perf_counter()
        path = Path(self._scratch.name) / f"{spec.episode_id}.mcap"
        try:
            with McapRecorder(path) as recorder:
                outcome = run_episode(spec, self.runtime, recorder)
            data = path.read_bytes()
        except Exception as error:  # the recorder itself failed: report it, keep the batch going
            return EpisodeResult(spec.episode_id, False, False, f"recording failed: {error}", b"", 0.0)
        finally:
            path.unlink(missing_ok=True)
        return EpisodeResult(
            spec.episode_id,
            outcome.complete,
            outcome.success,
            outcome.error,
            data,
            time.perf_counter() - started,
        )


class EpisodeWorkerFactory:
    """Job factory for the executors: builds one EpisodeWorker per worker process (picklable)."""

    def __init__(self, params: Params) -> None:
        self.params = params

    def __call__(self) -> EpisodeWorker:
        return EpisodeWorker(self.params)

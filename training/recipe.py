"""The training recipe applied to some of the clips: an ensemble fitted on them and their augmented
copies, with a silence gate calibrated on them. The final model, every cross-validation fold and
every out-of-fold model are made this way, as independent jobs that `fit_classifiers` runs in
`train.workers` processes (one torch thread each): a job's result depends only on its clips and
seeds, so the number of workers never changes a weight.
"""

from __future__ import annotations

import multiprocessing
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np
import torch
from tqdm import tqdm

from pipeline.params import TrainParams
from training.data import ClipSet
from training.evaluation import calibrate_gate
from training.features import FeatureConfig
from training.fitting import Examples, fit_ensemble
from training.model import SoundCNN, SoundEnsemble
from training.predict import SoundClassifier


@dataclass(frozen=True)
class FitJob:
    """One ensemble to fit: on the real clips at `rows` of `data` and their copies, one member per seed."""

    data: ClipSet
    features: FeatureConfig
    train: TrainParams
    rows: np.ndarray
    seeds: list[int]
    desc: str
    monitor: np.ndarray | None = None  # rows of real clips whose loss and accuracy each epoch records


@dataclass(frozen=True)
class Fitted:
    classifier: SoundClassifier
    history: list[dict[str, float]]


def fit_networks(
    fit: Examples,
    n_classes: int,
    train: TrainParams,
    seeds: list[int],
    monitor: Examples | None,
    desc: str,
    bars: bool,
) -> tuple[list[dict[str, torch.Tensor]], list[dict[str, float]]]:
    """The members' weights and the history of one job (what a worker process sends back)."""
    torch.set_num_threads(train.threads)
    networks, history = fit_ensemble(fit, n_classes, train, seeds, monitor=monitor, desc=desc, bars=bars)
    return [network.state_dict() for network in networks], history


def fit_classifiers(jobs: list[FitJob], classes: list[str], workers: int, desc: str) -> list[Fitted]:
    """Every job's classifier, in job order; with `workers` > 1, jobs run in a process pool."""
    payloads = [
        (
            job.data.fit_examples(job.rows),
            len(classes),
            job.train,
            job.seeds,
            None if job.monitor is None else job.data.real.subset(job.monitor),
            job.desc,
        )
        for job in jobs
    ]
    progress = tqdm(total=len(jobs), desc=desc, unit="ensemble")
    if workers <= 1 or len(jobs) <= 1:
        results = []
        for payload in payloads:
            results.append(fit_networks(*payload, bars=True))
            progress.update()
    else:
        context = multiprocessing.get_context("spawn")  # no fork of a process that holds torch threads
        pool = ProcessPoolExecutor(max_workers=min(workers, len(jobs)), mp_context=context)
        try:
            futures = [pool.submit(fit_networks, *payload, bars=False) for payload in payloads]
            for future in futures:
                future.add_done_callback(lambda _: progress.update())
            results = [future.result() for future in futures]
        finally:  # an error or an interrupt drops the jobs not yet started
            pool.shutdown(wait=True, cancel_futures=True)
    progress.close()
    return [assemble(job, classes, *result) for job, result in zip(jobs, results, strict=True)]


def assemble(
    job: FitJob, classes: list[str], states: list[dict[str, torch.Tensor]], history: list[dict[str, float]]
) -> Fitted:
    """The classifier of a finished job: its members, and a gate calibrated on its clips."""
    members = []
    for state in states:
        member = SoundCNN(len(classes), list(job.train.channels), job.train.dropout)
        member.load_state_dict(state)
        members.append(member.eval())
    gate = calibrate_gate(
        [job.data.clips[i] for i in job.rows], job.features.sample_rate, job.train.gate_margin_db
    )
    return Fitted(SoundClassifier(SoundEnsemble(job.features, members), classes, job.features, gate), history)

"""Running :class:`~ortho_gym.evaluation.jobs.EpisodeJob` s, here or in worker processes.

:func:`run_job` runs a job's episodes through the one episode runner
(:func:`~ortho_gym.evaluation.episode.run_episode`) and emits an :class:`EpisodeResult` per
episode, then a :class:`JobDone`. :func:`execute` runs jobs in this process or in a pool of
``spawn`` worker processes; the workers build their own environments (and load their own
policies) and send their results back, and only this process writes files.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import json
import multiprocessing as mp
import queue as queue_module
import signal
import threading
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym

from .datasets import DATASET_KEYS, EpisodeData, episode_data
from .episode import TRACE_KEYS, Policy, contact_env, run_episode
from .jobs import EpisodeJob, EpisodeSpec, PolicySource, settle_time
from .results import Row, Trace
from .video import frame_stride, video_path, write_video


@dataclass(frozen=True)
class EpisodeResult:
    """A finished episode: its row figures and, when recorded, its trace."""

    job_id: int
    env_id: str
    controller: str
    episode: int
    seed: int
    trial: int
    metrics: Mapping[str, Any]
    wall_time_s: float
    replay: bool = False
    trace: Trace | None = None
    plant: Mapping[str, Any] = field(default_factory=dict)
    dataset: EpisodeData | None = None

    def row(self) -> Row:
        """The ``episodes.csv`` row of this episode (``controller`` is the contender's label)."""
        return {
            "env_id": self.env_id,
            "controller": self.controller,
            "episode": self.episode,
            "seed": self.seed,
            "trial": self.trial,
            **dict(self.metrics),
            "plant": json.dumps(dict(self.plant), sort_keys=True),
            "wall_time_s": self.wall_time_s,
        }


@dataclass(frozen=True)
class JobDone:
    """Sent after the last result of a job; ``error`` is the traceback when it raised."""

    job_id: int
    env_id: str
    controller: str
    error: str | None = None


Message = EpisodeResult | JobDone


class WorkerPoolError(RuntimeError):
    """A worker process died (the pool is broken); the run stops."""


# ---------------------------------------------------------------------------- one process
_cached_env: tuple[str, gym.Env] | None = None
_policies: dict[str, Policy] = {}


def _env_for(job: EpisodeJob) -> gym.Env:
    """An environment for ``job``, reusing the last one built when it matches."""
    global _cached_env
    key = job.env_key()
    if _cached_env is not None and _cached_env[0] == key:
        return _cached_env[1]
    close_cached_env()
    env = gym.make(
        job.env_id,
        controller=job.controller,
        controller_params=job.controller_params,
        render_mode="rgb_array" if job.renders else None,
        **dict(job.env_kwargs),
    )
    _cached_env = (key, env)
    return env


def close_cached_env() -> None:
    """Close the environment kept by :func:`_env_for` (safe to call when there is none)."""
    global _cached_env
    if _cached_env is not None:
        _cached_env[1].close()
        _cached_env = None


def _policy_for(source: PolicySource | None) -> Policy | None:
    """The loaded policy of ``source`` (loaded once per process)."""
    if source is None:
        return None
    key = json.dumps([source.name, dict(source.identity())], sort_keys=True)
    if key not in _policies:
        _policies[key] = source.load()
    return _policies[key]


def run_one(env: gym.Env, job: EpisodeJob, spec: EpisodeSpec, first: bool) -> EpisodeResult:
    """Run episode ``spec`` of ``job`` in ``env``.

    ``reset_learning`` is set at every episode of a non-learning contender and at the first
    episode of a learning one (``first``).
    """
    stride = frame_stride(contact_env(env).metadata["render_fps"]) if spec.video else 0
    run = run_episode(
        env,
        _policy_for(job.policy),
        seed=spec.seed,
        options={"reset_learning": first or not job.learning},
        record=(*(TRACE_KEYS if spec.record else ()), *(DATASET_KEYS if spec.dataset else ())),
        frame_every=stride,
        ticks=spec.dataset and job.trace_rate == "tick",
    )
    if spec.video:  # frames are large: written here, by the process that rendered them
        fps = contact_env(env).metadata["render_fps"] / stride
        write_video(video_path(job.out_dir, job.env_id, job.label, spec.episode), run.frames, fps)
    trace = None
    if spec.record:
        trace = run.trace(job.env_id, job.label, spec.episode, settle_time(job.env_kwargs))
    dataset = None
    if spec.dataset:
        dataset = episode_data(
            job.env_id,
            job.label,
            spec.episode,
            spec.seed,
            run.trial,
            run.plant,
            run.metrics,
            run.ticks if job.trace_rate == "tick" else run.recorded,
        )
    return EpisodeResult(
        job_id=job.job_id,
        env_id=job.env_id,
        controller=job.label,
        episode=spec.episode,
        seed=spec.seed,
        trial=run.trial,
        metrics=run.metrics,
        wall_time_s=run.wall_time_s,
        replay=spec.replay,
        trace=trace,
        plant=run.plant,
        dataset=dataset,
    )


def run_job(job: EpisodeJob, emit: Callable[[Message], None]) -> None:
    """Run the episodes of ``job`` in order, emitting each result, then a :class:`JobDone`.

    An exception inside the job ends it; its traceback goes into the ``JobDone``.
    """
    error = None
    try:
        env = _env_for(job)
        for k, spec in enumerate(job.episodes):
            emit(run_one(env, job, spec, first=k == 0))
    except Exception:
        error = traceback.format_exc()
        close_cached_env()
    emit(JobDone(job.job_id, job.env_id, job.label, error))


# ---------------------------------------------------------------------------- worker pool
_worker_queue: Any = None


def _init_worker(results: Any) -> None:
    from ortho_gym.processes import end_with_parent

    end_with_parent()  # never outlive the parent, however it ends (kill -9 and SIGTERM too)
    global _worker_queue
    _worker_queue = results
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C


def _worker_run(job: EpisodeJob) -> None:
    run_job(job, _worker_queue.put)


def execute(jobs: Sequence[EpisodeJob], workers: int, handle: Callable[[Message], None]) -> None:
    """Run ``jobs`` (in this process when ``workers`` ≤ 1) and pass every message to ``handle``.

    ``handle`` is always called in this process, in the order the messages arrive.
    """
    if workers <= 1 or len(jobs) <= 1:
        try:
            for job in jobs:
                run_job(job, handle)
        finally:
            close_cached_env()
        return
    context = mp.get_context("spawn")
    results = context.Queue()
    executor = cf.ProcessPoolExecutor(
        max_workers=min(workers, len(jobs)),
        mp_context=context,
        initializer=_init_worker,
        initargs=(results,),
    )
    open_jobs = {job.job_id: job for job in jobs}
    try:
        with _sigint_ignored():  # the workers start with Ctrl-C ignored: the parent handles it
            futures = {executor.submit(_worker_run, job): job for job in jobs}
        for message in _drain(results, futures, open_jobs):
            handle(message)
    except BaseException:
        _terminate(executor)
        raise
    executor.shutdown(wait=True)


@contextlib.contextmanager
def _sigint_ignored() -> Iterator[None]:
    """Ignore SIGINT in this (main) thread while worker processes are started."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _drain(
    results: Any, futures: Mapping[cf.Future[None], EpisodeJob], open_jobs: dict[int, EpisodeJob]
) -> Iterator[Message]:
    """Messages from the workers until every job has sent its ``JobDone``."""
    while open_jobs:
        try:
            message = results.get(timeout=0.2)
        except queue_module.Empty:
            for future in futures:
                error = future.exception() if future.done() else None
                if error is not None:  # a worker died: not an exception inside a job
                    raise WorkerPoolError(
                        f"a worker process died ({type(error).__name__}: {error}); the "
                        "finished episodes are kept, run the same command again to continue"
                    ) from error
            continue
        if isinstance(message, JobDone):
            open_jobs.pop(message.job_id, None)
        yield message


def _terminate(executor: cf.ProcessPoolExecutor) -> None:
    """Stop the pool's worker processes now (they were started by this process)."""
    processes = dict(getattr(executor, "_processes", None) or {})
    executor.shutdown(wait=False, cancel_futures=True)
    for process in processes.values():
        with contextlib.suppress(Exception):
            process.terminate()
    for process in processes.values():
        with contextlib.suppress(Exception):
            process.join(timeout=5)


# ---------------------------------------------------------------------------- a whole run

"""Running the analytic controllers on the environments: episodes, traces and result rows.

An evaluation runs every controller of an :class:`EvaluationConfig` on every env id for a
number of episodes with the zero residual action (so the env is driven by the controller
alone). Episode i of a controller uses ``reset(seed=seed + i)``. Each episode gives one row of
``episodes.csv`` (see :mod:`ortho_gym.baselines.results`).

* A controller that does not learn across episodes is reset with ``reset_learning`` at every
  episode, so its episodes are independent of each other and of the order they run in.
* A controller that learns across episodes (``ControllerEntry.learns_across_episodes``, e.g.
  ``ilc``) runs its episodes as its trials, in order, in one environment, with
  ``reset_learning`` at the first. Resuming such a run replays the finished trials (without
  writing them again) to rebuild the memory before the missing ones.

The work is split into :class:`EpisodeJob` s (one per episode, or one per learning sequence)
that run in this process or in worker processes (:func:`execute`); the workers build their
own environments and send their results back, and only this process writes files.
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import inspect
import json
import multiprocessing as mp
import queue as queue_module
import signal
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

import ortho_gym
from ortho_gym.envs.contact_env import ContactEnv

from .registry import controller_entry, controller_names, make_config
from .results import (
    EPISODES_FILE,
    SUMMARY_FILE,
    TABLE_FILE,
    EpisodeWriter,
    GroupSummary,
    Row,
    Trace,
    check_run_record,
    format_table,
    read_episodes,
    read_traces,
    row_key,
    summarize,
    summary_json,
    update_run_record,
    write_json_atomic,
    write_text_atomic,
    write_trace,
)

#: Env arguments the evaluation sets itself.
RESERVED_ENV_KWARGS: frozenset[str] = frozenset({"controller", "controller_params", "render_mode"})


# ---------------------------------------------------------------------------- controllers
def controller_import_error(name: str) -> str | None:
    """None when controller ``name`` imports, else why it does not (``ValueError`` if unknown)."""
    entry = controller_entry(name)
    try:
        entry.resolve()
    except (ImportError, AttributeError) as exc:
        return f"{type(exc).__name__}: {exc}"
    return None


def available_controllers() -> tuple[str, ...]:
    """Registered controllers that can be imported now, in registration order."""
    return tuple(n for n in controller_names() if controller_import_error(n) is None)


def learns_across_episodes(name: str) -> bool:
    """Whether controller ``name`` keeps a memory from one episode to the next."""
    return bool(getattr(controller_entry(name), "learns_across_episodes", False))


# ---------------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class EvaluationConfig:
    """What to evaluate.

    Parameters
    ----------
    env_ids
        Registered env ids (:data:`ortho_gym.ENV_IDS`).
    controllers
        Controller names (:func:`~ortho_gym.baselines.controller_names`).
    episodes
        Episodes per env and controller.
    seed
        Episode i uses ``reset(seed=seed + i)``.
    trials
        Episodes (trials) for controllers that learn across episodes; None = ``episodes``.
    env_kwargs
        Arguments passed to ``gymnasium.make`` for every env id (JSON values).
    controller_params
        Per controller name, overrides of its config fields (JSON values).
    """

    env_ids: tuple[str, ...]
    controllers: tuple[str, ...]
    episodes: int = 3
    seed: int = 0
    trials: int | None = None
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    controller_params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)

    def episodes_of(self, controller: str) -> int:
        """Number of episodes run for ``controller``."""
        if self.trials is not None and learns_across_episodes(controller):
            return self.trials
        return self.episodes

    def identity(self) -> dict[str, Any]:
        """What must match for results to be resumed into the same directory.

        Env ids, controllers and episode counts may grow between runs into one directory;
        the seed, env arguments and controller parameters may not.
        """
        return {
            "seed": self.seed,
            "env_kwargs": dict(self.env_kwargs),
            "controller_params": {k: dict(v) for k, v in self.controller_params.items()},
        }

    def validate(self) -> None:
        """Raise ``ValueError`` (listing the valid choices) for anything that cannot run."""
        if not self.env_ids:
            raise ValueError("no env id given")
        if not self.controllers:
            raise ValueError("no controller given")
        for env_id in self.env_ids:
            if env_id not in ortho_gym.ENV_IDS:
                raise ValueError(
                    f"unknown env id {env_id!r}; valid env ids: {', '.join(ortho_gym.ENV_IDS)}"
                )
        for name in self.controllers:
            controller_entry(name)  # ValueError listing the registered names
            error = controller_import_error(name)
            if error is not None:
                raise ValueError(
                    f"controller {name!r} is registered but cannot be imported yet ({error}); "
                    f"available controllers: {', '.join(available_controllers())}"
                )
        for label, count in (("episodes", self.episodes), ("trials", self.trials)):
            if count is not None and (not isinstance(count, int) or count < 1):
                raise ValueError(f"{label} must be an integer ≥ 1, got {count!r}")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ValueError(f"seed must be an integer ≥ 0, got {self.seed!r}")
        reserved = sorted(RESERVED_ENV_KWARGS & set(self.env_kwargs))
        if reserved:
            raise ValueError(
                f"env argument(s) {reserved} are set by the evaluation; use --controllers "
                "and --controller-params instead"
            )
        unknown = sorted(set(self.controller_params) - set(self.controllers))
        if unknown:
            raise ValueError(
                f"--controller-params names controller(s) {unknown} that are not evaluated; "
                f"evaluated: {', '.join(self.controllers)}"
            )
        for name, params in self.controller_params.items():
            if not isinstance(params, Mapping):
                raise ValueError(f"parameters of {name!r} must be a JSON object, got {params!r}")
            make_config(name, params)

    def check_envs(self) -> None:
        """Build every env once with the given arguments (``ValueError`` when one fails)."""
        for env_id in self.env_ids:
            try:
                env = gym.make(env_id, controller="none", **dict(self.env_kwargs))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{env_id}: bad env argument: {exc}") from exc
            env.close()


# ---------------------------------------------------------------------------- jobs
@dataclass(frozen=True)
class EpisodeSpec:
    """One episode of a job.

    record: keep a per-step :class:`~ortho_gym.baselines.results.Trace`.
    replay: run only to rebuild a learning controller's memory (its row exists already).
    """

    episode: int
    seed: int
    record: bool = False
    replay: bool = False


@dataclass(frozen=True)
class EpisodeJob:
    """Episodes of one env and controller, run in order in one environment."""

    job_id: int
    env_id: str
    controller: str
    episodes: tuple[EpisodeSpec, ...]
    learning: bool
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    controller_params: Mapping[str, Any] | None = None

    def env_key(self) -> str:
        """Jobs with the same key can share an environment."""
        return json.dumps(
            [self.env_id, self.controller, self.controller_params, dict(self.env_kwargs)],
            sort_keys=True,
        )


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

    def row(self) -> Row:
        """The ``episodes.csv`` row of this episode."""
        return {
            "env_id": self.env_id,
            "controller": self.controller,
            "episode": self.episode,
            "seed": self.seed,
            "trial": self.trial,
            **dict(self.metrics),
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


def plan_jobs(config: EvaluationConfig, done: set[tuple[str, str, int]]) -> list[EpisodeJob]:
    """The jobs that produce the rows of ``config`` missing from ``done``.

    Learning controllers get one job per env (their trials in order, the finished ones
    replayed) and come first, as they are the longest; the other controllers get one job
    per episode. The first episode of each controller and the last trial of a learning
    controller are recorded.
    """
    learning_jobs: list[EpisodeJob] = []
    other_jobs: list[EpisodeJob] = []
    for env_id in config.env_ids:
        for name in config.controllers:
            n = config.episodes_of(name)
            learning = learns_across_episodes(name)
            finished = {i for i in range(n) if (env_id, name, i) in done}
            if len(finished) == n:
                continue
            params = config.controller_params.get(name)
            template = EpisodeJob(
                job_id=0,
                env_id=env_id,
                controller=name,
                episodes=(),
                learning=learning,
                env_kwargs=dict(config.env_kwargs),
                controller_params=dict(params) if params is not None else None,
            )
            specs = [
                EpisodeSpec(
                    episode=i,
                    seed=config.seed + i,
                    record=i not in finished and (i == 0 or (learning and i == n - 1)),
                    replay=i in finished,
                )
                for i in range(max(set(range(n)) - finished) + 1)
            ]
            if learning:
                learning_jobs.append(replace(template, episodes=tuple(specs)))
            else:
                other_jobs += [replace(template, episodes=(s,)) for s in specs if not s.replay]
    return [replace(job, job_id=k) for k, job in enumerate(learning_jobs + other_jobs)]


# ---------------------------------------------------------------------------- running
_cached_env: tuple[str, gym.Env] | None = None


def _env_for(job: EpisodeJob) -> gym.Env:
    """An environment for ``job``, reusing the last one built when it matches."""
    global _cached_env
    key = job.env_key()
    if _cached_env is not None and _cached_env[0] == key:
        return _cached_env[1]
    close_cached_env()
    kwargs = dict(job.env_kwargs)
    env = gym.make(
        job.env_id, controller=job.controller, controller_params=job.controller_params, **kwargs
    )
    _cached_env = (key, env)
    return env


def close_cached_env() -> None:
    """Close the environment kept by :func:`_env_for` (safe to call when there is none)."""
    global _cached_env
    if _cached_env is not None:
        _cached_env[1].close()
        _cached_env = None


def settle_time(env_kwargs: Mapping[str, Any]) -> float:
    """The env's ``settle_time`` (s) for these arguments (its default when not given)."""
    parameter = inspect.signature(ContactEnv).parameters.get("settle_time")
    default = parameter.default if parameter is not None else 0.0
    return float(env_kwargs.get("settle_time", default))


class TraceRecorder:
    """Collects the info entries and tip positions of every policy step of one episode."""

    _SCALARS = (
        "time",
        "tangential_error_mm",
        "normal_offset_mm",
        "force_N",
        "force_desired_N",
        "force_error_N",
        "in_contact",
    )

    def __init__(self) -> None:
        self._rows: dict[str, list[Any]] = {k: [] for k in (*self._SCALARS, "tip", "tip_d")}

    def add(self, env: gym.Env, info: Mapping[str, Any]) -> None:
        for key in self._SCALARS:
            self._rows[key].append(float(info[key]))
        x, x_d = env.unwrapped.tip_positions()  # type: ignore[attr-defined]
        self._rows["tip"].append(np.asarray(x, dtype=float))
        self._rows["tip_d"].append(np.asarray(x_d, dtype=float))

    def trace(self, env_id: str, controller: str, episode: int, trial: int, settle: float) -> Trace:
        """The recorded steps as a :class:`~ortho_gym.baselines.results.Trace`."""
        arrays = {k: np.asarray(self._rows[k], dtype=float) for k in self._SCALARS}
        return Trace(
            env_id=env_id,
            controller=controller,
            episode=episode,
            trial=trial,
            settle_time=settle,
            tip=np.asarray(self._rows["tip"]),
            tip_desired=np.asarray(self._rows["tip_d"]),
            **arrays,
        )


def run_episode(env: gym.Env, job: EpisodeJob, spec: EpisodeSpec, first: bool) -> EpisodeResult:
    """Run one episode of ``job`` with the zero residual action.

    ``reset_learning`` is set at every episode of a non-learning controller and at the first
    episode of a learning one (``first``).
    """
    reset_learning = first or not job.learning
    start = time.perf_counter()
    _, info = env.reset(seed=spec.seed, options={"reset_learning": reset_learning})
    trial = int(info.get("trial", 0))
    recorder = TraceRecorder() if spec.record else None
    if recorder is not None:
        recorder.add(env, info)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    while True:
        _, _, terminated, truncated, info = env.step(action)
        if recorder is not None:
            recorder.add(env, info)
        if terminated or truncated:
            break
    wall = time.perf_counter() - start
    return EpisodeResult(
        job_id=job.job_id,
        env_id=job.env_id,
        controller=job.controller,
        episode=spec.episode,
        seed=spec.seed,
        trial=trial,
        metrics=dict(info["metrics"]),
        wall_time_s=wall,
        replay=spec.replay,
        trace=(
            recorder.trace(
                job.env_id, job.controller, spec.episode, trial, settle_time(job.env_kwargs)
            )
            if recorder is not None
            else None
        ),
    )


def run_job(job: EpisodeJob, emit: Callable[[Message], None]) -> None:
    """Run the episodes of ``job`` in order, emitting each result, then a :class:`JobDone`.

    An exception inside the job ends it; its traceback goes into the ``JobDone``.
    """
    error = None
    try:
        env = _env_for(job)
        for k, spec in enumerate(job.episodes):
            emit(run_episode(env, job, spec, first=k == 0))
    except Exception:
        error = traceback.format_exc()
        close_cached_env()
    emit(JobDone(job.job_id, job.env_id, job.controller, error))


_worker_queue: Any = None


def _init_worker(results: Any) -> None:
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
@dataclass(frozen=True)
class RunOptions:
    """How to run an evaluation.

    out_dir: where the files go. overwrite: replace a previous run's files there instead of
    resuming. plots: write the PNG figures. workers: worker processes (1 = this process).
    progress: show a progress bar (on stderr, when it is a terminal).
    """

    out_dir: Path
    overwrite: bool = False
    plots: bool = True
    workers: int = 1
    progress: bool = True


@dataclass(frozen=True)
class EvaluationOutcome:
    """What a run did and wrote."""

    out_dir: Path
    groups: tuple[GroupSummary, ...]
    table: str
    resumed: bool
    skipped: int
    ran: int
    errors: tuple[str, ...]
    files: tuple[Path, ...]


def run_evaluation(config: EvaluationConfig, options: RunOptions) -> EvaluationOutcome:
    """Run ``config`` into ``options.out_dir``, resuming what a previous run there finished.

    Writes ``episodes.csv`` row by row as episodes finish, then ``summary.json``,
    ``summary.txt`` (the table), ``run.json`` and the plots. ``ValueError`` for a bad
    configuration (before anything runs), ``RunConfigMismatchError`` for a directory of
    another configuration; ``KeyboardInterrupt`` leaves the finished rows in place.
    """
    config.validate()
    config.check_envs()
    out_dir = Path(options.out_dir)
    identity = config.identity()
    resumed = check_run_record(out_dir, identity, options.overwrite)
    csv_path = out_dir / EPISODES_FILE
    done = {row_key(r) for r in read_episodes(csv_path)}
    update_run_record(
        out_dir,
        identity,
        {
            "env_ids": config.env_ids,
            "controllers": config.controllers,
            "episodes": config.episodes,
            "trials": config.trials or config.episodes,
            "ortho_gym_version": ortho_gym.__version__,
        },
    )
    jobs = plan_jobs(config, done)
    wanted = sum(config.episodes_of(c) for c in config.controllers) * len(config.env_ids)
    new_rows = sum(not s.replay for j in jobs for s in j.episodes)
    errors: list[str] = []
    total = sum(len(j.episodes) for j in jobs)
    with (
        EpisodeWriter(csv_path) as writer,
        tqdm(
            total=total,
            unit="episode",
            desc="evaluate",
            disable=not options.progress or None,
            dynamic_ncols=True,
        ) as bar,
    ):

        def handle(message: Message) -> None:
            if isinstance(message, JobDone):
                if message.error is not None:
                    errors.append(
                        f"{message.env_id} / {message.controller} raised:\n{message.error}"
                    )
                    bar.write(
                        f"error: {message.env_id} / {message.controller} raised "
                        f"{message.error.strip().splitlines()[-1]}"
                    )
                return
            if not message.replay:
                writer.write(message.row())
                if message.trace is not None:
                    write_trace(out_dir, message.trace)
            bar.set_postfix_str(f"{message.controller} ep {message.episode}", refresh=False)
            bar.update(1)

        execute(jobs, options.workers, handle)
    return _finish(config, options, resumed, wanted - new_rows, new_rows, errors)


def _finish(
    config: EvaluationConfig,
    options: RunOptions,
    resumed: bool,
    skipped: int,
    ran: int,
    errors: list[str],
) -> EvaluationOutcome:
    """Summary, table and plots from every row in the directory."""
    out_dir = Path(options.out_dir)
    rows = read_episodes(out_dir / EPISODES_FILE)
    groups = summarize(rows, order=controller_names())
    write_json_atomic(out_dir / SUMMARY_FILE, summary_json(groups, config.identity()))
    table = format_table(groups)
    write_text_atomic(out_dir / TABLE_FILE, table)
    files = [out_dir / EPISODES_FILE, out_dir / SUMMARY_FILE, out_dir / TABLE_FILE]
    if options.plots:
        from . import plots  # matplotlib: only here, never in the workers

        for env_id in dict.fromkeys(r["env_id"] for r in rows):
            env_rows = [r for r in rows if r["env_id"] == env_id]
            files += plots.plot_env(
                out_dir,
                env_id,
                env_rows,
                read_traces(out_dir, env_id),
                learning={r["controller"] for r in env_rows if _learns(r["controller"])},
            )
    return EvaluationOutcome(
        out_dir, tuple(groups), table, resumed, skipped, ran, tuple(errors), tuple(files)
    )


def _learns(name: str) -> bool:
    try:
        return learns_across_episodes(name)
    except ValueError:  # a row of a controller that is no longer registered
        return False

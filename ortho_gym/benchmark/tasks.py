"""The benchmark's units of work, as run by a worker: a training run and an evaluation.

A task is a frozen, picklable record; :func:`run_task` runs it in whatever process it lands
in (this one, a pool worker, a Ray task on another node) and returns the files the driver
writes into the output directory, as bytes by path. A task never writes into the output
directory itself, so the same results come back from any engine, and the driver is the only
writer.

* :class:`TrainTask`: :func:`ortho_gym.rl.train.train` in a working directory: a scratch one
  deleted afterwards, or ``<storage>/<task key>`` = ``<storage>/train/<env>/…/seed_<s>``
  with ``--storage`` (a filesystem every node shares), where an interrupted run resumes from
  its newest checkpoint (the driver holds that directory's lock). Returned: the
  final and best models, their normalisation, ``config.json`` and the learning-curve data
  (``eval/``); checkpoints, replay buffers and TensorBoard logs stay with the task.
* :class:`EvaluationTask`: :func:`ortho_gym.evaluation.run_evaluation` of analytic
  controllers or of one trained residual (:class:`~ortho_gym.rl.residual.ResidualPolicySource`
  over the model bytes) on the held-out test seeds, in a scratch directory. Returned:
  ``episodes.csv``, ``summary.json``, ``summary.txt``, ``run.json`` and the traces.
* :class:`LearningTask`: a learning controller's memory (``ilc``) learned over ``trials``
  training resets (the seed stream of a residual's first training env,
  :class:`~ortho_gym.rl.envs.TrainingSeeds` with ``(seed, 0)``), from a cleared memory.
  Returned: ``memory.npz`` and ``trials.csv`` (one row per trial: its seed and figures).
* An :class:`EvaluationTask` with a :class:`MemoryFiles`: that memory *frozen* on the test
  seeds: it is loaded before every test episode, so no episode learns from another and each
  starts from the learned memory (the update at the end of an episode is thrown away).
  Returned: ``episodes.csv`` and ``summary.json``.
"""

from __future__ import annotations

import contextlib
import hashlib
import shutil
import tempfile
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: Files of a training directory that stay with the task.
TRAIN_KEPT_BACK: tuple[str, ...] = ("checkpoints", "tb", "hyperparams.yml")
#: Name of the hyperparameter file a training task writes into its working directory.
HYPERPARAMS_FILE = "hyperparams.yml"
#: Prefixes of the tasks' scratch directories in ``$TMPDIR``.
SCRATCH_PREFIXES: tuple[str, ...] = (
    "ortho_gym_train_",
    "ortho_gym_evaluate_",
    "ortho_gym_learn_",
    "ortho_gym_frozen_",
)
#: Seconds an unlocked scratch directory's lock file must be old before it is removed (its
#: process locks it microseconds after creating it; this covers that window with room).
SCRATCH_GRACE_S = 5.0


@dataclass(frozen=True)
class TrainTask:
    """One training run (one cell × training seed); fields as in ``TrainConfig``.

    hyperparams: the rl-zoo3 entry of ``env_id``. storage: a shared directory for the
    working directory (resumable), or None for a scratch one (an interrupted run restarts).
    """

    key: str
    env_id: str
    controller: str
    algo: str
    seed: int
    timesteps: int
    env_kwargs: Mapping[str, Any]
    train_env_kwargs: Mapping[str, Any]
    hyperparams: Mapping[str, Any]
    shaped_reward: tuple[float, float] | None
    critic_warmup: int
    residual_l2: float
    initial_std: float | None
    residual_init: bool
    n_envs: int
    eval_freq: int
    eval_episodes: int
    checkpoint_freq: int
    storage: str | None = None

    def identity(self) -> dict[str, Any]:
        """What a finished run must match to be kept (the storage is not part of it)."""
        record = {k: v for k, v in self.__dict__.items() if k != "storage"}
        record["env_kwargs"] = dict(self.env_kwargs)
        record["train_env_kwargs"] = dict(self.train_env_kwargs)
        record["hyperparams"] = dict(self.hyperparams)
        record["shaped_reward"] = list(self.shaped_reward) if self.shaped_reward else None
        return record


@dataclass(frozen=True)
class PolicyFiles:
    """A trained residual shipped to an evaluation: its label, base, algorithm and files."""

    label: str
    controller: str
    algo: str
    model: bytes
    vecnormalize: bytes | None

    def sha256(self) -> str:
        """SHA-256 of the model file."""
        return hashlib.sha256(self.model).hexdigest()


@dataclass(frozen=True)
class LearningTask:
    """One learned memory: ``trials`` training resets of ``controller`` from training seed
    ``seed``, with the env arguments of the test episodes (:func:`.plan.evaluation_kwargs`)."""

    key: str
    env_id: str
    controller: str
    seed: int
    trials: int
    env_kwargs: Mapping[str, Any]

    def identity(self) -> dict[str, Any]:
        """What a finished memory must match to be kept."""
        record = dict(self.__dict__)
        record["env_kwargs"] = dict(self.env_kwargs)
        return record


@dataclass(frozen=True)
class MemoryFiles:
    """A learned memory shipped to an evaluation: its label, controller and ``.npz`` bytes."""

    label: str
    controller: str
    memory: bytes

    def sha256(self) -> str:
        """SHA-256 of the memory file."""
        return hashlib.sha256(self.memory).hexdigest()


@dataclass(frozen=True)
class EvaluationTask:
    """One evaluation on the test seeds of a task: analytic controllers, one residual
    (``policy``) or one frozen learned memory (``memory``)."""

    key: str
    env_id: str
    controllers: tuple[str, ...]
    episodes: int
    seed: int
    env_kwargs: Mapping[str, Any]
    policy: PolicyFiles | None = None
    source: Mapping[str, Any] = field(default_factory=dict)
    memory: MemoryFiles | None = None

    def identity(self) -> dict[str, Any]:
        """What a finished evaluation must match to be kept."""
        return {
            "key": self.key,
            "env_id": self.env_id,
            "controllers": list(self.controllers),
            "episodes": self.episodes,
            "seed": self.seed,
            "env_kwargs": dict(self.env_kwargs),
            "policy": None
            if self.policy is None
            else {
                "label": self.policy.label,
                "controller": self.policy.controller,
                "algo": self.policy.algo,
                "model_sha256": self.policy.sha256(),
            },
            **(
                {}
                if self.memory is None
                else {
                    "memory": {
                        "label": self.memory.label,
                        "controller": self.memory.controller,
                        "memory_sha256": self.memory.sha256(),
                    }
                }
            ),
        }


Task = TrainTask | LearningTask | EvaluationTask


@dataclass(frozen=True)
class TaskResult:
    """What a task sends back: its key, the files by relative path, and what it did."""

    key: str
    files: Mapping[str, bytes]
    info: Mapping[str, Any]


def run_task(task: Task) -> TaskResult:
    """Run ``task`` here and return its files (see the module docstring)."""
    if isinstance(task, TrainTask):
        return run_training(task)
    if isinstance(task, LearningTask):
        return run_learning(task)
    if task.memory is not None:
        return run_memory_evaluation(task)
    return run_evaluation_task(task)


# ---------------------------------------------------------------------------- working directories
def storage_directory(task: TrainTask) -> Path:
    """The working directory of ``task`` under its storage: ``<storage>/<task key>``
    (resolved; ``ValueError`` when the key leads outside the storage)."""
    from ortho_gym.files import path_inside

    if task.storage is None:
        raise ValueError(f"{task.key} has no storage")
    return path_inside(Path(str(task.storage)), task.key)


def remove_abandoned_scratch() -> list[Path]:
    """Remove the scratch directories of dead processes from ``$TMPDIR`` (module docstring);
    returns those removed."""
    from ortho_gym.files import remove_if_abandoned

    root = Path(tempfile.gettempdir())
    candidates = sorted(p for prefix in SCRATCH_PREFIXES for p in root.glob(f"{prefix}*"))
    return [p for p in candidates if p.is_dir() and remove_if_abandoned(p, SCRATCH_GRACE_S)]


@contextlib.contextmanager
def scratch_directory(prefix: str) -> Iterator[Path]:
    """A fresh directory in ``$TMPDIR``, locked while the block runs and removed after it;
    the abandoned ones of killed processes are removed first."""
    from ortho_gym.files import directory_lock

    remove_abandoned_scratch()
    work = Path(tempfile.mkdtemp(prefix=prefix)).resolve()
    try:
        with directory_lock(work, "ortho-gym benchmark task"):
            yield work
    finally:
        shutil.rmtree(work, ignore_errors=True)


@contextlib.contextmanager
def training_directory(task: TrainTask) -> Iterator[Path]:
    """Where ``task`` trains: its storage directory (kept), or a scratch one."""
    if task.storage is None:
        with scratch_directory(SCRATCH_PREFIXES[0]) as work:
            yield work
        return
    work = storage_directory(task)
    work.mkdir(parents=True, exist_ok=True)
    yield work


# ---------------------------------------------------------------------------- training
def run_training(task: TrainTask) -> TaskResult:
    """Train the residual of ``task`` (resuming from ``storage`` when a checkpoint is there)."""
    with training_directory(task) as work:
        return _train_in(task, work)


def _train_in(task: TrainTask, work: Path) -> TaskResult:
    """Train ``task`` in the working directory ``work``."""
    import yaml

    from ortho_gym.rl.envs import ShapedRewardConfig
    from ortho_gym.rl.train import CONFIG_FILE, TrainConfig, latest_checkpoint, train

    hyperparams = work / HYPERPARAMS_FILE
    hyperparams.write_text(
        yaml.safe_dump({task.env_id: dict(task.hyperparams)}, sort_keys=True),
        encoding="utf-8",
    )
    config = TrainConfig(
        env_id=task.env_id,
        out_dir=work,
        controller=task.controller,
        algo=task.algo,
        timesteps=task.timesteps,
        seed=task.seed,
        n_envs=task.n_envs,
        env_kwargs=dict(task.env_kwargs),
        train_env_kwargs=dict(task.train_env_kwargs),
        hyperparams_file=hyperparams,
        eval_freq=task.eval_freq,
        eval_episodes=task.eval_episodes,
        checkpoint_freq=task.checkpoint_freq,
        residual_init=task.residual_init,
        initial_std=task.initial_std,
        critic_warmup=task.critic_warmup,
        residual_l2=task.residual_l2,
        shaped_reward=None
        if task.shaped_reward is None
        else ShapedRewardConfig(*task.shaped_reward),
        progress=False,
    )
    resume = (work / CONFIG_FILE).exists() and latest_checkpoint(work) is not None
    try:
        outcome = train(config, resume=resume, overwrite=not resume)
    except ValueError:
        if not resume:
            raise
        # a checkpoint of another configuration or a broken one: start again
        outcome = train(config, resume=False, overwrite=True)
    files = _collect(work, exclude=TRAIN_KEPT_BACK)
    info = {
        "timesteps": outcome.timesteps,
        "resumed_from": outcome.resumed_from,
        "wall_time_s": round(outcome.wall_time_s, 3),
    }
    return TaskResult(task.key, files, info)


# ---------------------------------------------------------------------------- evaluation
def run_evaluation_task(task: EvaluationTask) -> TaskResult:
    """Evaluate the contenders of ``task`` on its test seeds (a fresh scratch directory)."""
    from ortho_gym.evaluation import EvaluationConfig, RunOptions, run_evaluation
    from ortho_gym.rl.residual import VECNORMALIZE_FILE, ResidualPolicySource

    with scratch_directory(SCRATCH_PREFIXES[1]) as work:
        policies: tuple[ResidualPolicySource, ...] = ()
        if task.policy is not None:
            model_dir = work / "model"
            model_dir.mkdir()
            model = model_dir / "model.zip"
            model.write_bytes(task.policy.model)
            stats = None
            if task.policy.vecnormalize is not None:
                stats = model_dir / VECNORMALIZE_FILE
                stats.write_bytes(task.policy.vecnormalize)
            policies = (
                ResidualPolicySource(
                    name=task.policy.label,
                    controller=task.policy.controller,
                    model_path=str(model),
                    algo=task.policy.algo,
                    vecnormalize_path=str(stats) if stats else None,
                    sha256=task.policy.sha256(),
                ),
            )
        config = EvaluationConfig(
            env_ids=(task.env_id,),
            controllers=task.controllers,
            episodes=task.episodes,
            seed=task.seed,
            env_kwargs=dict(task.env_kwargs),
            policies=policies,
        )
        out = work / "evaluation"
        outcome = run_evaluation(
            config, RunOptions(out_dir=out, plots=False, workers=1, progress=False)
        )
        if outcome.errors:
            raise RuntimeError("\n".join(outcome.errors))
        files = _collect(out, exclude=())
        return TaskResult(task.key, files, {"episodes": outcome.ran})


# ---------------------------------------------------------------------------- learned memories
#: The learned memory, in a learning task's files.
MEMORY_FILE = "memory.npz"
#: One row per training trial of a learning task.
TRIALS_FILE = "trials.csv"
#: The warning the env gives a learning controller with ``randomize=True`` (the benchmark
#: randomizes its start on purpose: the same start states as every other contender).
RANDOMIZE_WARNING = r"controller .* learns from trial to trial"


def _learning_env(env_id: str, controller: str, env_kwargs: Mapping[str, Any]) -> Any:
    """``gymnasium.make`` of a learning controller, without the randomize warning."""
    import warnings

    import gymnasium as gym

    import ortho_gym  # noqa: F401 (registers the ids)

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=RANDOMIZE_WARNING, category=UserWarning)
        return gym.make(env_id, controller=controller, **dict(env_kwargs))


def learning_seeds(seed: int, trials: int) -> list[int]:
    """The reset seeds of the ``trials`` training trials of training seed ``seed``.

    The stream of :class:`~ortho_gym.rl.envs.TrainingSeeds` for ``(seed, rank 0)``: the
    resets a residual's first training env draws, in ``[0, TRAIN_SEED_LIMIT)``.
    """
    import numpy as np

    from ortho_gym.rl.envs import TRAIN_SEED_LIMIT

    rng = np.random.default_rng([int(seed), 0])
    return [int(rng.integers(0, TRAIN_SEED_LIMIT)) for _ in range(trials)]


def run_learning(task: LearningTask) -> TaskResult:
    """Learn the memory of ``task``: its trials in order from a cleared memory, then save it."""
    import csv
    import io
    import time

    from ortho_gym.evaluation.episode import contact_env, run_episode

    start = time.perf_counter()
    env = _learning_env(task.env_id, task.controller, task.env_kwargs)
    scratch = contextlib.ExitStack()
    work = scratch.enter_context(scratch_directory(SCRATCH_PREFIXES[2]))
    try:
        table = io.StringIO()
        writer = csv.writer(table, lineterminator="\n")
        writer.writerow(["trial", "seed", "episode_cost", "rms_tangential_error_mm", "failure"])
        for trial, seed in enumerate(learning_seeds(task.seed, task.trials)):
            run = run_episode(env, None, seed=seed, options={"reset_learning": trial == 0})
            m = run.metrics
            writer.writerow(
                [trial, seed, repr(float(m["episode_cost"])),
                 repr(float(m["rms_tangential_error_mm"])), m.get("failure") or ""]
            )  # fmt: skip
        memory = work / MEMORY_FILE
        contact_env(env).controller.save(memory)
        files = {MEMORY_FILE: memory.read_bytes(), TRIALS_FILE: table.getvalue().encode()}
    finally:
        env.close()
        scratch.close()
    info = {"trials": task.trials, "wall_time_s": round(time.perf_counter() - start, 3)}
    return TaskResult(task.key, files, info)


def run_memory_evaluation(task: EvaluationTask) -> TaskResult:
    """The memory of ``task`` frozen on its test seeds (loaded again before every episode)."""
    from ortho_gym.evaluation.episode import contact_env, run_episode
    from ortho_gym.evaluation.results import (
        EPISODES_FILE,
        SUMMARY_FILE,
        EpisodeWriter,
        read_episodes,
        summarize,
        summary_json,
    )
    from ortho_gym.evaluation.workers import EpisodeResult
    from ortho_gym.files import write_json_atomic

    memory = task.memory
    if memory is None:
        raise ValueError(f"{task.key}: a memory evaluation needs a memory")
    env = _learning_env(task.env_id, memory.controller, task.env_kwargs)
    scratch = contextlib.ExitStack()
    work = scratch.enter_context(scratch_directory(SCRATCH_PREFIXES[3]))
    try:
        path = work / MEMORY_FILE
        path.write_bytes(memory.memory)
        controller = contact_env(env).controller
        out = work / "evaluation"
        with EpisodeWriter(out / EPISODES_FILE) as writer:
            for episode in range(task.episodes):
                controller.load(path)  # frozen: every episode starts from the learned memory
                seed = task.seed + episode
                run = run_episode(env, None, seed=seed, options={"reset_learning": False})
                result = EpisodeResult(
                    job_id=0,
                    env_id=task.env_id,
                    controller=memory.label,
                    episode=episode,
                    seed=seed,
                    trial=run.trial,
                    metrics=run.metrics,
                    wall_time_s=run.wall_time_s,
                    plant=run.plant,
                )
                writer.write(result.row())
        groups = summarize(read_episodes(out / EPISODES_FILE))
        write_json_atomic(out / SUMMARY_FILE, summary_json(groups, task.identity()))
        files = _collect(out, exclude=())
    finally:
        env.close()
        scratch.close()
    return TaskResult(task.key, files, {"episodes": task.episodes})


def _collect(directory: Path, exclude: tuple[str, ...]) -> dict[str, bytes]:
    """Every file under ``directory`` by relative path (POSIX), but the excluded top-level
    names and hidden files (locks, temporary files)."""
    files: dict[str, bytes] = {}
    for path in sorted(directory.rglob("*")):
        relative = path.relative_to(directory)
        if not path.is_file() or relative.parts[0] in exclude:
            continue
        if any(part.startswith(".") for part in relative.parts):
            continue
        files[relative.as_posix()] = path.read_bytes()
    return files

"""The benchmark's units of work, as run by a worker: a training run and an evaluation.

A task is a frozen, picklable record; :func:`run_task` runs it in whatever process it lands
in (this one, a pool worker, a Ray task on another node) and returns the files the driver
writes into the output directory, as bytes by path. A task never writes into the output
directory itself, so the same results come back from any engine, and the driver is the only
writer.

* :class:`TrainTask`: :func:`ortho_gym.rl.train.train` in a working directory: a scratch one
  deleted afterwards, or ``<storage>/train/<run id>`` with ``--storage`` (a filesystem every
  node shares), where an interrupted run resumes from its newest checkpoint. Returned: the
  final and best models, their normalisation, ``config.json`` and the learning-curve data
  (``eval/``); checkpoints, replay buffers and TensorBoard logs stay with the task.
* :class:`EvaluationTask`: :func:`ortho_gym.evaluation.run_evaluation` of analytic
  controllers or of one trained residual (:class:`~ortho_gym.rl.residual.ResidualPolicySource`
  over the model bytes) on the held-out test seeds, in a scratch directory. Returned:
  ``episodes.csv``, ``summary.json``, ``summary.txt``, ``run.json`` and the traces.
"""

from __future__ import annotations

import hashlib
import shutil
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

#: Files of a training directory that stay with the task.
TRAIN_KEPT_BACK: tuple[str, ...] = ("checkpoints", "tb", "hyperparams.yml")
#: Name of the hyperparameter file a training task writes into its working directory.
HYPERPARAMS_FILE = "hyperparams.yml"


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
class EvaluationTask:
    """One evaluation: analytic controllers, or one residual, on the test seeds of a task."""

    key: str
    env_id: str
    controllers: tuple[str, ...]
    episodes: int
    seed: int
    env_kwargs: Mapping[str, Any]
    policy: PolicyFiles | None = None
    source: Mapping[str, Any] = field(default_factory=dict)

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
        }


Task = TrainTask | EvaluationTask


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
    return run_evaluation_task(task)


# ---------------------------------------------------------------------------- training
def run_training(task: TrainTask) -> TaskResult:
    """Train the residual of ``task`` (resuming from ``storage`` when a checkpoint is there)."""
    import yaml

    from ortho_gym.rl.envs import ShapedRewardConfig
    from ortho_gym.rl.train import CONFIG_FILE, TrainConfig, latest_checkpoint, train

    scratch = task.storage is None
    if scratch:
        work = Path(tempfile.mkdtemp(prefix="ortho_gym_train_"))
    else:
        work = Path(str(task.storage)) / "train" / task.key
        work.mkdir(parents=True, exist_ok=True)
    try:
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
    finally:
        if scratch:
            shutil.rmtree(work, ignore_errors=True)


# ---------------------------------------------------------------------------- evaluation
def run_evaluation_task(task: EvaluationTask) -> TaskResult:
    """Evaluate the contenders of ``task`` on its test seeds (a fresh scratch directory)."""
    from ortho_gym.evaluation import EvaluationConfig, RunOptions, run_evaluation
    from ortho_gym.rl.residual import VECNORMALIZE_FILE, ResidualPolicySource

    work = Path(tempfile.mkdtemp(prefix="ortho_gym_evaluate_"))
    try:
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
    finally:
        shutil.rmtree(work, ignore_errors=True)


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

"""Training callbacks: validation on held-out seeds, checkpoints that resume, a progress bar.

Each callback counts in environment steps of the whole run, so a resumed run evaluates and
saves at the same steps as one that was never interrupted.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, CheckpointCallback, EvalCallback
from tqdm import tqdm

from .checkpoints import CHECKPOINT_PREFIX, write_checkpoint
from .residual import VECNORMALIZE_FILE

#: Episode metrics averaged over the validation episodes and logged (``eval/<name>``).
LOGGED_METRICS: tuple[str, ...] = (
    "episode_cost",
    "rms_tangential_error_mm",
    "rms_force_error_N",
    "contact_ratio",
)
#: File (next to ``evaluations.npz``) with the validation metrics of every evaluation.
EVAL_METRICS_FILE = "metrics.json"


def _mean(values: Sequence[float]) -> float | None:
    finite = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    return float(np.mean(finite)) if finite else None


class ValidationCallback(EvalCallback):
    """``EvalCallback`` on held-out seeds that also records the episodes' metrics.

    The eval env must cycle through fixed seeds (:class:`~ortho_gym.rl.envs.CycleSeeds`):
    the cycle restarts before every evaluation, so every evaluation runs the same episodes.
    Besides ``evaluations.npz`` it writes ``metrics.json`` (the mean of
    :data:`LOGGED_METRICS` and the failures per evaluation) and logs them to TensorBoard as
    ``eval/<metric>``. An evaluation also runs before the first training step (step 0: the
    residual at its initialisation, i.e. the base controller). On resume, the earlier
    evaluations are read back, so the files keep the whole curve and the best model is
    only replaced by a better one.

    Parameters
    ----------
    eval_env
        The validation vector env (one env).
    n_eval_episodes
        Episodes per evaluation (the number of validation seeds).
    eval_freq
        Environment steps between evaluations (whole run, all training envs together).
    log_dir
        Directory of ``evaluations.npz`` and ``metrics.json``.
    best_dir
        Directory of ``best_model.zip`` (and ``vecnormalize.pkl`` with normalisation).
    """

    def __init__(
        self,
        eval_env: Any,
        n_eval_episodes: int,
        eval_freq: int,
        log_dir: Path,
        best_dir: Path,
    ) -> None:
        super().__init__(
            eval_env,
            n_eval_episodes=n_eval_episodes,
            eval_freq=eval_freq,
            log_path=str(log_dir),
            best_model_save_path=str(best_dir),
            deterministic=True,
            verbose=0,
            warn=False,
        )
        self._every = int(eval_freq)
        self._log_dir = Path(log_dir)
        self._best_dir = Path(best_dir)
        self._episode_metrics: list[Mapping[str, Any]] = []
        self.metrics_history: list[dict[str, Any]] = []
        self._load_previous()

    # ------------------------------------------------------------------ resume
    def _load_previous(self) -> None:
        npz = self._log_dir / "evaluations.npz"
        if npz.exists():
            with np.load(npz) as data:
                self.evaluations_timesteps = [int(t) for t in data["timesteps"]]
                self.evaluations_results = [list(map(float, r)) for r in data["results"]]
                self.evaluations_length = [list(map(int, r)) for r in data["ep_lengths"]]
            if self.evaluations_results:
                self.best_mean_reward = max(float(np.mean(r)) for r in self.evaluations_results)
        metrics = self._log_dir / EVAL_METRICS_FILE
        if metrics.exists():
            self.metrics_history = list(json.loads(metrics.read_text(encoding="utf-8")))

    def _init_callback(self) -> None:
        import warnings

        with warnings.catch_warnings():
            # A threaded or subprocess vector env for training and a DummyVecEnv for validation
            # is intended; the normalisation statistics are synchronised by EvalCallback
            # either way.
            warnings.filterwarnings("ignore", message="Training and eval env are not of the same")
            super()._init_callback()

    # ------------------------------------------------------------------ schedule
    def _on_training_start(self) -> None:
        super()._on_training_start()
        if self.model.num_timesteps == 0 and not self.evaluations_timesteps:
            self.num_timesteps = 0
            self._evaluate()

    def _on_step(self) -> bool:
        n_envs = self.training_env.num_envs
        # An evaluation whenever the run's step count crosses a multiple of eval_freq.
        if self.num_timesteps // self._every > (self.num_timesteps - n_envs) // self._every:
            return self._evaluate()
        return True

    def _evaluate(self) -> bool:
        self.eval_env.env_method("restart")
        self._episode_metrics = []
        saved_freq, saved_calls = self.eval_freq, self.n_calls
        self.eval_freq, self.n_calls = 1, 0  # make EvalCallback._on_step evaluate now
        try:
            keep_going = super()._on_step()
        finally:
            self.eval_freq, self.n_calls = saved_freq, saved_calls
        return keep_going

    # ------------------------------------------------------------------ metrics
    def _log_success_callback(self, locals_: dict[str, Any], globals_: dict[str, Any]) -> None:
        super()._log_success_callback(locals_, globals_)
        info = locals_["info"]
        if locals_["done"] and "metrics" in info:
            self._episode_metrics.append(dict(info["metrics"]))
            if len(self._episode_metrics) == self.n_eval_episodes:
                self._record_metrics()

    def _record_metrics(self) -> None:
        episodes = self._episode_metrics
        entry: dict[str, Any] = {"timesteps": int(self.num_timesteps)}
        for name in LOGGED_METRICS:
            value = _mean([float(m[name]) for m in episodes])
            entry[name] = value
            if value is not None:
                self.logger.record(f"eval/{name}", value)
        entry["failures"] = sum(1 for m in episodes if m.get("failure"))
        self.logger.record("eval/failures", entry["failures"])
        self.metrics_history.append(entry)
        from ortho_gym.files import write_json_atomic

        write_json_atomic(self._log_dir / EVAL_METRICS_FILE, self.metrics_history)

    def save_best_normalization(self) -> None:
        """Store the VecNormalize statistics of the best model next to it (if any)."""
        vec_normalize = self.model.get_vec_normalize_env()
        if vec_normalize is not None:
            vec_normalize.save(str(self._best_dir / VECNORMALIZE_FILE))


class _SaveBestNormalization(BaseCallback):
    """Called on a new best model: saves its VecNormalize statistics next to it."""

    def __init__(self) -> None:
        super().__init__(verbose=0)
        self.owner: ValidationCallback | None = None

    def _on_step(self) -> bool:
        if self.owner is not None:
            self.owner.save_best_normalization()
        return True


def validation_callback(
    eval_env: Any, n_eval_episodes: int, eval_freq: int, log_dir: Path, best_dir: Path
) -> ValidationCallback:
    """A :class:`ValidationCallback` that also keeps the normalisation of its best model."""
    on_best = _SaveBestNormalization()
    callback = ValidationCallback(eval_env, n_eval_episodes, eval_freq, log_dir, best_dir)
    callback.callback_on_new_best = on_best
    on_best.owner = callback
    return callback


class ResumableCheckpoint(CheckpointCallback):
    """Checkpoints every ``save_freq`` environment steps of the run (not of this call).

    A checkpoint is written at the end of the rollout in which the step count crosses a
    multiple of ``save_freq`` (N is the step count then): ``rl_model_<N>_steps.zip`` with, for
    off-policy algorithms, the replay buffer ``rl_model_replay_buffer_<N>_steps.pkl`` and,
    with normalisation, ``rl_model_vecnormalize_<N>_steps.pkl``, then the manifest that makes
    it complete (:mod:`ortho_gym.rl.checkpoints`). The replay buffers of the two newest
    complete checkpoints are kept (they are large). :meth:`save_now` writes one at the
    current step (the end of a run).
    """

    def __init__(self, save_freq: int, save_dir: Path) -> None:
        super().__init__(
            save_freq=save_freq,
            save_path=str(save_dir),
            name_prefix=CHECKPOINT_PREFIX,
            save_replay_buffer=True,
            save_vecnormalize=True,
        )
        self._every = int(save_freq)
        self._due = False
        self.last_saved: int | None = None

    def _on_step(self) -> bool:
        n_envs = self.training_env.num_envs
        if self.num_timesteps // self._every > (self.num_timesteps - n_envs) // self._every:
            self._due = True
        return True

    def _on_rollout_end(self) -> None:
        # SB3 stores a step's transition after the step's callbacks: saving at the end of
        # the rollout puts every transition so far into the checkpoint's replay buffer.
        if self._due:
            self.save_now()
            self._due = False

    def save_now(self) -> None:
        """Write a checkpoint at the current step (once per step), atomically.

        See :mod:`ortho_gym.rl.checkpoints`: every file goes under a temporary name first and
        the manifest last, and the previous checkpoint's replay buffer stays until this one
        is complete.
        """
        self.num_timesteps = self.model.num_timesteps
        if self.last_saved == self.num_timesteps:
            return
        write_checkpoint(self.model, Path(self.save_path))
        self.last_saved = self.num_timesteps


class ProgressBar(BaseCallback):
    """A tqdm bar over the run's environment steps (a resumed run starts where it stopped)."""

    def __init__(self, total: int, enabled: bool = True) -> None:
        super().__init__(verbose=0)
        self._total = int(total)
        self._enabled = enabled
        self._bar: tqdm[Any] | None = None

    def _on_training_start(self) -> None:
        self._bar = tqdm(
            total=self._total,
            initial=self.model.num_timesteps,
            unit="step",
            desc="train",
            dynamic_ncols=True,
            disable=not self._enabled or None,
        )

    def _on_step(self) -> bool:
        if self._bar is not None:
            self._bar.update(self.model.num_timesteps - self._bar.n)
        return True

    def _on_training_end(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


class CriticWarmup(BaseCallback):
    """Hold the actor at its initial parameters for the first ``steps`` environment steps.

    During the warm-up the data are collected by the initial policy — the base controller
    plus exploration noise when the residual starts at zero — and only the critics (and
    SAC's entropy coefficient) learn; the actor is restored before every rollout, and once
    more when training ends inside the warm-up (the updates after the last rollout would
    otherwise reach the saved model: a run of at most ``steps`` steps ends with the actor
    exactly as it started). An actor that follows an untrained critic pushes the tool off
    the surface within a few steps, after which every episode fails at once and nothing is
    learned (observed on PolishSphere, see docs/residual_rl.md). Off-policy algorithms
    only; torch and JAX models alike (:func:`~ortho_gym.rl.algorithms.actor_access`).
    """

    def __init__(self, steps: int) -> None:
        super().__init__(verbose=0)
        self._steps = int(steps)
        self._saved: Any = None

    def _on_training_start(self) -> None:
        from .algorithms import actor_access

        if self.model.num_timesteps < self._steps:
            self._saved = actor_access(self.model).snapshot(self.model)

    def _restore(self) -> None:
        from .algorithms import actor_access

        actor_access(self.model).restore(self.model, self._saved)

    def _on_rollout_start(self) -> None:
        if self._saved is None:
            return
        self._restore()
        if self.model.num_timesteps >= self._steps:
            self._saved = None

    def _on_training_end(self) -> None:
        if self._saved is not None:
            self._restore()

    def _on_step(self) -> bool:
        return True

"""``ortho-gym train``: a stable-baselines3 residual policy on top of an analytic controller.

The policy's action is the env's residual torque, added at every physics tick to the base
controller's (``--controller``, default ``hybrid``); the policy starts at the zero action, i.e.
as the base controller (:func:`~ortho_gym.rl.residual.init_residual_policy`). The output
directory holds::

    config.json            everything the run was made with (arguments, hyperparameters,
                           seeds, versions, the steps of every segment of a resumed run)
    model.zip              the final model (and vecnormalize.pkl with normalisation)
    best/best_model.zip    the best model on the validation seeds
    checkpoints/           rl_model_<N>_steps.zip (+ replay buffer, VecNormalize)
    eval/evaluations.npz   EvalCallback's returns per evaluation; eval/metrics.json the
                           validation metrics (RMS errors, contact ratio, failures)
    tb/                    TensorBoard logs (``tensorboard --logdir DIR/tb``)

``--resume`` continues from the newest *complete* checkpoint (checkpoints are written
atomically, :mod:`ortho_gym.rl.checkpoints`; a damaged newest one is skipped): the step
count, the replay buffer (off-policy algorithms), the normalisation statistics, the
TensorBoard curve and the validation history continue; the training seeds continue on a new
stream (``seed + segment``).
"""

from __future__ import annotations

import json
import platform
import re
import subprocess
import sys
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

from .algorithms import ALGORITHMS, algorithm, configure_threads
from .checkpoints import resumable_checkpoints
from .envs import (
    TRAIN_SEED_LIMIT,
    VALIDATION_SEED_START,
    ShapedRewardConfig,
    check_env_kwargs,
    check_vec_env,
    validation_seeds,
)
from .hyperparams import OFF_POLICY, Hyperparams, check_algo, load_hyperparams
from .residual import VECNORMALIZE_FILE, residual_name

CONFIG_FILE = "config.json"
MODEL_FILE = "model.zip"
BEST_DIR = "best"
BEST_MODEL_FILE = "best_model.zip"
CHECKPOINT_DIR = "checkpoints"
EVAL_DIR = "eval"
TB_DIR = "tb"
#: Config fields that must match for ``--resume``.
RESUME_FIELDS: tuple[str, ...] = (
    "env_id",
    "controller",
    "algo",
    "seed",
    "n_envs",
    "env_kwargs",
    "train_env_kwargs",
    "residual_init",
    "initial_std",
    "critic_warmup",
    "residual_l2",
    "shaped_reward",
)
_CHECKPOINT = re.compile(r"^rl_model_(\d+)_steps\.zip$")


@dataclass(frozen=True)
class TrainConfig:
    """What ``ortho-gym train`` runs.

    Parameters
    ----------
    env_id
        A registered id (``ortho_gym.ENV_IDS``).
    out_dir
        Output directory.
    controller
        Base controller (the residual is added to its torque).
    algo
        A name of :data:`~ortho_gym.rl.algorithms.ALGORITHMS` (``"sac"``, ``"crossq"``, ...).
    timesteps
        Total environment steps of the run; None = the hyperparameters' ``n_timesteps``.
    seed
        Seed of the algorithm and of the training-seed streams.
    n_envs
        Training envs; None = the hyperparameters' ``n_envs``.
    vec_env
        How more than one training env runs: ``"thread"``, ``"process"`` or ``"auto"``
        (:func:`~ortho_gym.rl.envs.make_training_vec_env`; the same episodes either way).
    env_kwargs
        ``gymnasium.make`` arguments of the task (training and validation).
    train_env_kwargs
        Overrides of ``env_kwargs`` for the training envs only (for example a training
        ``cost_cap``); validation and ``compare`` use ``env_kwargs`` alone.
    hyperparams_file
        An rl-zoo3 YAML file, or None for the built-in defaults.
    eval_freq, eval_episodes
        Validation every ``eval_freq`` steps on ``eval_episodes`` held-out seeds.
    checkpoint_freq
        Steps between checkpoints.
    residual_init
        Start the policy at exactly the zero action (the base controller).
    initial_std
        Initial exploration standard deviation (SAC, PPO); None keeps SB3's.
    critic_warmup
        Environment steps during which the actor is held at its initialisation while the
        critics learn (off-policy algorithms; 0 = none); see
        :class:`~ortho_gym.rl.callbacks.CriticWarmup`.
    residual_l2
        Weight β of the penalty on the policy's pre-tanh mean in the actor loss, for the
        algorithms whose registry entry takes it (SAC:
        :class:`~ortho_gym.rl.algorithms.ResidualSAC`, CrossQ:
        :class:`~ortho_gym.rl.jax_algorithms.ResidualCrossQ`; 0 = the library's loss).
    shaped_reward
        Train on :class:`~ortho_gym.rl.envs.ShapedReward` instead of the env's reward
        (validation and ``compare`` use the env's reward either way).
    device, threads
        Torch device and CPU threads (JAX learners: XLA's CPU threads, set before jax is
        first imported, :func:`~ortho_gym.rl.algorithms.configure_threads`).
    progress
        Show a progress bar.
    """

    env_id: str
    out_dir: Path
    controller: str = "hybrid"
    algo: str = "sac"
    timesteps: int | None = None
    seed: int = 0
    n_envs: int | None = None
    vec_env: str = "auto"
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    train_env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    hyperparams_file: Path | None = None
    eval_freq: int = 10_000
    eval_episodes: int = 5
    checkpoint_freq: int = 20_000
    residual_init: bool = True
    initial_std: float | None = 0.1
    critic_warmup: int = 10_000
    residual_l2: float = 0.0
    shaped_reward: ShapedRewardConfig | None = None
    device: str = "cpu"
    threads: int = 1
    progress: bool = True

    def validate(self) -> None:
        """``ValueError`` for a value that cannot run."""
        check_algo(self.algo)
        if not self.residual_l2 >= 0:
            raise ValueError(f"residual_l2 must be ≥ 0, got {self.residual_l2!r}")
        if self.residual_l2 > 0 and not algorithm(self.algo).residual_l2:
            anchored = [a.name for a in ALGORITHMS.values() if a.residual_l2]
            raise ValueError(
                f"residual_l2 (--residual-l2) is implemented for {', '.join(anchored)} only, "
                f"not {self.algo!r}"
            )
        if not isinstance(self.critic_warmup, int) or self.critic_warmup < 0:
            raise ValueError(f"critic_warmup must be an integer ≥ 0, got {self.critic_warmup!r}")
        for name in ("eval_freq", "eval_episodes", "checkpoint_freq", "threads"):
            value = getattr(self, name)
            if not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer ≥ 1, got {value!r}")
        if self.timesteps is not None and self.timesteps < 1:
            raise ValueError(f"timesteps must be ≥ 1, got {self.timesteps!r}")
        if self.n_envs is not None and self.n_envs < 1:
            raise ValueError(f"n_envs must be ≥ 1, got {self.n_envs!r}")
        check_vec_env(self.vec_env)
        if not 0 <= self.seed < 2**31:
            raise ValueError(f"seed must be in [0, 2**31), got {self.seed!r}")
        if self.initial_std is not None and not self.initial_std > 0:
            raise ValueError(f"initial_std must be > 0, got {self.initial_std!r}")
        check_env_kwargs(self.env_id, self.controller, self.env_kwargs)
        if self.train_env_kwargs:
            check_env_kwargs(self.env_id, self.controller, self.training_kwargs())

    def training_kwargs(self) -> dict[str, Any]:
        """The env arguments of the training envs (``env_kwargs`` with the overrides)."""
        return {**dict(self.env_kwargs), **dict(self.train_env_kwargs)}


@dataclass(frozen=True)
class TrainOutcome:
    """What a run did: its directory, final step count, wall time of this call, files."""

    out_dir: Path
    timesteps: int
    resumed_from: int | None
    wall_time_s: float
    model_path: Path
    best_model_path: Path | None


# ---------------------------------------------------------------------------- files
def latest_checkpoint(out_dir: Path) -> tuple[int, Path] | None:
    """(steps, path) of the newest ``checkpoints/rl_model_<N>_steps.zip``, or None."""
    found = []
    for path in (Path(out_dir) / CHECKPOINT_DIR).glob("rl_model_*_steps.zip"):
        match = _CHECKPOINT.match(path.name)
        if match:
            found.append((int(match.group(1)), path))
    return max(found) if found else None


def _resumable(
    out_dir: Path, algo: str, params: Hyperparams, newest: tuple[int, Path]
) -> tuple[int, Path]:
    """The newest *complete* checkpoint with what ``algo`` needs to resume (a fallback).

    A damaged or partly written newest checkpoint (see :mod:`ortho_gym.rl.checkpoints`) is
    skipped with a warning on stderr; ``ValueError`` when none is complete.
    """
    needs = (("replay_buffer",) if algo in OFF_POLICY else ()) + (
        ("vecnormalize",) if params.normalize is not None else ()
    )
    usable = resumable_checkpoints(out_dir / CHECKPOINT_DIR, needs)
    if not usable:
        raise ValueError(
            f"--resume: {out_dir / CHECKPOINT_DIR} holds no complete checkpoint (with "
            f"{', '.join(needs) or 'its model'}); start again with --overwrite"
        )
    if usable[0][0] != newest[0]:
        print(
            f"--resume: the checkpoint at step {newest[0]} is incomplete or damaged; "
            f"resuming from step {usable[0][0]}, the newest complete one",
            file=sys.stderr,
        )
    return usable[0]


def checkpoint_companion(checkpoint: Path, kind: str) -> Path:
    """The ``replay_buffer`` or ``vecnormalize`` file of a checkpoint."""
    steps = _CHECKPOINT.match(checkpoint.name)
    if steps is None:
        raise ValueError(f"not a checkpoint file: {checkpoint}")
    return checkpoint.with_name(f"rl_model_{kind}_{steps.group(1)}_steps.pkl")


def versions() -> dict[str, str | None]:
    """Versions of Python and of the packages a run depends on."""
    out: dict[str, str | None] = {"python": platform.python_version()}
    for package in (
        "ortho-gym",
        "stable-baselines3",
        "torch",
        "gymnasium",
        "numpy",
        "pybullet",
        "pin",
        "tensorboard",
        "rl_zoo3",
        "sb3-contrib",
        "sbx-rl",
        "jax",
        "jaxlib",
        "flax",
        "optax",
    ):
        try:
            out[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            out[package] = None
    return out


def _git_revision() -> str | None:
    root = Path(__file__).resolve().parents[2]
    try:
        result = subprocess.run(
            ["git", "-C", str(root), "describe", "--always", "--dirty"],
            capture_output=True,
            text=True,
            timeout=5,
            check=False,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return result.stdout.strip() or None


def config_record(
    config: TrainConfig, params: Hyperparams, n_envs: int, timesteps: int
) -> dict[str, Any]:
    """The content of ``config.json`` (before the segments are added)."""
    record = {
        key: value for key, value in asdict(config).items() if key not in ("out_dir", "progress")
    }
    record.update(
        {
            "n_envs": n_envs,
            "timesteps": timesteps,
            "hyperparams_file": str(config.hyperparams_file) if config.hyperparams_file else None,
            "hyperparams": params.as_json(),
            "policy_name": residual_name(config.controller),
            "env_kwargs": dict(config.env_kwargs),
            "train_env_kwargs": dict(config.train_env_kwargs),
            "seeds": {
                "training": f"per reset from numpy default_rng([seed + segment, rank]) in "
                f"[0, {TRAIN_SEED_LIMIT}) (segment: 0, then 1, 2, ... per --resume)",
                "validation": list(validation_seeds(config.eval_episodes)),
                "validation_start": VALIDATION_SEED_START,
            },
            "command": sys.argv,
            "versions": versions(),
            "git": _git_revision(),
            "segments": [],
        }
    )
    return record


def read_config(out_dir: Path) -> dict[str, Any]:
    """The ``config.json`` of a training directory."""
    path = Path(out_dir) / CONFIG_FILE
    if not path.exists():
        raise ValueError(f"{out_dir} has no {CONFIG_FILE}: not a training directory")
    return dict(json.loads(path.read_text(encoding="utf-8")))


def _check_resume(previous: Mapping[str, Any], current: Mapping[str, Any], out_dir: Path) -> None:
    differing = [
        f"{key}: there {previous.get(key)!r}, now {current.get(key)!r}"
        for key in (*RESUME_FIELDS, "hyperparams")
        if json.loads(json.dumps(previous.get(key))) != json.loads(json.dumps(current.get(key)))
        and not (key == "hyperparams" and _same_but_length(previous[key], current[key]))
    ]
    if differing:
        raise ValueError(
            f"--resume: {out_dir} was trained with another configuration:\n  "
            + "\n  ".join(differing)
            + "\nuse another --out, or --overwrite to start again"
        )


def _same_but_length(previous: Mapping[str, Any], current: Mapping[str, Any]) -> bool:
    strip = {"n_timesteps", "source", "n_envs"}
    return {k: v for k, v in previous.items() if k not in strip} == {
        k: v for k, v in current.items() if k not in strip
    }


def _clear(out_dir: Path) -> None:
    """Delete what a training run writes into ``out_dir`` (nothing else)."""
    import shutil

    for name in (CONFIG_FILE, MODEL_FILE, VECNORMALIZE_FILE):
        (out_dir / name).unlink(missing_ok=True)
    for name in (BEST_DIR, CHECKPOINT_DIR, EVAL_DIR, TB_DIR):
        if (out_dir / name).is_dir():
            shutil.rmtree(out_dir / name)


# ---------------------------------------------------------------------------- training
def train(config: TrainConfig, resume: bool = False, overwrite: bool = False) -> TrainOutcome:
    """Train (or, with ``resume``, continue) a residual policy; see the module docstring.

    Raises
    ------
    ValueError
        A bad configuration, a directory of another run (without ``resume``/``overwrite``),
        or ``resume`` with nothing to resume from.
    """
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.vec_env import VecNormalize

    from ortho_gym.files import write_json_atomic

    from .callbacks import CriticWarmup, ProgressBar, ResumableCheckpoint, validation_callback
    from .envs import make_training_vec_env, make_validation_vec_env
    from .hyperparams import algo_class, algo_constructor_kwargs
    from .residual import init_residual_policy

    if resume and overwrite:
        raise ValueError("--resume and --overwrite exclude each other")
    config.validate()
    algo = check_algo(config.algo)
    out_dir = Path(config.out_dir)
    params = load_hyperparams(algo, config.env_id, config.hyperparams_file)
    n_envs = config.n_envs or params.n_envs
    timesteps = config.timesteps or params.n_timesteps
    record = config_record(config, params, n_envs, timesteps)
    checkpoint = latest_checkpoint(out_dir)
    if resume:
        previous = read_config(out_dir)
        _check_resume(previous, record, out_dir)
        if checkpoint is None:
            raise ValueError(f"--resume: {out_dir / CHECKPOINT_DIR} holds no checkpoint")
        checkpoint = _resumable(out_dir, algo, params, checkpoint)
        record["segments"] = list(previous.get("segments", []))
    elif (out_dir / CONFIG_FILE).exists() or checkpoint is not None:
        if not overwrite:
            raise ValueError(
                f"{out_dir} holds a training run; pass --resume to continue it or "
                "--overwrite to start again"
            )
        _clear(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    configure_threads(config.threads)
    segment = len(record["segments"])
    venv = make_training_vec_env(
        config.env_id,
        config.controller,
        config.training_kwargs(),
        n_envs,
        config.seed + segment,
        config.shaped_reward,
        config.vec_env,
    )
    eval_env = make_validation_vec_env(
        config.env_id, config.controller, config.env_kwargs, config.eval_episodes
    )
    try:
        if params.normalize is not None:
            if resume and checkpoint is not None:
                stats = checkpoint_companion(checkpoint[1], "vecnormalize")
                venv = VecNormalize.load(str(stats), venv)
                venv.training = True
            else:
                venv = VecNormalize(venv, gamma=_gamma(params), **params.normalize)
            eval_env = VecNormalize(eval_env, training=False, norm_reward=False)
        cls = algo_class(algo)
        start_steps = 0
        if resume and checkpoint is not None:
            start_steps, path = checkpoint
            model = cls.load(
                str(path), env=venv, device=config.device, tensorboard_log=str(out_dir / TB_DIR)
            )
            buffer = checkpoint_companion(path, "replay_buffer")
            if algo in OFF_POLICY:
                if not buffer.exists():
                    raise ValueError(f"--resume: the replay buffer {buffer} is missing")
                model.load_replay_buffer(str(buffer))
        else:
            kwargs = algo_constructor_kwargs(params, n_actions=venv.action_space.shape[0])
            if algorithm(algo).residual_l2:
                kwargs["residual_l2"] = config.residual_l2
            model = cls(
                params.policy,
                venv,
                seed=config.seed,
                device=config.device,
                tensorboard_log=str(out_dir / TB_DIR),
                verbose=0,
                **kwargs,
            )
            if config.residual_init:
                init_residual_policy(model, algo, config.initial_std)
        record["segments"].append(
            {
                "start_steps": start_steps,
                "target_steps": timesteps,
                "started": datetime.now(UTC).isoformat(timespec="seconds"),
            }
        )
        write_json_atomic(out_dir / CONFIG_FILE, record)
        checkpoints = ResumableCheckpoint(config.checkpoint_freq, out_dir / CHECKPOINT_DIR)
        validation = validation_callback(
            eval_env,
            config.eval_episodes,
            config.eval_freq,
            out_dir / EVAL_DIR,
            out_dir / BEST_DIR,
        )
        parts = [validation, checkpoints, ProgressBar(timesteps, enabled=config.progress)]
        if algo in OFF_POLICY and config.critic_warmup > 0:
            parts.insert(0, CriticWarmup(config.critic_warmup))
        callbacks = CallbackList(parts)
        started = time.perf_counter()
        remaining = max(0, timesteps - model.num_timesteps)
        if remaining > 0:
            model.learn(
                total_timesteps=remaining,
                callback=callbacks,
                reset_num_timesteps=not resume,
                tb_log_name=algo,
                progress_bar=False,
            )
        wall = time.perf_counter() - started
        if remaining > 0:
            checkpoints.save_now()
        model.save(str(out_dir / MODEL_FILE))
        vec_normalize = model.get_vec_normalize_env()
        if vec_normalize is not None:
            vec_normalize.save(str(out_dir / VECNORMALIZE_FILE))
        segment_record = record["segments"][-1]
        segment_record.update(
            {
                "end_steps": int(model.num_timesteps),
                "wall_time_s": round(wall, 2),
                "steps_per_s": round((model.num_timesteps - start_steps) / wall, 2)
                if wall > 0
                else None,
                "finished": datetime.now(UTC).isoformat(timespec="seconds"),
            }
        )
        record["timesteps_done"] = int(model.num_timesteps)
        write_json_atomic(out_dir / CONFIG_FILE, record)
    finally:
        venv.close()
        eval_env.close()
    best = out_dir / BEST_DIR / BEST_MODEL_FILE
    return TrainOutcome(
        out_dir=out_dir,
        timesteps=int(model.num_timesteps),
        resumed_from=start_steps if resume else None,
        wall_time_s=wall,
        model_path=out_dir / MODEL_FILE,
        best_model_path=best if best.exists() else None,
    )


def _gamma(params: Hyperparams) -> float:
    return float(params.algo_kwargs.get("gamma", 0.99))

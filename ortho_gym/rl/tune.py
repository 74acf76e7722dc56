"""Hyperparameter search of the residual learners (``ortho-gym tune``), with Optuna.

Why Optuna rather than Ray Tune (the ``ray`` extra is already there for the benchmark):

* rl-zoo3, whose hyperparameter files this project reads and writes, tunes with Optuna; its
  searches and ours speak the same vocabulary (TPE, median pruning, a study per env);
* a study lives in an RDB storage — a SQLite file on one machine, PostgreSQL/MySQL for a
  cluster — so it is resumable (rerunning the command adds trials to the same study) and many
  workers share it by pointing ``--storage`` at the same database, with no scheduler process;
* TPE with a median pruner on the intermediate validation costs stops poor trials early;
  Ray Tune would add a head node and its own experiment directory for the same result.

The search (:class:`SearchSpace`) is small: the learning rate (log-uniform), the env's
``action_scale`` F (N: a unit action is the joint torque a tip force F exerts; log-uniform),
the anchor ``residual_l2`` β (a choice; the algorithms that take it), the initial exploration std
``initial_std`` (log-uniform; not TD3) and the update schedule ``train_freq``/
``gradient_steps`` (a choice of pairs; off-policy algorithms).

Objective: the mean episode cost of the trained residual on the *validation* seeds
``VALIDATION_SEED_START + i`` (i < ``eval_episodes``, at most :data:`MAX_EVAL_EPISODES`), the
one the training already validates on (:mod:`ortho_gym.rl.envs`); training resets draw from
``[0, TRAIN_SEED_LIMIT)``. Both ranges lie below ``TEST_SEED_START``, where the held-out test
seeds of ``compare`` and of the benchmark start, and the search never runs an episode there
(:func:`check_seed_ranges`), so the tuned values are not fitted to the test episodes.

A trial trains in segments of ``report_every`` steps (:func:`~ortho_gym.rl.train.train` with
``resume``): after each, its latest validation cost is reported to Optuna at that step count
and the pruner may stop the trial. The value of a finished trial is its validation cost at
the end of training. Lower is better (``direction="minimize"``).

Output (``out_dir``): ``study.json`` (every trial of the study: number, state, params, value,
intermediate values) and ``best.yml``, the best parameters as an rl-zoo3 hyperparameter file
whose header says which search produced them; ``trials/<study>/<number>/`` holds each trial's
training run.
"""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from .algorithms import algorithm
from .envs import (
    TEST_SEED_START,
    TRAIN_SEED_LIMIT,
    VALIDATION_SEED_START,
    ShapedRewardConfig,
    check_env_kwargs,
    validation_seeds,
)

STUDY_FILE = "study.json"
BEST_FILE = "best.yml"
TRIALS_DIR = "trials"
#: Seconds between a running trial's heartbeats in the storage, and without one after which
#: the trial counts as failed (its worker died).
HEARTBEAT_S = 60
GRACE_PERIOD_S = 300
#: Most validation episodes of a trial (their seeds stay far below ``TEST_SEED_START``).
MAX_EVAL_EPISODES = 100
#: The update schedules searched: "train_freq x gradient_steps" (one gradient step per
#: train_freq / gradient_steps env steps).
UPDATE_CHOICES: tuple[str, ...] = ("1x1", "2x1", "4x2", "8x4")
#: The anchors β searched.
RESIDUAL_L2_CHOICES: tuple[float, ...] = (0.0, 1.0, 5.0, 20.0)
#: Every parameter the search knows.
PARAMS: tuple[str, ...] = (
    "learning_rate",
    "action_scale",
    "residual_l2",
    "initial_std",
    "train_freq_gradient_steps",
)


@dataclass(frozen=True)
class SearchSpace:
    """The ranges searched (log-uniform bounds; choices as tuples).

    ``learning_rate`` (Adam step size), ``action_scale`` (the env's argument: the tip force F,
    N, of a unit action), ``initial_std`` (std before SAC's tanh) are sampled log-uniformly in
    [low, high]; ``residual_l2`` and ``update`` from their choices.
    """

    learning_rate: tuple[float, float] = (1e-4, 1e-3)
    action_scale: tuple[float, float] = (5.0, 40.0)
    initial_std: tuple[float, float] = (0.03, 0.3)
    residual_l2: tuple[float, ...] = RESIDUAL_L2_CHOICES
    update: tuple[str, ...] = UPDATE_CHOICES


@dataclass(frozen=True)
class TuneConfig:
    """What ``ortho-gym tune`` runs.

    Parameters
    ----------
    env_id, controller, algo
        The task, the base controller and the learner (:data:`~ortho_gym.rl.algorithms.ALGORITHMS`).
    out_dir
        Where ``study.json``, ``best.yml`` and the trials' runs go.
    storage
        An Optuna storage URL (``sqlite:///study.db``, ``postgresql://…``); None: the SQLite
        file ``out_dir/study.db``.
    study_name
        The study's name in the storage (None: ``<env slug>_<controller>_<algo>``).
    trials
        Trials this call adds to the study.
    timesteps
        Environment steps of each trial.
    report_every
        Steps between the validations reported to the pruner (and the trial's segments).
    eval_episodes
        Validation episodes (seeds ``VALIDATION_SEED_START + i``).
    seed
        Seed of the sampler (offset by the trials already in the study, so a resumed study
        does not draw its first points again) and of every trial's training.
    params
        The parameters searched (a subset of :data:`PARAMS`); None: all that apply to
        ``algo`` and the env.
    hyperparams_file
        The rl-zoo3 file whose entry for ``env_id`` is the base (None: built-in defaults).
    env_kwargs
        ``gymnasium.make`` arguments of the task.
    critic_warmup, shaped_reward, threads
        As in :class:`~ortho_gym.rl.train.TrainConfig`, the same for every trial.
    """

    env_id: str
    out_dir: Path
    controller: str = "hybrid"
    algo: str = "sac"
    storage: str | None = None
    study_name: str | None = None
    trials: int = 20
    timesteps: int = 20_000
    report_every: int = 5_000
    eval_episodes: int = 5
    seed: int = 0
    params: tuple[str, ...] | None = None
    hyperparams_file: Path | None = None
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    critic_warmup: int = 2_000
    shaped_reward: ShapedRewardConfig | None = None
    space: SearchSpace = SearchSpace()
    threads: int = 1

    def validate(self) -> None:
        """``ValueError`` naming the bad value (and the valid choices) before any work."""
        _algo_name(self.algo)
        for name in ("trials", "timesteps", "report_every", "eval_episodes", "threads"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{name} must be an integer ≥ 1, got {value!r}")
        if self.report_every > self.timesteps:
            raise ValueError(
                f"report_every ({self.report_every}) must be ≤ timesteps ({self.timesteps})"
            )
        if self.eval_episodes > MAX_EVAL_EPISODES:
            raise ValueError(
                f"eval_episodes must be ≤ {MAX_EVAL_EPISODES}, got {self.eval_episodes!r}"
            )
        if not isinstance(self.critic_warmup, int) or self.critic_warmup < 0:
            raise ValueError(f"critic_warmup must be an integer ≥ 0, got {self.critic_warmup!r}")
        if not 0 <= self.seed < 2**31:
            raise ValueError(f"seed must be in [0, 2**31), got {self.seed!r}")
        if self.study_name is not None and (
            not self.study_name.strip() or Path(self.study_name).name != self.study_name
        ):
            raise ValueError(
                f"study_name must be a plain name (it names the trials' folder), "
                f"got {self.study_name!r}"
            )
        check_env_kwargs(self.env_id, self.controller, self.env_kwargs)
        searched(self)
        check_seed_ranges(self.eval_episodes)

    def name(self) -> str:
        """The study name (``study_name`` or ``<env slug>_<controller>_<algo>``)."""
        slug = self.env_id.rsplit("/", 1)[-1]
        return self.study_name or f"{slug}_{self.controller}_{_algo_name(self.algo)}"

    def storage_url(self) -> str:
        """The storage URL (default: ``sqlite:///<out_dir>/study.db``)."""
        return self.storage or f"sqlite:///{Path(self.out_dir).resolve() / 'study.db'}"


def applicable(algo: str) -> tuple[str, ...]:
    """The parameters of :data:`PARAMS` that ``algo`` takes."""
    entry = algorithm(algo)
    out = ["learning_rate", "action_scale"]
    if entry.residual_l2:
        out.append("residual_l2")
    if entry.name != "td3":  # TD3's policy is deterministic: no exploration std
        out.append("initial_std")
    if entry.off_policy:
        out.append("train_freq_gradient_steps")
    return tuple(p for p in PARAMS if p in out)


def searched(config: TuneConfig) -> tuple[str, ...]:
    """The parameters the search varies; ``ValueError`` naming one unknown or inapplicable."""
    valid = applicable(config.algo)
    if config.params is None:
        return valid
    for name in config.params:
        if name not in PARAMS:
            raise ValueError(f"unknown parameter {name!r}; valid: {', '.join(PARAMS)}")
        if name not in valid:
            raise ValueError(
                f"parameter {name!r} does not apply to {config.algo!r}; valid: {', '.join(valid)}"
            )
    if not config.params:
        raise ValueError(f"params: at least one of {', '.join(valid)}")
    return tuple(dict.fromkeys(config.params))


def check_seed_ranges(eval_episodes: int) -> None:
    """``ValueError`` unless the training and validation seeds lie below the test seeds."""
    last = validation_seeds(eval_episodes)[-1]
    if not (TRAIN_SEED_LIMIT <= VALIDATION_SEED_START and last < TEST_SEED_START):
        raise ValueError(
            f"the validation seeds {VALIDATION_SEED_START}..{last} reach the test seeds "
            f"(from {TEST_SEED_START})"
        )


# ---------------------------------------------------------------------------- one trial
def base_entry(config: TuneConfig) -> dict[str, Any]:
    """The hyperparameter entry the trials start from (the file's for ``env_id``, or the
    built-in one), checked."""
    from .hyperparams import default_entry, parse_entry, read_hyperparams_file

    algo = _algo_name(config.algo)
    if config.hyperparams_file is None:
        entry = default_entry(algo)
    else:
        entries = read_hyperparams_file(Path(config.hyperparams_file))
        if config.env_id not in entries:
            raise ValueError(
                f"{config.hyperparams_file} has no entry for {config.env_id!r}; its entries: "
                f"{', '.join(entries) or 'none'}"
            )
        entry = dict(entries[config.env_id])
    parse_entry(algo, entry, str(config.hyperparams_file or "built-in defaults"))
    return entry


def suggest(trial: Any, names: Sequence[str], space: SearchSpace) -> dict[str, Any]:
    """The trial's values of the searched parameters (Optuna's ``suggest_*``)."""
    out: dict[str, Any] = {}
    if "learning_rate" in names:
        out["learning_rate"] = trial.suggest_float("learning_rate", *space.learning_rate, log=True)
    if "action_scale" in names:
        out["action_scale"] = trial.suggest_float("action_scale", *space.action_scale, log=True)
    if "residual_l2" in names:
        out["residual_l2"] = trial.suggest_categorical("residual_l2", list(space.residual_l2))
    if "initial_std" in names:
        out["initial_std"] = trial.suggest_float("initial_std", *space.initial_std, log=True)
    if "train_freq_gradient_steps" in names:
        out["train_freq_gradient_steps"] = trial.suggest_categorical(
            "train_freq_gradient_steps", list(space.update)
        )
    return out


def entry_with(entry: Mapping[str, Any], values: Mapping[str, Any]) -> dict[str, Any]:
    """The hyperparameter entry with the learning rate and update schedule of ``values``."""
    out = dict(entry)
    if "learning_rate" in values:
        out["learning_rate"] = float(values["learning_rate"])
    if "train_freq_gradient_steps" in values:
        freq, steps = str(values["train_freq_gradient_steps"]).split("x")
        out["train_freq"], out["gradient_steps"] = int(freq), int(steps)
    return out


def train_options(config: TuneConfig, values: Mapping[str, Any]) -> dict[str, Any]:
    """The ``TrainConfig`` fields a trial's values set (``residual_l2``, ``initial_std``,
    and ``action_scale`` in the env arguments)."""
    from .train import TrainConfig

    defaults = TrainConfig(env_id=config.env_id, out_dir=Path("."))
    env_kwargs = dict(config.env_kwargs)
    if "action_scale" in values:
        env_kwargs["action_scale"] = float(values["action_scale"])
    return {
        "env_kwargs": env_kwargs,
        "residual_l2": float(values.get("residual_l2", defaults.residual_l2)),
        "initial_std": float(values.get("initial_std", defaults.initial_std or 0.1)),
    }


def last_validation_cost(run_dir: Path) -> float:
    """The mean episode cost of the newest validation in ``run_dir/eval/metrics.json``."""
    from ortho_gym.files import read_json

    from .callbacks import EVAL_METRICS_FILE

    history = read_json(Path(run_dir) / "eval" / EVAL_METRICS_FILE)
    cost = history[-1].get("episode_cost") if history else None
    if cost is None or not math.isfinite(float(cost)):
        raise ValueError(f"{run_dir}: no finite validation cost in {EVAL_METRICS_FILE}")
    return float(cost)


def run_trial(config: TuneConfig, trial: Any, entry: Mapping[str, Any]) -> float:
    """Train one trial in segments of ``report_every`` steps, reporting each validation cost;
    ``optuna.TrialPruned`` when the pruner stops it. Returns the final validation cost."""
    import optuna
    import yaml

    from ortho_gym.files import write_text_atomic

    from .train import TrainConfig, train

    values = suggest(trial, searched(config), config.space)
    run_dir = Path(config.out_dir) / TRIALS_DIR / config.name() / str(trial.number)
    run_dir.mkdir(parents=True, exist_ok=True)
    hyperparams = run_dir / "hyperparams.yml"
    write_text_atomic(
        hyperparams, yaml.safe_dump({config.env_id: entry_with(entry, values)}, sort_keys=False)
    )
    train_config = TrainConfig(
        env_id=config.env_id,
        out_dir=run_dir / "run",
        controller=config.controller,
        algo=config.algo,
        seed=config.seed,
        n_envs=1,
        hyperparams_file=hyperparams,
        eval_freq=config.report_every,
        eval_episodes=config.eval_episodes,
        checkpoint_freq=config.timesteps,
        critic_warmup=config.critic_warmup,
        shaped_reward=config.shaped_reward,
        threads=config.threads,
        progress=False,
        **train_options(config, values),
    )
    cost = math.nan
    try:
        for steps in segment_ends(config.timesteps, config.report_every):
            train(replace(train_config, timesteps=steps), resume=steps > config.report_every)
            cost = last_validation_cost(train_config.out_dir)
            trial.report(cost, steps)
            if steps < config.timesteps and trial.should_prune():
                raise optuna.TrialPruned(f"validation cost {cost:.4g} at step {steps}")
    finally:
        drop_replay_buffers(train_config.out_dir)
    return cost


def drop_replay_buffers(run_dir: Path) -> None:
    """Delete a trial's checkpointed replay buffers once it ended (the buffer is only for
    resuming, which an ended trial never does; at the default 200 000 transitions one is
    ~90 MB on PolishSphere). The models, validation metrics and logs stay."""
    from .train import CHECKPOINT_DIR

    for path in (Path(run_dir) / CHECKPOINT_DIR).glob("rl_model_replay_buffer_*_steps.pkl"):
        path.unlink(missing_ok=True)


def segment_ends(timesteps: int, every: int) -> list[int]:
    """Step counts at which a trial reports: every ``every`` steps, and ``timesteps``."""
    ends = list(range(every, timesteps + 1, every))
    return ends if ends and ends[-1] == timesteps else [*ends, timesteps]


# ---------------------------------------------------------------------------- the study
def open_study(config: TuneConfig) -> Any:
    """The study of ``config`` in its storage (created, or loaded to continue)."""
    import optuna

    Path(config.out_dir).mkdir(parents=True, exist_ok=True)
    # A trial whose worker died (no heartbeat for GRACE_PERIOD_S) is marked failed when a
    # worker next starts, instead of staying "running" in the shared storage forever.
    with warnings.catch_warnings():  # the heartbeat is "experimental" in Optuna 5
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        storage = optuna.storages.RDBStorage(
            config.storage_url(), heartbeat_interval=HEARTBEAT_S, grace_period=GRACE_PERIOD_S
        )
    existing = 0
    names = {s.study_name for s in optuna.get_all_study_summaries(storage)}
    if config.name() in names:
        existing = len(optuna.load_study(study_name=config.name(), storage=storage).trials)
    return optuna.create_study(
        study_name=config.name(),
        storage=storage,
        load_if_exists=True,
        direction="minimize",
        sampler=optuna.samplers.TPESampler(seed=config.seed + existing, n_startup_trials=5),
        pruner=optuna.pruners.MedianPruner(n_startup_trials=5, n_warmup_steps=config.report_every),
    )


@dataclass(frozen=True)
class TuneOutcome:
    """What a call did: the study name, trials in the study, the best value and files."""

    study_name: str
    trials: int
    best_value: float | None
    best_params: dict[str, Any]
    study_file: Path
    best_file: Path | None


def tune(config: TuneConfig) -> TuneOutcome:
    """Add ``config.trials`` trials to the study and write ``study.json`` and ``best.yml``."""
    import optuna

    config.validate()
    entry = base_entry(config)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = open_study(config)

    def write(study: Any, _trial: Any) -> None:
        write_results(config, study, entry)

    try:
        study.optimize(
            lambda trial: run_trial(config, trial, entry),
            n_trials=config.trials,
            catch=(ValueError,),
            callbacks=[write],
            gc_after_trial=True,
        )
    finally:  # also after Ctrl-C: the interrupted trial is recorded as failed
        outcome = write_results(config, study, entry)
    return outcome


def study_record(study: Any) -> dict[str, Any]:
    """``study.json``: the study's name, direction and every trial."""
    trials = [
        {
            "number": t.number,
            "state": t.state.name,
            "params": dict(t.params),
            "value": t.value,
            "intermediate_values": {str(k): v for k, v in sorted(t.intermediate_values.items())},
            "started": t.datetime_start.isoformat(timespec="seconds") if t.datetime_start else None,
            "finished": t.datetime_complete.isoformat(timespec="seconds")
            if t.datetime_complete
            else None,
            "duration_s": t.duration.total_seconds() if t.duration else None,
        }
        for t in study.trials
    ]
    best = best_trial(study)
    return {
        "study_name": study.study_name,
        "direction": study.direction.name,
        "objective": "mean episode cost on the validation seeds (lower is better)",
        "trials": trials,
        "best": None if best is None else {"number": best.number, "value": best.value},
    }


def best_trial(study: Any) -> Any:
    """The complete trial of lowest value, or None."""
    import optuna

    done = [t for t in study.trials if t.state == optuna.trial.TrialState.COMPLETE]
    return min(done, key=lambda t: t.value) if done else None


def write_results(config: TuneConfig, study: Any, entry: Mapping[str, Any]) -> TuneOutcome:
    """Write ``study.json`` and (once a trial completed) ``best.yml`` atomically."""
    from ortho_gym.files import write_json_atomic, write_text_atomic

    out = Path(config.out_dir)
    write_json_atomic(out / STUDY_FILE, study_record(study))
    best = best_trial(study)
    best_file = None
    if best is not None:
        best_file = out / BEST_FILE
        write_text_atomic(best_file, best_yaml(config, study, best, entry))
    return TuneOutcome(
        study_name=study.study_name,
        trials=len(study.trials),
        best_value=None if best is None else float(best.value),
        best_params={} if best is None else dict(best.params),
        study_file=out / STUDY_FILE,
        best_file=best_file,
    )


def best_yaml(config: TuneConfig, study: Any, best: Any, entry: Mapping[str, Any]) -> str:
    """An rl-zoo3 file with the best trial's entry, its header naming the search.

    ``residual_l2``, ``initial_std`` and ``action_scale`` are ``ortho-gym train`` options and
    an env argument, not rl-zoo3 keys, so they go into the header's command line.
    """
    import yaml

    values = dict(best.params)
    options = train_options(config, values)
    command = (
        f"ortho-gym train --env {config.env_id} --controller {config.controller} "
        f"--algo {config.algo} --hyperparams {BEST_FILE} "
        f"--residual-l2 {options['residual_l2']:g} --initial-std {options['initial_std']:g} "
        f"--critic-warmup {config.critic_warmup}"
    )
    if config.shaped_reward is not None:
        reward = config.shaped_reward
        command += f" --shaped-reward {reward.scale:g} {reward.failure_penalty:g}"
    command += "".join(
        f" {key}={json.dumps(value)}" for key, value in options["env_kwargs"].items()
    )
    count = len(study.trials)
    header = [
        f"# Tuned by ortho-gym tune (Optuna {_optuna_version()}): study {study.study_name!r}",
        f"# in {_safe_url(config.storage_url())}, {count} trial{'' if count == 1 else 's'}, "
        f"{config.timesteps} steps each, on {datetime.now(UTC).date().isoformat()}.",
        f"# Best: trial {best.number}, validation cost {best.value:.6g} (mean episode cost on "
        f"seeds {VALIDATION_SEED_START}..{VALIDATION_SEED_START + config.eval_episodes - 1}).",
        f"# Parameters: {', '.join(f'{k}={v}' for k, v in sorted(values.items()))}",
        f"# Train with: {command}",
    ]
    body = yaml.safe_dump({config.env_id: entry_with(entry, values)}, sort_keys=False)
    return "\n".join(header) + "\n" + body


def _optuna_version() -> str:
    from importlib import metadata

    return metadata.version("optuna")


def _safe_url(url: str) -> str:
    """The storage URL without a password (``user:secret@host`` → ``user:***@host``)."""
    scheme, sep, rest = url.partition("://")
    credentials, at, host = rest.rpartition("@")
    if not at or ":" not in credentials:
        return url
    return f"{scheme}{sep}{credentials.split(':', 1)[0]}:***@{host}"


def _algo_name(name: str) -> str:
    """The registry name of ``name``; ``ValueError`` naming the choices (no extra imported)."""
    return algorithm(name).name

"""What an evaluation runs: its configuration, the contenders, and the jobs planned from them.

An evaluation runs every *contender* on every env id for a number of episodes; episode i uses
``reset(seed=seed + i)`` for every contender, so contenders are compared on the same seeds.
A contender is an analytic controller run with the zero residual action, or a learned policy
(a :class:`PolicySource`, e.g. a trained residual) acting on top of its base controller. Each
episode gives one row of ``episodes.csv`` (:mod:`ortho_gym.evaluation.results`).

* A contender that does not learn across episodes is reset with ``reset_learning`` at every
  episode, so its episodes are independent of each other and of the order they run in.
* A contender whose controller learns across episodes
  (``ControllerEntry.learns_across_episodes``, e.g. ``ilc``, with or without a residual on
  top) runs its episodes as its trials, in order, in one environment, with ``reset_learning``
  at the first. Resuming such a run replays the finished trials (without writing them again)
  to rebuild the memory before the missing ones, so a resumed run gives the rows an
  uninterrupted one gives.

:func:`plan_jobs` splits the work into :class:`EpisodeJob` s (one per episode, or one per
learning sequence), which :mod:`.workers` runs in this process or in worker processes.
"""

from __future__ import annotations

import inspect
import json
from collections.abc import Mapping, Set
from dataclasses import dataclass, field, replace
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym

import ortho_gym
from ortho_gym.baselines.registry import controller_entry, controller_names, make_config
from ortho_gym.envs.contact_env import ContactEnv

from .episode import Policy

#: What ``--save-traces`` accepts: the first episode of each contender (and the last trial of
#: a learning one) as plot traces, every episode as a dataset too, or nothing.
SAVE_TRACES: tuple[str, ...] = ("first", "all", "none")
#: Env arguments the evaluation sets itself.
RESERVED_ENV_KWARGS: frozenset[str] = frozenset({"controller", "controller_params", "render_mode"})


def learns_across_episodes(name: str) -> bool:
    """Whether controller ``name`` keeps a memory from one episode to the next."""
    return controller_entry(name).learns_across_episodes


def settle_time(env_kwargs: Mapping[str, Any]) -> float:
    """The env's ``settle_time`` (s) for these arguments (its default when not given)."""
    parameter = inspect.signature(ContactEnv).parameters.get("settle_time")
    default = parameter.default if parameter is not None else 0.0
    return float(env_kwargs.get("settle_time", default))


@runtime_checkable
class PolicySource(Protocol):
    """A learned policy as a contender: picklable, loaded where its episodes run.

    name: its label in result files (e.g. ``"hybrid+residual"``); controller: the base
    controller it acts on; :meth:`identity` is what makes two sources the same policy (for
    resuming); :meth:`load` gives the policy (called once per process).
    """

    name: str
    controller: str

    def identity(self) -> Mapping[str, Any]:
        """JSON-able identity (e.g. the model file's hash)."""
        ...

    def load(self) -> Policy:
        """The policy, observation → action."""
        ...


# ---------------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class EvaluationConfig:
    """What to evaluate.

    Parameters
    ----------
    env_ids
        Registered env ids (:data:`ortho_gym.ENV_IDS`).
    controllers
        Analytic controllers (:func:`~ortho_gym.baselines.controller_names`), run with the
        zero action.
    episodes
        Episodes per env and contender.
    seed
        Episode i uses ``reset(seed=seed + i)``.
    trials
        Episodes (trials) of contenders that learn across episodes; None = ``episodes``.
    env_kwargs
        Arguments passed to ``gymnasium.make`` for every env id (JSON values).
    controller_params
        Per controller name, overrides of its config fields (JSON values).
    policies
        Learned policies, run on the same seeds as the controllers.
    """

    env_ids: tuple[str, ...]
    controllers: tuple[str, ...]
    episodes: int = 3
    seed: int = 0
    trials: int | None = None
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    controller_params: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    policies: tuple[PolicySource, ...] = ()

    def contenders(self) -> tuple[str, ...]:
        """Row labels: the controllers, then the policies."""
        return (*self.controllers, *(p.name for p in self.policies))

    def base_controller(self, label: str) -> str:
        """The env controller of contender ``label``."""
        for policy in self.policies:
            if policy.name == label:
                return policy.controller
        return label

    def policy(self, label: str) -> PolicySource | None:
        """The policy of contender ``label`` (None for an analytic controller)."""
        return next((p for p in self.policies if p.name == label), None)

    def learns(self, label: str) -> bool:
        """Whether contender ``label`` learns across episodes (its controller does)."""
        return learns_across_episodes(self.base_controller(label))

    def episodes_of(self, label: str) -> int:
        """Number of episodes run for contender ``label``."""
        if self.trials is not None and self.learns(label):
            return self.trials
        return self.episodes

    def identity(self) -> dict[str, Any]:
        """What must match for results to be resumed into the same directory.

        Env ids, contenders and episode counts may grow between runs into one directory; the
        seed, env arguments, controller parameters and the policies may not.
        """
        identity: dict[str, Any] = {
            "seed": self.seed,
            "env_kwargs": dict(self.env_kwargs),
            "controller_params": {k: dict(v) for k, v in self.controller_params.items()},
        }
        if self.policies:
            identity["policies"] = {
                p.name: {"controller": p.controller, **dict(p.identity())} for p in self.policies
            }
        return identity

    def validate(self) -> None:
        """Raise ``ValueError`` (listing the valid choices) for anything that cannot run."""
        if not self.env_ids:
            raise ValueError("no env id given")
        if not self.contenders():
            raise ValueError("no controller given")
        for env_id in self.env_ids:
            if env_id not in ortho_gym.ENV_IDS:
                raise ValueError(
                    f"unknown env id {env_id!r}; valid env ids: {', '.join(ortho_gym.ENV_IDS)}"
                )
        for name in self.controllers:
            controller_entry(name)  # ValueError listing the registered names
        for policy in self.policies:
            controller_entry(policy.controller)
            if policy.name in controller_names():
                raise ValueError(
                    f"policy name {policy.name!r} is a controller's name; choose another"
                )
        labels = self.contenders()
        if len(set(labels)) != len(labels):
            raise ValueError(f"contender names must be distinct, got {list(labels)}")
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
                # gymnasium appends the registration's whole kwargs to a TypeError
                reason = str(exc).split(" was raised from the environment creator")[0]
                raise ValueError(f"{env_id}: bad env argument: {reason}") from exc
            env.close()


# ---------------------------------------------------------------------------- jobs
@dataclass(frozen=True)
class EpisodeSpec:
    """One episode of a job.

    record: keep a per-step :class:`~ortho_gym.evaluation.results.Trace` (for the plots).
    dataset: keep the episode's dataset (:mod:`ortho_gym.evaluation.datasets`).
    video: render the episode into a video (:mod:`ortho_gym.evaluation.video`).
    replay: its row exists already: run to rebuild a learning controller's memory, or for
    the trace or dataset a finished episode lacks (``record``/``dataset``), never a row.
    """

    episode: int
    seed: int
    record: bool = False
    replay: bool = False
    dataset: bool = False
    video: bool = False


@dataclass(frozen=True)
class EpisodeJob:
    """Episodes of one env and contender, run in order in one environment.

    label: the contender's name in the rows; controller: the env's base controller;
    policy: the learned policy acting on it (None: the zero action); out_dir: the run's
    output directory (the job writes its videos there).
    """

    job_id: int
    env_id: str
    label: str
    controller: str
    episodes: tuple[EpisodeSpec, ...]
    learning: bool
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    controller_params: Mapping[str, Any] | None = None
    policy: PolicySource | None = None
    out_dir: str = ""  # where a job's videos go (the run's output directory)
    trace_rate: str = "step"  # "step" or "tick": the rate of the datasets

    @property
    def renders(self) -> bool:
        """Whether an episode of the job is filmed (its env renders ``rgb_array`` frames)."""
        return any(spec.video for spec in self.episodes)

    def env_key(self) -> str:
        """Jobs with the same key can share an environment."""
        return json.dumps(
            [
                self.env_id,
                self.controller,
                self.controller_params,
                dict(self.env_kwargs),
                self.renders,
            ],
            sort_keys=True,
        )


def plan_jobs(
    config: EvaluationConfig,
    done: set[tuple[str, str, int]],
    save_traces: str = "first",
    videos: int = 0,
    redo_datasets: Set[tuple[str, str, int]] = frozenset(),
    redo_traces: Set[tuple[str, str, int]] = frozenset(),
) -> list[EpisodeJob]:
    """The jobs that produce the rows of ``config`` missing from ``done``.

    ``done`` holds the (env id, label, episode) of the rows already written. Learning
    contenders get one job per env (their trials in order, the finished ones replayed) and
    come first, as they are the longest; the others get one job per episode. The first
    episode of each contender and the last trial of a learning one are recorded (unless
    ``save_traces`` is ``"none"``); with ``"all"`` every episode run also keeps its dataset.
    The first ``videos`` episodes of every contender are filmed (those run now).

    ``redo_datasets`` and ``redo_traces`` name finished episodes whose dataset or trace is
    to be made again (missing, unreadable, or asked for only now): they run again (a learning
    contender's replay keeps them) without writing their rows. The same seed gives the same
    episode, so the files equal an uninterrupted run's.
    """
    if save_traces not in SAVE_TRACES:
        raise ValueError(f"save_traces must be one of {SAVE_TRACES}, got {save_traces!r}")
    redo_keys = {*redo_datasets, *redo_traces}
    learning_jobs: list[EpisodeJob] = []
    other_jobs: list[EpisodeJob] = []
    for env_id in config.env_ids:
        for label in config.contenders():
            n = config.episodes_of(label)
            learning = config.learns(label)
            finished = {i for i in range(n) if (env_id, label, i) in done}
            redo = {i for i in finished if (env_id, label, i) in redo_keys}
            wanted = (set(range(n)) - finished) | redo
            if not wanted:
                continue
            params = config.controller_params.get(label)
            template = EpisodeJob(
                job_id=0,
                env_id=env_id,
                label=label,
                controller=config.base_controller(label),
                episodes=(),
                learning=learning,
                env_kwargs=dict(config.env_kwargs),
                controller_params=dict(params) if params is not None else None,
                policy=config.policy(label),
            )
            specs = [
                EpisodeSpec(
                    episode=i,
                    seed=config.seed + i,
                    record=(
                        save_traces != "none"
                        and i not in finished
                        and (i == 0 or (learning and i == n - 1))
                    )
                    or (env_id, label, i) in redo_traces,
                    replay=i in finished,
                    dataset=(save_traces == "all" and i not in finished)
                    or (env_id, label, i) in redo_datasets,
                    video=i < videos and i not in finished,
                )
                for i in range(max(wanted) + 1)
            ]
            if learning:
                learning_jobs.append(replace(template, episodes=tuple(specs)))
            else:
                chosen = [s for s in specs if s.episode in wanted]
                other_jobs += [replace(template, episodes=(s,)) for s in chosen]
    return [replace(job, job_id=k) for k, job in enumerate(learning_jobs + other_jobs)]

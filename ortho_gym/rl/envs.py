"""Environments for training and evaluating residual policies: factories, seeds, vector envs.

Seeds are split into three disjoint ranges, so the episodes a policy is selected or judged on
are never ones it was trained on:

* training: every reset of training worker ``rank`` draws its seed from a generator seeded
  with ``(seed, rank)``, uniformly in ``[0, TRAIN_SEED_LIMIT)`` (:class:`TrainingSeeds`);
* validation (the ``EvalCallback`` during training): ``VALIDATION_SEED_START + i``,
  i = 0 … n_eval − 1, the same episodes at every evaluation (:class:`CycleSeeds`);
* test (``ortho-gym compare``): ``TEST_SEED_START + i`` by default.

Vector envs are built from a picklable :class:`EnvFactory`, so ``SubprocVecEnv`` workers build
their own environments (a live env is never sent to a worker). The training envs step on
threads of the training process (:class:`~ortho_gym.rl.vec_env.ThreadedVecEnv`) or in worker
processes (``SubprocVecEnv``), the same episodes either way (:func:`make_training_vec_env`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import gymnasium as gym
import numpy as np

#: Training seeds are drawn from [0, TRAIN_SEED_LIMIT).
TRAIN_SEED_LIMIT = 1_000_000
#: First seed of the validation episodes (EvalCallback).
VALIDATION_SEED_START = 1_000_000
#: First seed of the held-out test episodes (``ortho-gym compare`` default).
TEST_SEED_START = 2_000_000
#: Env arguments the residual tools set themselves.
RESERVED_ENV_KWARGS: frozenset[str] = frozenset({"controller", "controller_params", "render_mode"})
#: ``cost_cap`` of a training env with :class:`ShapedReward` (no cap: its cost terms are raw).
UNCAPPED = 1e12
#: How the training envs run (:func:`make_training_vec_env`).
VEC_ENV_KINDS: tuple[str, ...] = ("auto", "thread", "process")


@dataclass(frozen=True)
class ShapedRewardConfig:
    """The training reward of :class:`ShapedReward`.

    Parameters
    ----------
    scale
        Factor on the env's per-step cost terms (default 0.01: the base controller's
        per-step cost of order 0.1–1).
    failure_penalty
        Reward −``failure_penalty`` on the step an episode terminates on a failure, in
        place of the env's ``cost_cap`` × (policy steps left).
    """

    scale: float = 0.01
    failure_penalty: float = 100.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.scale) and self.scale > 0):
            raise ValueError(f"reward scale must be > 0, got {self.scale!r}")
        if not (np.isfinite(self.failure_penalty) and self.failure_penalty >= 0):
            raise ValueError(f"failure penalty must be ≥ 0, got {self.failure_penalty!r}")


class ShapedReward(gym.Wrapper[Any, Any, Any, Any]):
    """Training reward: the env's cost terms without its cap, and a bounded failure penalty.

    r = −scale · (c_t + c_f + c_a) − failure_penalty · [terminated], with c_t, c_f, c_a the
    env's ``info["cost_tangential"]``, ``["cost_force"]``, ``["cost_action"]``. The env must
    be built with ``cost_cap=UNCAPPED`` (:class:`EnvFactory` does it), so the terms are the
    raw (e_t/1 mm)² and (Δf/1 N)². Why: the env's cap c_max = 10 flattens the cost above
    e_t ≈ 3.2 mm — where the base controller already is under a payload — so the reward has
    no slope to follow, and its failure term c_max × (steps left) is up to 400 times a step's
    cost, delivered at once, which swamps the critic's targets at γ = 0.95. The evaluation
    (validation and ``compare``) always uses the env's own reward and metrics.
    """

    def __init__(self, env: gym.Env[Any, Any], config: ShapedRewardConfig) -> None:
        super().__init__(env)
        self._config = config

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, env_reward, terminated, truncated, info = self.env.step(action)
        cost = info["cost_tangential"] + info["cost_force"] + info["cost_action"]
        reward = -self._config.scale * float(cost)
        if terminated:
            reward -= self._config.failure_penalty
        info["env_reward"] = float(env_reward)
        return obs, reward, terminated, truncated, info


class TrainingSeeds(gym.Wrapper[Any, Any, Any, Any]):
    """Every reset gets a seed from a stream in ``[0, TRAIN_SEED_LIMIT)``.

    The stream is ``numpy.random.default_rng([seed, rank])``; a seed passed to ``reset`` is
    replaced by the stream's next one (so training never touches the held-out ranges). The
    last seed used is in ``info["episode_seed"]``.
    """

    def __init__(self, env: gym.Env[Any, Any], seed: int, rank: int) -> None:
        super().__init__(env)
        self._rng = np.random.default_rng([int(seed), int(rank)])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        del seed
        chosen = int(self._rng.integers(0, TRAIN_SEED_LIMIT))
        obs, info = self.env.reset(seed=chosen, options=options)
        info["episode_seed"] = chosen
        return obs, info


class CycleSeeds(gym.Wrapper[Any, Any, Any, Any]):
    """Resets use ``seeds[0]``, ``seeds[1]``, … in turn; :meth:`restart` goes back to the first.

    A seed passed to ``reset`` is replaced by the next one of the cycle.
    """

    def __init__(self, env: gym.Env[Any, Any], seeds: Sequence[int]) -> None:
        super().__init__(env)
        if not seeds:
            raise ValueError("CycleSeeds needs at least one seed")
        self._seeds = tuple(int(s) for s in seeds)
        self._next = 0

    def restart(self) -> None:
        """The next reset uses the first seed again."""
        self._next = 0

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        del seed
        chosen = self._seeds[self._next % len(self._seeds)]
        self._next += 1
        obs, info = self.env.reset(seed=chosen, options=options)
        info["episode_seed"] = chosen
        return obs, info


def validation_seeds(n: int) -> tuple[int, ...]:
    """The seeds of the ``n`` validation episodes."""
    return tuple(VALIDATION_SEED_START + i for i in range(n))


@dataclass(frozen=True)
class EnvFactory:
    """Builds one environment: ``gymnasium.make(env_id, controller=..., **env_kwargs)``.

    Parameters
    ----------
    env_id
        A registered id (``ortho_gym.ENV_IDS``).
    controller
        The base controller the residual is added to.
    env_kwargs
        Further ``gymnasium.make`` arguments (JSON values).
    seeds
        ``("train", seed, rank)`` for :class:`TrainingSeeds`, ``("cycle", s0, s1, …)`` for
        :class:`CycleSeeds`, or empty for no seed wrapper.
    monitor
        Wrap in SB3's ``Monitor`` (episode returns and lengths in ``info["episode"]``).
    shaped_reward
        Train on :class:`ShapedReward` (the env is then built with ``cost_cap=UNCAPPED``).
    end_with_parent
        Called in a worker process: make it end when its parent does, on any signal,
        ``kill -9`` included (:func:`ortho_gym.processes.end_with_parent`).
    """

    env_id: str
    controller: str
    env_kwargs: Mapping[str, Any] = field(default_factory=dict)
    seeds: tuple[Any, ...] = ()
    monitor: bool = True
    shaped_reward: ShapedRewardConfig | None = None
    end_with_parent: bool = False

    def __call__(self) -> gym.Env[Any, Any]:
        if self.end_with_parent:  # a SubprocVecEnv worker: never outlive the trainer
            from ortho_gym.processes import end_with_parent

            end_with_parent()
        import ortho_gym  # noqa: F401  (registers the ids in a fresh worker process)

        kwargs = dict(self.env_kwargs)
        if self.shaped_reward is not None:
            kwargs["cost_cap"] = UNCAPPED
        env: gym.Env[Any, Any] = gym.make(self.env_id, controller=self.controller, **kwargs)
        if self.shaped_reward is not None:
            env = ShapedReward(env, self.shaped_reward)
        if self.seeds:
            kind, *values = self.seeds
            if kind == "train":
                env = TrainingSeeds(env, seed=int(values[0]), rank=int(values[1]))
            elif kind == "cycle":
                env = CycleSeeds(env, [int(v) for v in values])
            else:
                raise ValueError(f"unknown seed schedule {kind!r}; valid: 'train', 'cycle'")
        if self.monitor:
            from stable_baselines3.common.monitor import Monitor

            env = Monitor(env)
        return env


def check_env_kwargs(env_id: str, controller: str, env_kwargs: Mapping[str, Any]) -> None:
    """Build the env once (``ValueError`` for an unknown id, controller or argument)."""
    import ortho_gym

    if env_id not in ortho_gym.ENV_IDS:
        valid = ", ".join(ortho_gym.ENV_IDS)
        raise ValueError(f"unknown env id {env_id!r}; valid env ids: {valid}")
    reserved = sorted(RESERVED_ENV_KWARGS & set(env_kwargs))
    if reserved:
        raise ValueError(f"env argument(s) {reserved} are set by the tool; use --controller")
    try:
        env = gym.make(env_id, controller=controller, **dict(env_kwargs))
    except TypeError as exc:
        raise ValueError(f"{env_id}: bad env argument: {exc}") from exc
    env.close()


def check_vec_env(kind: str) -> str:
    """``kind`` if it is one of :data:`VEC_ENV_KINDS`, else ``ValueError`` naming them."""
    if kind not in VEC_ENV_KINDS:
        raise ValueError(f"unknown vec env {kind!r}; valid: {', '.join(VEC_ENV_KINDS)}")
    return kind


def make_training_vec_env(
    env_id: str,
    controller: str,
    env_kwargs: Mapping[str, Any],
    n_envs: int,
    seed: int,
    shaped_reward: ShapedRewardConfig | None = None,
    vec_env: str = "auto",
) -> Any:
    """``n_envs`` training envs: ``DummyVecEnv`` for one; above one, ``vec_env``:

    * ``"thread"``: :class:`~ortho_gym.rl.vec_env.ThreadedVecEnv`, the envs stepped at the
      same time on threads of this process (their compiled tick loops release the GIL);
    * ``"process"``: SB3's ``SubprocVecEnv``, one worker process per env, which end when
      the training process does, however it ends;
    * ``"auto"``: threads for up to :data:`~ortho_gym.rl.vec_env.THREADED_MAX_ENVS` envs,
      processes above (a step's Python part does not run in parallel on threads).

    Every kind gives the same observations, rewards and infos for the same arguments (the
    envs and their seeds are the same); only the wall time differs.
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    from .vec_env import THREADED_MAX_ENVS, ThreadedVecEnv

    check_vec_env(vec_env)
    factories = [
        EnvFactory(
            env_id,
            controller,
            dict(env_kwargs),
            seeds=("train", seed, rank),
            shaped_reward=shaped_reward,
        )
        for rank in range(n_envs)
    ]
    if n_envs == 1:
        return DummyVecEnv(factories)
    if vec_env == "thread" or (vec_env == "auto" and n_envs <= THREADED_MAX_ENVS):
        return ThreadedVecEnv(factories)
    # Workers end with the trainer, even when it is killed (timeout, a batch scheduler).
    workers = [replace(factory, end_with_parent=True) for factory in factories]
    return SubprocVecEnv(workers, start_method="spawn")


def make_validation_vec_env(
    env_id: str, controller: str, env_kwargs: Mapping[str, Any], n_episodes: int
) -> Any:
    """One env cycling through :func:`validation_seeds` (``DummyVecEnv``)."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    seeds = ("cycle", *validation_seeds(n_episodes))
    return DummyVecEnv([EnvFactory(env_id, controller, dict(env_kwargs), seeds=seeds)])

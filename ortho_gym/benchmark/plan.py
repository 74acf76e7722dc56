"""From a suite to tasks: the training runs, the evaluations, and where their files go.

Every task has a key that is also its directory under the output directory::

    train/<env>/<family>/<base>+<algo>/seed_<s>/    one training run (cell × training seed)
    eval/<env>/<family>/<controller>/               an analytic controller on the test seeds
    eval/<env>/<family>/<base>+<algo>/seed_<s>/     that run's residual on the same seeds
    train/<env>/<family>/<learner>/seed_<s>/        a learning controller's memory (ilc)
    eval/<env>/<family>/<learner>/seed_<s>/         that memory, frozen, on the same seeds

(``<env>`` is the id without ``OrthoGym/``.) Seeds: training run s uses ``seed = s`` (its
resets draw from ``[0, TRAIN_SEED_LIMIT)``), validation the first ``eval_episodes`` seeds
from ``VALIDATION_SEED_START``, and every evaluation the suite's test seeds
(``test_seed + i``, disjoint from both; checked when the suite is loaded).

One protocol for every contender: test episode i is ``reset(seed=test_seed + i)`` with the
same env arguments (:func:`evaluation_kwargs`), so every contender meets the same plant draw
and the same start state (the random joint offset included). A learning controller is
trained like a residual: its memory is learned on ``learning_trials`` training resets per
training seed (the stream a residual's first training env draws from), then evaluated
frozen, each test episode starting from the learned memory.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from ortho_gym.evaluation.results import env_slug

from .suite import Algorithm, Family, Suite
from .tasks import EvaluationTask, LearningTask, MemoryFiles, PolicyFiles, TrainTask


@dataclass(frozen=True)
class Cell:
    """One (env, family, base controller, algorithm) of the suite."""

    env_id: str
    family: Family
    base: str
    algorithm: Algorithm

    @property
    def contender(self) -> str:
        """The residual's label in the results: ``<base>+<algorithm name>``."""
        return f"{self.base}+{self.algorithm.name}"

    def train_key(self, seed: int) -> str:
        """Directory of training run ``seed``."""
        return f"train/{env_slug(self.env_id)}/{self.family.name}/{self.contender}/seed_{seed}"

    def eval_key(self, seed: int) -> str:
        """Directory of the evaluation of training run ``seed``."""
        return f"eval/{env_slug(self.env_id)}/{self.family.name}/{self.contender}/seed_{seed}"


@dataclass(frozen=True)
class LearnerRun:
    """One (env, family, learning controller) of the suite: a memory per training seed."""

    env_id: str
    family: Family
    controller: str

    def train_key(self, seed: int) -> str:
        """Directory of the memory learned with training seed ``seed``."""
        return f"train/{env_slug(self.env_id)}/{self.family.name}/{self.controller}/seed_{seed}"

    def eval_key(self, seed: int) -> str:
        """Directory of the frozen evaluation of that memory."""
        return f"eval/{env_slug(self.env_id)}/{self.family.name}/{self.controller}/seed_{seed}"


def learns(controller: str) -> bool:
    """Whether ``controller`` keeps a memory from one episode to the next (``ilc``)."""
    from ortho_gym.baselines.registry import controller_entry

    return controller_entry(controller).learns_across_episodes


def learning_controllers(suite: Suite) -> tuple[str, ...]:
    """The suite's controllers that learn across episodes, in the suite's order."""
    return tuple(c for c in suite.controllers if learns(c))


def learner_runs(suite: Suite) -> list[LearnerRun]:
    """Every (env, family, learning controller), in the suite's order."""
    return [
        LearnerRun(env_id, family, controller)
        for env_id in suite.envs
        for family in suite.families
        for controller in learning_controllers(suite)
    ]


def evaluation_kwargs(suite: Suite, family: Family) -> dict[str, Any]:
    """The env arguments of every test episode of ``family``, whatever the contender.

    ``randomize`` is stated: the env's default (True) unless the suite sets it, so a learning
    controller (whose env default is False: identical trials) starts its test episodes from
    the same random offset as everyone else.
    """
    kwargs = suite.family_kwargs(family)
    return {**kwargs, "randomize": bool(kwargs.get("randomize", True))}


def cells(suite: Suite) -> list[Cell]:
    """Every cell, in the suite's order."""
    return [
        Cell(env_id, family, base, algorithm)
        for env_id in suite.envs
        for family in suite.families
        for base in suite.base_controllers
        for algorithm in suite.algorithms
    ]


def analytic_key(env_id: str, family: Family, controller: str) -> str:
    """Directory of analytic controller ``controller``'s evaluation."""
    return f"eval/{env_slug(env_id)}/{family.name}/{controller}"


def train_task(suite: Suite, cell: Cell, seed: int, storage: str | None) -> TrainTask:
    """The training run of ``cell`` with training seed ``seed``."""
    algorithm = cell.algorithm
    shaped = algorithm.shaped_reward
    return TrainTask(
        key=cell.train_key(seed),
        env_id=cell.env_id,
        controller=cell.base,
        algo=algorithm.algo,
        seed=seed,
        timesteps=suite.timesteps,
        env_kwargs=suite.family_kwargs(cell.family),
        train_env_kwargs=dict(algorithm.train_env_kwargs),
        hyperparams={**algorithm.hyperparams_entry(cell.env_id), "n_timesteps": suite.timesteps},
        shaped_reward=None if shaped is None else (shaped.scale, shaped.failure_penalty),
        critic_warmup=algorithm.critic_warmup,
        residual_l2=algorithm.residual_l2,
        initial_std=algorithm.initial_std,
        residual_init=algorithm.residual_init,
        n_envs=algorithm.n_envs,
        eval_freq=algorithm.eval_freq,
        eval_episodes=algorithm.eval_episodes,
        checkpoint_freq=algorithm.checkpoint_freq,
        storage=storage,
    )


def analytic_tasks(suite: Suite) -> list[EvaluationTask]:
    """One evaluation per env × family × analytic controller (not the learning ones)."""
    learning = learning_controllers(suite)
    return [
        EvaluationTask(
            key=analytic_key(env_id, family, controller),
            env_id=env_id,
            controllers=(controller,),
            episodes=suite.test_episodes,
            seed=suite.test_seed,
            env_kwargs=evaluation_kwargs(suite, family),
        )
        for env_id in suite.envs
        for family in suite.families
        for controller in suite.controllers
        if controller not in learning
    ]


def learning_task(suite: Suite, run: LearnerRun, seed: int) -> LearningTask:
    """The memory of ``run`` learned with training seed ``seed``."""
    return LearningTask(
        key=run.train_key(seed),
        env_id=run.env_id,
        controller=run.controller,
        seed=seed,
        trials=suite.learning_trials,
        env_kwargs=evaluation_kwargs(suite, run.family),
    )


def memory_task(suite: Suite, run: LearnerRun, seed: int, memory: MemoryFiles) -> EvaluationTask:
    """The frozen evaluation of the memory of ``run`` learned with training seed ``seed``."""
    return EvaluationTask(
        key=run.eval_key(seed),
        env_id=run.env_id,
        controllers=(),
        episodes=suite.test_episodes,
        seed=suite.test_seed,
        env_kwargs=evaluation_kwargs(suite, run.family),
        memory=memory,
        source={"train": run.train_key(seed), "trials": suite.learning_trials},
    )


def residual_task(suite: Suite, cell: Cell, seed: int, policy: PolicyFiles) -> EvaluationTask:
    """The evaluation of training run ``seed`` of ``cell`` (its model in ``policy``)."""
    return EvaluationTask(
        key=cell.eval_key(seed),
        env_id=cell.env_id,
        controllers=(),
        episodes=suite.test_episodes,
        seed=suite.test_seed,
        env_kwargs=evaluation_kwargs(suite, cell.family),
        policy=policy,
        source={"train": cell.train_key(seed), "model": suite.model},
    )

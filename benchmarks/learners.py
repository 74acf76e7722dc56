"""The residual's learners side by side: transitions/s and where a training step goes.

The residual task of ``docs/residual_rl.md``: ``PolishSphere-v2`` (``scenario=payload``) on the
``hybrid`` base, the training's own vector env and wrappers (the residual action, the shaped
reward 0.01 / 100), every learner at the same sizes as the SB3 SAC entry of
``hyperparams/ortho_gym.yml`` ([128, 128] actor and critics, batch 256, γ 0.95, learning rate
3e-4, one gradient step every 2 env steps unless the variant says otherwise, entropy
coefficient ``auto_0.1``), the policy started at the zero residual with σ = 0.1:

* ``sb3-sac``: today's default, SB3 SAC (torch, :class:`~ortho_gym.rl.algorithms.ResidualSAC`,
  β = 5);
* ``sb3-sac tf=8 gs=4``: the same with 4 gradient steps every 8 env steps (fewer, larger
  update calls; the same updates per transition) and ``sb3-sac tf=4``: half the updates;
* ``sbx-sac``, ``sbx-crossq``, ``sbx-tqc``: sbx-rl (JAX, jit-compiled updates); CrossQ without
  target networks (its ``policy_delay`` 3, the library's), TQC with 2 critics of 25 quantiles;
* ``contrib-crossq``, ``contrib-tqc``: sb3-contrib (torch).

Each learner is built once per env count (1 and 2 envs, threads) and warmed up by
``--warmup`` steps (JAX: the first call of the update compiles it; its time is reported as
``compile s`` and left out of the rate), then the learners run ``--steps`` transitions each in
``--rounds`` interleaved rounds (the machine's speed drifts), and the table gives the median
over rounds of transitions/s and its ratio to ``sb3-sac`` at the same env count in the same
round, and the split: env (the vec env's step), updates (``model.train``), callbacks (the
training's critic warm-up and progress bar), other (action sampling, replay buffer, SB3's
loop). Torch and XLA run on one thread each (``torch.set_num_threads(1)``;
``XLA_FLAGS=--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1``, set before
jax is imported). Figures, never assertions.

``.venv/bin/python benchmarks/learners.py [--steps N] [--rounds R] [--learners ...]``
"""

from __future__ import annotations

import os

os.environ.setdefault(
    "XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
)
os.environ.setdefault("JAX_PLATFORMS", "cpu")

import argparse
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

ENV_ID = "OrthoGym/PolishSphere-v2"
ENV_KWARGS = {"scenario": "payload"}
NET = [128, 128]
COMMON: dict[str, Any] = {
    "learning_rate": 3e-4,
    "buffer_size": 200_000,
    "batch_size": 256,
    "gamma": 0.95,
    "learning_starts": 0,
    "ent_coef": "auto_0.1",
}


@dataclass(frozen=True)
class Learner:
    """One learner: its label, package (``sb3``, ``sbx``, ``contrib``), class, arguments."""

    name: str
    package: str
    algo: str
    train_freq: int = 2
    gradient_steps: int = 1
    kwargs: dict[str, Any] = field(default_factory=dict)


LEARNERS: tuple[Learner, ...] = (
    Learner("sb3-sac", "sb3", "SAC", kwargs={"tau": 0.01, "residual_l2": 5.0}),
    Learner("sb3-sac tf=8 gs=4", "sb3", "SAC", 8, 4, kwargs={"tau": 0.01, "residual_l2": 5.0}),
    Learner("sb3-sac tf=4", "sb3", "SAC", 4, kwargs={"tau": 0.01, "residual_l2": 5.0}),
    Learner("sbx-sac", "sbx", "SAC", kwargs={"tau": 0.01, "residual_l2": 5.0}),
    Learner("sbx-sac tf=8 gs=4", "sbx", "SAC", 8, 4, kwargs={"tau": 0.01, "residual_l2": 5.0}),
    Learner("sbx-crossq", "sbx", "CrossQ", kwargs={"residual_l2": 5.0}),
    Learner("sbx-crossq tf=8 gs=4", "sbx", "CrossQ", 8, 4, kwargs={"residual_l2": 5.0}),
    Learner("sbx-tqc", "sbx", "TQC", kwargs={"tau": 0.01}),
    Learner("contrib-crossq", "contrib", "CrossQ"),
    Learner("contrib-tqc", "contrib", "TQC", kwargs={"tau": 0.01}),
)


def learner_class(learner: Learner) -> type[Any]:
    """The class of ``learner`` (the residual-anchored ones where the package has them)."""
    if learner.package == "sb3":
        from ortho_gym.rl.algorithms import ResidualSAC

        return ResidualSAC
    if learner.package == "sbx":
        import sbx

        from ortho_gym.rl import jax_algorithms

        return {
            "SAC": jax_algorithms.ResidualSbxSAC,
            "CrossQ": jax_algorithms.ResidualCrossQ,
            "TQC": sbx.TQC,
        }[learner.algo]
    import sb3_contrib

    return {"CrossQ": sb3_contrib.CrossQ, "TQC": sb3_contrib.TQC}[learner.algo]


def policy_kwargs(learner: Learner) -> dict[str, Any]:
    """The same network sizes for every learner ([128, 128] actor and critics)."""
    if learner.algo == "CrossQ":
        return {"net_arch": {"pi": NET, "qf": NET}}
    if learner.algo == "TQC":
        return {"net_arch": NET, "n_critics": 2}
    return {"net_arch": NET}


class Timer:
    """Accumulated wall seconds of the parts of a run (reset per round)."""

    def __init__(self) -> None:
        self.env = 0.0
        self.updates = 0.0
        self.callbacks = 0.0
        self.first_update: float | None = None

    def reset(self) -> None:
        self.env = self.updates = self.callbacks = 0.0


@dataclass
class Run:
    """A built learner on its vec env, with its timer and callbacks."""

    learner: Learner
    n_envs: int
    model: Any
    venv: Any
    timer: Timer
    callback: Any
    rates: list[float] = field(default_factory=list)
    splits: list[tuple[float, float, float, float]] = field(default_factory=list)


def build(learner: Learner, n_envs: int) -> Run:
    """The learner's model on a timed training vec env, at the zero residual, σ = 0.1."""
    import torch
    from stable_baselines3.common.callbacks import CallbackList
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from ortho_gym.rl.algorithms import actor_access
    from ortho_gym.rl.callbacks import CriticWarmup, ProgressBar
    from ortho_gym.rl.envs import ShapedRewardConfig, make_training_vec_env

    torch.set_num_threads(1)
    timer = Timer()

    class TimedVecEnv(VecEnvWrapper):  # type: ignore[misc]
        def reset(self) -> Any:
            return self.venv.reset()

        def step_async(self, actions: Any) -> None:
            self._started = time.perf_counter()
            self.venv.step_async(actions)

        def step_wait(self) -> Any:
            out = self.venv.step_wait()
            timer.env += time.perf_counter() - self._started
            return out

    class TimedCallbacks(CallbackList):  # type: ignore[misc]
        def _timed(self, call: Callable[[], Any]) -> Any:
            started = time.perf_counter()
            out = call()
            timer.callbacks += time.perf_counter() - started
            return out

        def on_step(self) -> bool:
            return bool(self._timed(super().on_step))

        def on_rollout_start(self) -> None:
            self._timed(super().on_rollout_start)

        def on_rollout_end(self) -> None:
            self._timed(super().on_rollout_end)

    venv = TimedVecEnv(
        make_training_vec_env(
            ENV_ID,
            "hybrid",
            ENV_KWARGS,
            n_envs,
            0,
            ShapedRewardConfig(scale=0.01, failure_penalty=100.0),
            "auto",
        )
    )
    kwargs = {**COMMON, **learner.kwargs}
    model = learner_class(learner)(
        "MlpPolicy",
        venv,
        seed=0,
        device="cpu",
        verbose=0,
        train_freq=learner.train_freq,
        gradient_steps=learner.gradient_steps,
        policy_kwargs=policy_kwargs(learner),
        **kwargs,
    )
    actor_access(model).zero_residual(model, 0.1)
    train = model.train

    def timed_train(gradient_steps: int, batch_size: int = 64) -> None:
        started = time.perf_counter()
        train(gradient_steps=gradient_steps, batch_size=batch_size)
        seconds = time.perf_counter() - started
        if timer.first_update is None:
            timer.first_update = seconds
        else:
            timer.updates += seconds

    model.train = timed_train  # type: ignore[method-assign]
    # The training's callbacks: the critic warm-up (longer than the benchmark: the actor is
    # restored before every rollout, as early in a real run) and a disabled progress bar.
    callback = TimedCallbacks([CriticWarmup(10**9), ProgressBar(10**9, enabled=False)])
    return Run(learner, n_envs, model, venv, timer, callback)


def run_round(run: Run, steps: int, record: bool = True) -> None:
    """``steps`` more transitions of ``run``; its rate and split appended when ``record``."""
    run.timer.reset()
    started = time.perf_counter()
    run.model.learn(
        total_timesteps=steps,
        callback=run.callback,
        reset_num_timesteps=False,
        progress_bar=False,
    )
    total = time.perf_counter() - started
    if record:
        timer = run.timer
        other = total - timer.env - timer.updates - timer.callbacks
        run.rates.append(steps / total)
        run.splits.append(
            (timer.env / total, timer.updates / total, timer.callbacks / total, other / total)
        )


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=1000, help="transitions per learner/round")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--warmup", type=int, default=300, help="transitions before timing")
    parser.add_argument("--envs", type=int, nargs="*", default=[1, 2])
    parser.add_argument("--learners", nargs="*", default=[v.name for v in LEARNERS])
    args = parser.parse_args(argv)
    chosen = [v for v in LEARNERS if v.name in args.learners]
    unknown = sorted(set(args.learners) - {v.name for v in LEARNERS})
    if unknown:
        parser.error(f"unknown learner(s) {unknown}; valid: {[v.name for v in LEARNERS]}")
    print(f"machine: {os.cpu_count()} CPUs, load {os.getloadavg()} (1/5/15 min) at start")
    print(
        f"{ENV_ID} {ENV_KWARGS}, hybrid base, {args.rounds} rounds x {args.steps} transitions "
        f"per learner after {args.warmup} warm-up transitions\n",
        flush=True,
    )
    runs = [build(learner, n) for n in args.envs for learner in chosen]
    for run in runs:
        started = time.perf_counter()
        run_round(run, args.warmup, record=False)
        print(
            f"warm-up {run.learner.name} x{run.n_envs}: {time.perf_counter() - started:.1f} s, "
            f"first update {run.timer.first_update:.2f} s",
            flush=True,
        )
    loads = []
    for index in range(args.rounds):
        for run in runs:
            run_round(run, args.steps)
        loads.append(os.getloadavg()[0])
        print(f"round {index + 1}: load {loads[-1]:.2f}", flush=True)
    print(
        "\n| learner | envs | transitions/s (median) | ratio to sb3-sac | env | updates "
        "| callbacks | other | compile s |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for run in runs:
        base = next(r for r in runs if r.learner.name == "sb3-sac" and r.n_envs == run.n_envs)
        ratio = statistics.median(a / b for a, b in zip(run.rates, base.rates, strict=True))
        split = [statistics.median(s[i] for s in run.splits) for i in range(4)]
        compile_s = run.timer.first_update or 0.0
        print(
            f"| {run.learner.name} | {run.n_envs} | {statistics.median(run.rates):.0f} | "
            f"{ratio:.2f} | {100 * split[0]:.0f} % | {100 * split[1]:.0f} % | "
            f"{100 * split[2]:.0f} % | {100 * split[3]:.0f} % | {compile_s:.2f} |",
            flush=True,
        )
    print(f"\nload (1 min) per round: {[round(x, 2) for x in loads]}; at the end {os.getloadavg()}")
    for run in runs:
        run.venv.close()


if __name__ == "__main__":
    main()

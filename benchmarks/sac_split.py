"""Where a residual-SAC training step goes: the env or SAC's gradient updates, and what helps.

Builds the training of ``docs/residual_rl.md`` (``PolishSphere-v2``, ``scenario=payload``,
``hybrid`` base, the ``hyperparams/ortho_gym.yml`` SAC entry: [128, 128] networks, batch 256,
``train_freq: 2``, one gradient step) with the package's own pieces (training vec env,
hyperparameters, residual initialisation), and runs ``--steps`` env steps of ``model.learn``
per variant, timing

* **env**: the vec env's ``step`` (the base controller, physics, residual wrapper), wall time;
* **updates**: ``model.train`` (SAC's gradient steps), wall time;
* **other**: the rest (action sampling, replay buffer, callbacks), total minus both;

and prints env steps per second and the split for each variant:

* ``baseline``: one env, 1 torch thread, one gradient step every 2 env steps (the default);
* ``threads=2``: the same with 2 torch threads;
* ``train_freq=4``: one gradient step every 4 env steps (half the updates per transition);
* ``n_envs=2``: two envs on two threads (``ThreadedVecEnv``, the training's default for a
  few envs), one gradient step every 2 vec steps (4 transitions);
* ``n_envs=2 processes``: the same in two ``SubprocVecEnv`` workers (``--vec-env process``).

Validation and checkpoints are left out (they are the same in every variant). Figures, never
assertions; the variants run one after another, so run it on a quiet machine and read the
ratios. ``.venv/bin/python benchmarks/sac_split.py [--steps N]`` (default 3000: about 5 min).
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

ENV_ID = "OrthoGym/PolishSphere-v2"
ENV_KWARGS = {"scenario": "payload"}
HYPERPARAMS = Path(__file__).resolve().parents[1] / "hyperparams" / "ortho_gym.yml"


@dataclass(frozen=True)
class Variant:
    """One training set-up: its label, envs and how they run, torch threads, env steps per
    gradient step."""

    name: str
    n_envs: int = 1
    threads: int = 1
    train_freq: int = 2
    vec_env: str = "auto"


VARIANTS: tuple[Variant, ...] = (
    Variant("baseline"),
    Variant("threads=2", threads=2),
    Variant("train_freq=4", train_freq=4),
    Variant("n_envs=2", n_envs=2),
    Variant("n_envs=2 processes", n_envs=2, vec_env="process"),
)


@dataclass(frozen=True)
class Split:
    """Wall seconds of one variant's run: total, env steps, gradient updates; transitions."""

    total: float
    env: float
    updates: float
    transitions: int
    gradient_steps: int


def run_variant(variant: Variant, steps: int, env_id: str = ENV_ID) -> Split:
    """``steps`` transitions of residual SAC in ``variant``, timed by part."""
    import torch
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from ortho_gym.rl.envs import ShapedRewardConfig, make_training_vec_env
    from ortho_gym.rl.hyperparams import algo_class, algo_constructor_kwargs, load_hyperparams
    from ortho_gym.rl.residual import init_residual_policy

    class TimedVecEnv(VecEnvWrapper):  # type: ignore[misc]
        """Accumulates the wall time of ``step_async`` + ``step_wait``."""

        def __init__(self, venv: Any) -> None:
            super().__init__(venv)
            self.seconds = 0.0
            self._started = 0.0

        def reset(self) -> Any:
            return self.venv.reset()

        def step_async(self, actions: Any) -> None:
            self._started = time.perf_counter()
            self.venv.step_async(actions)

        def step_wait(self) -> Any:
            out = self.venv.step_wait()
            self.seconds += time.perf_counter() - self._started
            return out

    torch.set_num_threads(variant.threads)
    params = load_hyperparams("sac", ENV_ID, HYPERPARAMS)  # the v1 entry, for any --env
    venv = TimedVecEnv(
        make_training_vec_env(
            env_id,
            "hybrid",
            ENV_KWARGS,
            variant.n_envs,
            0,
            ShapedRewardConfig(scale=0.01, failure_penalty=100.0),
            variant.vec_env,
        )
    )
    try:
        kwargs = algo_constructor_kwargs(params, n_actions=venv.action_space.shape[0])
        kwargs["residual_l2"] = 5.0
        kwargs["train_freq"] = variant.train_freq
        model = algo_class("sac")(params.policy, venv, seed=0, device="cpu", verbose=0, **kwargs)
        init_residual_policy(model, "sac", 0.1)
        update_seconds = [0.0]
        done = [0]
        train = model.train

        def timed_train(gradient_steps: int, batch_size: int = 64) -> None:
            started = time.perf_counter()
            train(gradient_steps=gradient_steps, batch_size=batch_size)
            update_seconds[0] += time.perf_counter() - started
            done[0] += gradient_steps

        model.train = timed_train  # type: ignore[method-assign]
        started = time.perf_counter()
        model.learn(total_timesteps=steps, progress_bar=False)
        total = time.perf_counter() - started
        return Split(total, venv.seconds, update_seconds[0], int(model.num_timesteps), done[0])
    finally:
        venv.close()


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=3000, help="transitions per variant")
    parser.add_argument("--variants", nargs="*", default=[v.name for v in VARIANTS])
    parser.add_argument(
        "--env", default=ENV_ID, help="env id (e.g. the -v0 name when run against older code)"
    )
    args = parser.parse_args(argv)
    chosen = [v for v in VARIANTS if v.name in args.variants]
    print(f"machine: {os.cpu_count()} CPUs, load {os.getloadavg()[0]:.2f} (1 min) at start")
    print(f"{args.env} {ENV_KWARGS}, hybrid base, SAC of {HYPERPARAMS.name}, {args.steps} steps\n")
    print(
        "| variant | transitions/s | env s | updates s | other s | gradient steps "
        "| ms/update | env ms/vec step |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for variant in chosen:
        split = run_variant(variant, args.steps, args.env)
        other = split.total - split.env - split.updates
        per_update = 1e3 * split.updates / max(split.gradient_steps, 1)
        per_vec_step = 1e3 * split.env / split.transitions * variant.n_envs
        print(
            f"| {variant.name} | {split.transitions / split.total:.1f} | {split.env:.1f} "
            f"({100 * split.env / split.total:.0f} %) | {split.updates:.1f} "
            f"({100 * split.updates / split.total:.0f} %) | {other:.1f} | "
            f"{split.gradient_steps} | {per_update:.2f} | {per_vec_step:.2f} |",
            flush=True,
        )
    print(f"\nload {os.getloadavg()[0]:.2f} (1 min) at the end")


if __name__ == "__main__":
    main()

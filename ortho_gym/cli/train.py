"""``ortho-gym train``: a residual policy (stable-baselines3) on top of an analytic controller.

The training itself is :func:`ortho_gym.rl.train.train`; it needs the ``rl`` extra, imported
only when the command runs, so ``ortho-gym list`` and ``evaluate`` work without it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from ortho_gym.files import directory_lock
from ortho_gym.rl.envs import VEC_ENV_KINDS

from .common import (
    EXIT_INTERRUPTED,
    Command,
    env_kwargs_from_args,
    json_object,
    needs_rl_extra,
    usage_error,
)

if TYPE_CHECKING:
    from ortho_gym.rl.train import TrainConfig


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the ``ortho-gym train`` arguments to ``parser``."""
    parser.add_argument("--env", required=True, metavar="ID", help="env id (ortho-gym list)")
    parser.add_argument(
        "--controller",
        default="hybrid",
        metavar="NAME",
        help="base controller the residual is added to (default: hybrid)",
    )
    from ortho_gym.rl.algorithms import ALGORITHMS

    parser.add_argument(
        "--algo",
        default="sac",
        choices=tuple(ALGORITHMS),
        help="algorithm (default: sac): "
        + "; ".join(f"{a.name}: {a.summary} [{a.extra}]" for a in ALGORITHMS.values()),
    )
    parser.add_argument(
        "--timesteps",
        type=int,
        default=None,
        metavar="N",
        help="total environment steps (default: n_timesteps of the hyperparameters)",
    )
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="seed (default: 0)")
    parser.add_argument(
        "--n-envs",
        type=int,
        default=None,
        metavar="N",
        help="training envs (default: the hyperparameters', 1)",
    )
    parser.add_argument(
        "--vec-env",
        default="auto",
        choices=VEC_ENV_KINDS,
        help="more than one training env steps on threads of this process or in worker "
        "processes; auto: threads up to 4 envs (default: auto; the same episodes either way)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="output directory (default: results/train/<env>_<controller>_<algo>)",
    )
    parser.add_argument(
        "--resume", action="store_true", help="continue from the newest checkpoint in --out"
    )
    parser.add_argument("--overwrite", action="store_true", help="replace a training run in --out")
    parser.add_argument(
        "--hyperparams",
        type=Path,
        default=None,
        metavar="FILE",
        help="rl-zoo3 YAML file with an entry for --env (default: built-in defaults)",
    )
    parser.add_argument(
        "--env-kwargs",
        default=None,
        metavar="JSON",
        help='env arguments as a JSON object, e.g. \'{"scenario": "payload"}\'',
    )
    parser.add_argument(
        "--train-env-kwargs",
        default=None,
        metavar="JSON",
        help="env arguments for the training envs only (validation and compare use the "
        "task as given), e.g. '{\"cost_cap\": 100}'",
    )
    parser.add_argument(
        "--eval-freq", type=int, default=10_000, metavar="N", help="steps between validations"
    )
    parser.add_argument(
        "--eval-episodes",
        type=int,
        default=5,
        metavar="N",
        help="validation episodes (held-out seeds) per evaluation (default: 5)",
    )
    parser.add_argument(
        "--checkpoint-freq",
        type=int,
        default=20_000,
        metavar="N",
        help="steps between checkpoints (default: 20000)",
    )
    parser.add_argument(
        "--initial-std",
        type=float,
        default=0.1,
        metavar="S",
        help="initial exploration std of SAC/PPO, before SAC's tanh (default: 0.1)",
    )
    parser.add_argument(
        "--critic-warmup",
        type=int,
        default=10_000,
        metavar="N",
        help="steps with the actor held at its initialisation while the critics learn "
        "(SAC/TD3; default: 10000, 0 = none)",
    )
    parser.add_argument(
        "--no-residual-init",
        action="store_true",
        help="keep SB3's initialisation (the policy does not start at the zero action)",
    )
    parser.add_argument(
        "--residual-l2",
        type=float,
        default=0.0,
        metavar="BETA",
        help="SAC, CrossQ: weight of ‖pre-tanh mean‖² in the actor loss, anchoring the residual "
        "at the base controller (default: 0, the library's loss)",
    )
    parser.add_argument(
        "--shaped-reward",
        nargs=2,
        type=float,
        default=None,
        metavar=("SCALE", "FAILURE_PENALTY"),
        help="train on −SCALE·(uncapped cost terms) − FAILURE_PENALTY on a failure instead of "
        "the env's reward (e.g. 0.01 100); validation and compare use the env's reward",
    )
    parser.add_argument("--device", default="cpu", help="torch device (default: cpu)")
    parser.add_argument(
        "--threads",
        type=int,
        default=1,
        metavar="N",
        help="torch CPU threads; JAX learners: 1 sets XLA to one thread (default: 1)",
    )
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument(
        "overrides",
        nargs="*",
        metavar="KEY=VALUE",
        help="more env arguments (e.g. scenario=payload); VALUE is JSON when it parses",
    )


def default_out(env_id: str, controller: str, algo: str) -> Path:
    """``results/train/<env>_<controller>_<algo>``."""
    slug = env_id.rsplit("/", 1)[-1]
    return Path("results") / "train" / f"{slug}_{controller}_{algo}"


def config_from_args(args: argparse.Namespace) -> TrainConfig:
    """The :class:`~ortho_gym.rl.train.TrainConfig` of parsed ``ortho-gym train`` arguments."""
    from ortho_gym.rl.envs import ShapedRewardConfig
    from ortho_gym.rl.train import TrainConfig

    out = args.out or default_out(args.env, args.controller, args.algo)
    return TrainConfig(
        env_id=args.env,
        out_dir=out,
        controller=args.controller,
        algo=args.algo,
        timesteps=args.timesteps,
        seed=args.seed,
        n_envs=args.n_envs,
        vec_env=args.vec_env,
        env_kwargs=env_kwargs_from_args(args.env_kwargs, args.overrides),
        train_env_kwargs=json_object(args.train_env_kwargs, "--train-env-kwargs"),
        hyperparams_file=args.hyperparams,
        eval_freq=args.eval_freq,
        eval_episodes=args.eval_episodes,
        checkpoint_freq=args.checkpoint_freq,
        residual_init=not args.no_residual_init,
        initial_std=args.initial_std,
        critic_warmup=args.critic_warmup,
        residual_l2=args.residual_l2,
        shaped_reward=None
        if args.shaped_reward is None
        else ShapedRewardConfig(scale=args.shaped_reward[0], failure_penalty=args.shaped_reward[1]),
        device=args.device,
        threads=args.threads,
        progress=not args.no_progress,
    )


def run(args: argparse.Namespace) -> int:
    """Run ``ortho-gym train``; returns the exit status."""
    prog = "ortho-gym train"
    try:
        from ortho_gym.rl.train import CHECKPOINT_DIR, train
    except ImportError as exc:
        return usage_error(prog, needs_rl_extra(exc))
    try:
        config = config_from_args(args)
        with directory_lock(config.out_dir, "ortho-gym train"):
            outcome = train(config, resume=args.resume, overwrite=args.overwrite)
    except (ValueError, TypeError) as exc:  # bad arguments, also UsageError
        return usage_error(prog, str(exc))
    except KeyboardInterrupt:
        print(
            f"\ninterrupted: continue with the same command and --resume (checkpoints in "
            f"{(args.out or 'the --out directory')}/{CHECKPOINT_DIR})",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    if outcome.resumed_from is not None:
        print(f"resumed from step {outcome.resumed_from}")
    rate = ""
    if outcome.wall_time_s > 0:
        done = outcome.timesteps - (outcome.resumed_from or 0)
        rate = f" ({done / outcome.wall_time_s:.0f} steps/s)"
    print(f"trained to step {outcome.timesteps} in {outcome.wall_time_s:.0f} s{rate}")
    print(f"model: {outcome.model_path}")
    if outcome.best_model_path is not None:
        print(f"best on validation seeds: {outcome.best_model_path}")
    return 0


COMMAND = Command(
    "train",
    "train a residual policy (stable-baselines3) on top of an analytic controller",
    configure,
    run,
    description=(
        "Train a SAC/TD3/PPO residual on top of a base controller (the zero action is the "
        "base). Validates on held-out seeds during training (best model kept), writes "
        "checkpoints, TensorBoard logs, model.zip and config.json into --out; --resume "
        "continues from the newest checkpoint."
    ),
)

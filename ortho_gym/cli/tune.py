"""``ortho-gym tune``: an Optuna search of the residual's hyperparameters.

The search is :func:`ortho_gym.rl.tune.tune` (see its module for why Optuna, the space, the
seeds and the files); it needs the ``rl`` and ``tune`` extras, imported when the command runs.
Rerunning the command with the same ``--storage`` and ``--study-name`` adds trials to the
study; several machines pointing at one database search together.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .common import (
    EXIT_INTERRUPTED,
    Command,
    env_kwargs_from_args,
    split_names,
    usage_error,
)

#: Defaults of the command (one trial: 20 000 steps, a validation every 5 000).
DEFAULT_TRIALS = 20
DEFAULT_TIMESTEPS = 20_000
DEFAULT_REPORT_EVERY = 5_000


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the ``ortho-gym tune`` arguments to ``parser``."""
    from ortho_gym.rl.algorithms import ALGORITHMS
    from ortho_gym.rl.tune import PARAMS

    parser.add_argument("--env", required=True, metavar="ID", help="env id (ortho-gym list)")
    parser.add_argument(
        "--controller", default="hybrid", metavar="NAME", help="base controller (default: hybrid)"
    )
    parser.add_argument(
        "--algo",
        default="sac",
        metavar="NAME",
        help=f"one of {', '.join(ALGORITHMS)} (default: sac)",
    )
    parser.add_argument(
        "--storage",
        default=None,
        metavar="URL",
        help="Optuna storage shared by the workers: sqlite:///study.db, postgresql://... "
        "(default: sqlite:///OUT/study.db)",
    )
    parser.add_argument(
        "--study-name",
        default=None,
        metavar="NAME",
        help="study in the storage (default: <env>_<controller>_<algo>); rerunning continues it",
    )
    parser.add_argument(
        "--trials",
        type=int,
        default=DEFAULT_TRIALS,
        metavar="N",
        help=f"trials this call adds to the study (default: {DEFAULT_TRIALS})",
    )
    parser.add_argument(
        "--timesteps",
        type=int,
        default=DEFAULT_TIMESTEPS,
        metavar="N",
        help=f"environment steps per trial (default: {DEFAULT_TIMESTEPS})",
    )
    parser.add_argument(
        "--report-every",
        type=int,
        default=None,
        metavar="N",
        help="steps between the validations reported to the pruner "
        f"(default: {DEFAULT_REPORT_EVERY}, at most --timesteps)",
    )
    parser.add_argument(
        "--eval-episodes",
        type=int,
        default=5,
        metavar="N",
        help="validation episodes (seeds from 1000000; never the test seeds) (default: 5)",
    )
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="seed (default: 0)")
    parser.add_argument(
        "--params",
        default=None,
        metavar="NAMES",
        help="comma-separated parameters searched (default: all that apply to --algo): "
        f"{', '.join(PARAMS)}",
    )
    parser.add_argument(
        "--hyperparams",
        type=Path,
        default=None,
        metavar="FILE",
        help="rl-zoo3 file whose --env entry the trials start from (default: built-in)",
    )
    parser.add_argument(
        "--critic-warmup",
        type=int,
        default=2_000,
        metavar="N",
        help="steps with the actor held while the critics learn (default: 2000)",
    )
    parser.add_argument(
        "--shaped-reward",
        nargs=2,
        type=float,
        default=None,
        metavar=("SCALE", "FAILURE_PENALTY"),
        help="train on the shaped reward (as ortho-gym train; e.g. 0.01 100)",
    )
    parser.add_argument("--env-kwargs", default=None, metavar="JSON", help="env arguments (JSON)")
    parser.add_argument("--threads", type=int, default=1, metavar="N", help="CPU threads (1)")
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="directory of study.json, best.yml and the trials (default: results/tune/<study>)",
    )
    parser.add_argument(
        "overrides", nargs="*", metavar="KEY=VALUE", help="more env arguments (e.g. duration=1.0)"
    )


def run(args: argparse.Namespace) -> int:
    """Run ``ortho-gym tune``; returns the exit status."""
    prog = "ortho-gym tune"
    try:
        import optuna  # noqa: F401

        from ortho_gym.rl.envs import ShapedRewardConfig
        from ortho_gym.rl.tune import TuneConfig, tune
    except ImportError as exc:
        return usage_error(
            prog,
            f"this command needs the 'rl' and 'tune' extras ({exc}); install them with "
            'pip install -c constraints.txt -e ".[rl,tune]"',
        )
    try:
        report_every = args.report_every or min(DEFAULT_REPORT_EVERY, args.timesteps)
        config = TuneConfig(
            env_id=args.env,
            out_dir=Path("."),
            controller=args.controller,
            algo=args.algo,
            storage=args.storage,
            study_name=args.study_name,
            trials=args.trials,
            timesteps=args.timesteps,
            report_every=report_every,
            eval_episodes=args.eval_episodes,
            seed=args.seed,
            params=None if args.params is None else tuple(split_names([args.params])),
            hyperparams_file=args.hyperparams,
            env_kwargs=env_kwargs_from_args(args.env_kwargs, args.overrides),
            critic_warmup=args.critic_warmup,
            shaped_reward=None
            if args.shaped_reward is None
            else ShapedRewardConfig(*args.shaped_reward),
            threads=args.threads,
        )
        config.validate()
        out = args.out or Path("results") / "tune" / config.name()
        from dataclasses import replace

        outcome = tune(replace(config, out_dir=out))
    except (ValueError, TypeError) as exc:
        return usage_error(prog, str(exc))
    except KeyboardInterrupt:
        print("\ninterrupted: rerun the same command to continue the study", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"study {outcome.study_name}: {outcome.trials} trials")
    if outcome.best_value is not None:
        print(f"best validation cost {outcome.best_value:.6g}: {outcome.best_params}")
    print(f"study: {outcome.study_file}")
    if outcome.best_file is not None:
        print(f"best: {outcome.best_file}")
    return 0


COMMAND = Command(
    "tune",
    "search the residual's hyperparameters (Optuna) on the validation seeds",
    configure,
    run,
    description=(
        "An Optuna search (TPE, median pruning) of the learning rate, action_scale, "
        "residual_l2, initial_std and train_freq/gradient_steps of a residual learner, "
        "scored by the validation cost (seeds disjoint from the test seeds). The study lives "
        "in --storage (resumable, shareable by many workers); writes study.json and best.yml "
        "(an rl-zoo3 hyperparameter file) into --out."
    ),
)

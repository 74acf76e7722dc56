"""``ortho-gym compare``: a trained residual policy against the analytic baselines.

The comparison itself is :func:`ortho_gym.rl.compare.compare`; it needs the ``rl`` extra,
imported only when the command runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ortho_gym.evaluation import WorkerPoolError
from ortho_gym.rl.envs import TEST_SEED_START

from .common import (
    EXIT_INTERRUPTED,
    Command,
    env_kwargs_from_args,
    needs_rl_extra,
    split_names,
    usage_error,
)

if TYPE_CHECKING:
    from ortho_gym.rl.compare import CompareConfig


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the ``ortho-gym compare`` arguments to ``parser``."""
    parser.add_argument(
        "--model",
        type=Path,
        required=True,
        metavar="PATH",
        help="a model .zip or a training folder (its best model on the validation seeds)",
    )
    parser.add_argument(
        "--which",
        choices=("best", "final"),
        default="best",
        help="model of a training folder: best on the validation seeds or final",
    )
    parser.add_argument("--env", default=None, metavar="ID", help="env id (default: training's)")
    parser.add_argument(
        "--controller", default=None, metavar="NAME", help="base controller (default: training's)"
    )
    parser.add_argument(
        "--algo", default=None, choices=("sac", "td3", "ppo"), help="algorithm of the model"
    )
    parser.add_argument(
        "--controllers",
        action="extend",
        nargs="+",
        default=None,
        metavar="NAMES",
        help="more analytic baselines besides the base, or 'all' (default: the base only)",
    )
    parser.add_argument(
        "--episodes", type=int, default=20, metavar="N", help="held-out episodes (default: 20)"
    )
    parser.add_argument(
        "--seed",
        type=int,
        default=TEST_SEED_START,
        metavar="S",
        help=f"episode i uses seed S+i (default: {TEST_SEED_START}, the test range)",
    )
    parser.add_argument(
        "--env-kwargs",
        default=None,
        metavar="JSON",
        help="env arguments (default: the training run's task arguments)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="output directory (default: <training folder>/compare, or results/compare)",
    )
    parser.add_argument(
        "--workers", type=int, default=1, metavar="N", help="worker processes for the baselines"
    )
    parser.add_argument("--no-plots", action="store_true", help="do not write PNG plots")
    parser.add_argument(
        "--overwrite", action="store_true", help="replace a previous comparison in --out"
    )
    parser.add_argument(
        "overrides", nargs="*", metavar="KEY=VALUE", help="more env arguments (JSON values)"
    )


def config_from_args(args: argparse.Namespace) -> CompareConfig:
    """The :class:`~ortho_gym.rl.compare.CompareConfig` of parsed ``ortho-gym compare`` args."""
    from ortho_gym.rl.compare import CompareConfig

    env_kwargs: dict[str, Any] | None = None
    if args.env_kwargs is not None or args.overrides:
        env_kwargs = env_kwargs_from_args(args.env_kwargs, args.overrides)
    out = args.out
    if out is None:
        out = args.model / "compare" if args.model.is_dir() else Path("results") / "compare"
    return CompareConfig(
        model=args.model,
        out_dir=out,
        env_id=args.env,
        controller=args.controller,
        algo=args.algo,
        env_kwargs=env_kwargs,
        episodes=args.episodes,
        seed=args.seed,
        baselines=tuple(split_names(args.controllers or [])),
        which=args.which,
        workers=args.workers,
        plots=not args.no_plots,
        overwrite=args.overwrite,
    )


def run(args: argparse.Namespace) -> int:
    """Run ``ortho-gym compare``; returns the exit status."""
    prog = "ortho-gym compare"
    try:
        from ortho_gym.rl.compare import compare
    except ImportError as exc:
        return usage_error(prog, needs_rl_extra(exc))
    try:
        outcome = compare(config_from_args(args))
    except (ValueError, TypeError) as exc:
        return usage_error(prog, str(exc))
    except WorkerPoolError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("\ninterrupted: run the same command again to continue", file=sys.stderr)
        return EXIT_INTERRUPTED
    print()
    print(outcome.table, end="")
    print("\npaired differences (learned − baseline, same seeds), 95% CI (Student t):")
    print(outcome.paired_table, end="")
    print(f"\nwrote {len(outcome.files)} files to {outcome.out_dir}/:")
    for path in outcome.files:
        print(f"  {path.name}")
    if outcome.errors:
        for error in outcome.errors:
            print(error, file=sys.stderr)
        return 1
    return 0


COMMAND = Command(
    "compare",
    "compare a trained residual policy against the analytic baselines",
    configure,
    run,
    description=(
        "Run a trained residual (<base>+residual) and the analytic baselines on the same "
        "held-out seeds; write episodes.csv, summary.json, paired.json (paired differences "
        "with 95% CIs), the learning curve and force / tangential-error plots into --out."
    ),
)

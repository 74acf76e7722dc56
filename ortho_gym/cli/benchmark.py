"""``ortho-gym benchmark``: a suite of residual trainings against the analytic controllers.

The benchmark itself is :mod:`ortho_gym.benchmark`; it needs the ``rl`` extra and rliable
(the ``benchmark`` extra), ``ray`` for ``--ray``, imported only when the command runs.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .common import EXIT_INTERRUPTED, Command, UsageError, needs_rl_extra, usage_error


def configure(parser: argparse.ArgumentParser) -> None:
    """Add the ``ortho-gym benchmark`` arguments to ``parser``."""
    parser.add_argument(
        "--suite", type=Path, required=True, metavar="FILE", help="suite file (YAML)"
    )
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        metavar="K",
        help="local worker processes, one task each (default: 1, this process)",
    )
    parser.add_argument(
        "--ray",
        default=None,
        metavar="ADDRESS",
        help="run every task on the Ray cluster at ADDRESS (host:port, or auto)",
    )
    parser.add_argument(
        "--storage",
        type=Path,
        default=None,
        metavar="PATH",
        help="a directory every node shares for training checkpoints and replay buffers; only "
        "then does an interrupted training run resume from its checkpoint (else it restarts); "
        "each run's directory there (PATH/train/...) is locked while this benchmark trains in it",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="redo finished tasks of another configuration in --out (the suite was edited)",
    )
    parser.add_argument("--no-plots", action="store_true", help="do not write PNG figures")
    parser.add_argument(
        "--reps",
        type=int,
        default=2000,
        metavar="N",
        help="bootstrap replications of the confidence intervals (default: 2000)",
    )


def run(args: argparse.Namespace) -> int:
    """Run ``ortho-gym benchmark``; returns the exit status."""
    prog = "ortho-gym benchmark"
    try:
        from ortho_gym.benchmark import (
            BenchmarkError,
            BenchmarkOptions,
            load_suite,
            run_benchmark,
        )
        from ortho_gym.benchmark.engines import TaskFailedError
    except ImportError as exc:
        return usage_error(prog, needs_rl_extra(exc))
    try:
        if args.workers < 1:
            raise UsageError(f"--workers must be ≥ 1, got {args.workers}")
        if args.reps < 1:
            raise UsageError(f"--reps must be ≥ 1, got {args.reps}")
        if args.ray is not None and args.workers != 1:
            raise UsageError("--ray and --workers exclude each other (Ray gives one CPU a task)")
        suite = load_suite(args.suite)
        options = BenchmarkOptions(
            out_dir=args.out,
            workers=args.workers,
            ray_address=args.ray,
            storage=args.storage,
            overwrite=args.overwrite,
            plots=not args.no_plots,
            reps=args.reps,
        )
        outcome = run_benchmark(suite, options)
    except (ValueError, TypeError) as exc:  # a bad suite, another run's directory, a lock
        return usage_error(prog, str(exc))
    except TaskFailedError as exc:  # a worker process died; the finished tasks are kept
        return usage_error(prog, str(exc))
    except OSError as exc:  # a file of the aggregate or the reports could not be written
        where = f"{exc.filename}: " if exc.filename else ""
        return usage_error(prog, f"cannot write {where}{exc.strerror or exc}")
    except BenchmarkError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(
            f"\ninterrupted: finished tasks are kept in {args.out}; run the same command again "
            "to continue",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    print(
        f"trained {len(outcome.trained)}, evaluated {len(outcome.evaluated)}, "
        f"kept {len(outcome.skipped)} finished task(s)"
    )
    print(f"wrote {len(outcome.files)} files to {outcome.out_dir}/:")
    for path in outcome.files:
        print(f"  {path.relative_to(outcome.out_dir)}")
    return 0


COMMAND = Command(
    "benchmark",
    "train residuals across seeds and families and rank them against the analytic controllers",
    configure,
    run,
    description=(
        "Run a suite (YAML): for each env × family × base × algorithm × training seed, train "
        "the residual, evaluate it and every analytic controller on the same held-out test "
        "seeds, and aggregate across training seeds with rliable (IQM, stratified-bootstrap "
        "CIs, probability of improvement, performance profiles) into aggregate.json, "
        "leaderboard.md and PNG figures. Resumable; --ray spreads the tasks over a cluster."
    ),
)

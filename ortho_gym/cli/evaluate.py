"""``ortho-gym evaluate``: analytic controllers on envs, resumable, with summary and plots."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from .common import (
    EXIT_INTERRUPTED,
    Command,
    UsageError,
    json_object,
    parse_overrides,
    split_names,
    split_tokens,
    usage_error,
)

if TYPE_CHECKING:
    from ortho_gym.evaluation import EvaluationConfig


def configure(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--env",
        dest="envs",
        action="extend",
        nargs="+",
        metavar="ID",
        help="env id(s), repeatable, or 'all' (see `ortho-gym list`)",
    )
    parser.add_argument(
        "--controllers",
        action="extend",
        nargs="+",
        metavar="NAMES",
        help="controller names, comma or space separated, or 'all' (default: all importable)",
    )
    parser.add_argument(
        "--episodes",
        type=int,
        default=3,
        metavar="N",
        help="episodes per env and controller (default: 3)",
    )
    parser.add_argument(
        "--trials",
        type=int,
        default=None,
        metavar="N",
        help="episodes (trials) of controllers that learn across episodes, e.g. ilc "
        "(default: --episodes)",
    )
    parser.add_argument(
        "--seed", type=int, default=0, metavar="S", help="episode i uses seed S+i (default: 0)"
    )
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("results/evaluate"),
        metavar="DIR",
        help="output directory (default: results/evaluate)",
    )
    parser.add_argument(
        "--env-kwargs",
        default=None,
        metavar="JSON",
        help="env arguments as a JSON object, e.g. '{\"duration\": 2.0}'",
    )
    parser.add_argument(
        "--controller-params",
        default=None,
        metavar="JSON",
        help='per-controller config overrides, e.g. \'{"hybrid": {"damping": 10}}\'',
    )
    parser.add_argument(
        "--workers",
        type=int,
        default=1,
        metavar="N",
        help="worker processes (default: 1, this process)",
    )
    parser.add_argument("--no-plots", action="store_true", help="do not write PNG plots")
    parser.add_argument(
        "--video",
        type=int,
        default=0,
        metavar="N",
        help="write an mp4 of the first N episodes of each controller under videos/ "
        "(needs the video extra; default: 0)",
    )
    parser.add_argument(
        "--trace-rate",
        choices=("step", "tick"),
        default="step",
        help="rate of the --save-traces all datasets: every policy step (default) or every "
        "physics tick",
    )
    parser.add_argument(
        "--save-traces",
        choices=("first", "all", "none"),
        default="first",
        help="first: the first episode of each controller for the plots (default); all: also "
        "every episode's trajectory as HDF5 under traces/ (ortho_gym.evaluation.load_traces); "
        "a resume with all runs the finished episodes without a dataset again for theirs; "
        "none",
    )
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace the results in --out instead of resuming (needed when --out holds "
        "a run with another seed, env arguments or controller parameters)",
    )
    parser.add_argument(
        "overrides",
        nargs="*",
        metavar="KEY=VALUE",
        help="more env arguments; VALUE is read as JSON when it parses, else as a string",
    )


def evaluation_config(args: argparse.Namespace) -> EvaluationConfig:
    """The :class:`~ortho_gym.evaluation.EvaluationConfig` of parsed arguments."""
    import ortho_gym
    from ortho_gym.baselines.registry import controller_names
    from ortho_gym.evaluation import EvaluationConfig

    env_tokens, env_overrides = split_tokens(args.envs)
    ctrl_tokens, ctrl_overrides = split_tokens(args.controllers)
    envs = split_names(env_tokens)
    if not envs:
        raise UsageError(f"give --env ID (valid env ids: {', '.join(ortho_gym.ENV_IDS)})")
    if "all" in envs:
        envs = list(ortho_gym.ENV_IDS)
    controllers = split_names(ctrl_tokens) or ["all"]
    if "all" in controllers:
        controllers = list(controller_names())
    env_kwargs = json_object(args.env_kwargs, "--env-kwargs")
    env_kwargs.update(parse_overrides([*env_overrides, *ctrl_overrides, *args.overrides]))
    params = json_object(args.controller_params, "--controller-params")
    return EvaluationConfig(
        env_ids=tuple(envs),
        controllers=tuple(controllers),
        episodes=args.episodes,
        seed=args.seed,
        trials=args.trials,
        env_kwargs=env_kwargs,
        controller_params=params,
    )


def video_warning(config: EvaluationConfig, videos: int) -> str:
    """The line announcing what ``--video`` will cost (``video_cost_line``)."""
    from ortho_gym.evaluation.video import video_cost_line

    filmed = min(videos, config.episodes)
    return video_cost_line(config.env_ids, config.env_kwargs, filmed, len(config.controllers))


def run(args: argparse.Namespace) -> int:
    """Run ``ortho-gym evaluate``: episodes, summary, plots, the table on stdout."""
    from ortho_gym.evaluation import RunOptions, WorkerPoolError, run_evaluation

    prog = "ortho-gym evaluate"
    try:
        config = evaluation_config(args)
        if args.workers < 1:
            raise UsageError(f"--workers must be ≥ 1, got {args.workers}")
        options = RunOptions(
            out_dir=args.out,
            overwrite=args.overwrite,
            plots=not args.no_plots,
            workers=args.workers,
            save_traces=args.save_traces,
            video=args.video,
            trace_rate=args.trace_rate,
        )
        if options.video:
            print(video_warning(config, options.video), file=sys.stderr, flush=True)
        outcome = run_evaluation(config, options)
    except (ValueError, TypeError) as exc:  # bad names or values, another run's directory
        return usage_error(prog, str(exc))
    except WorkerPoolError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(
            f"\ninterrupted: the finished episodes are in {args.out / 'episodes.csv'}; "
            "run the same command again to continue",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    if outcome.resumed and outcome.skipped:
        print(f"resumed: {outcome.skipped} episode(s) already in {outcome.out_dir} were kept")
    for warning in outcome.warnings:
        print(f"{prog}: warning: {warning}", file=sys.stderr)
    for note in outcome.notes:
        print(f"resumed: {note}")
    print()
    print(outcome.table, end="")
    print(f"\nwrote {len(outcome.files)} files to {outcome.out_dir}/:")
    for path in outcome.files:
        print(f"  {path.name}")
    if outcome.errors:
        print(f"\n{len(outcome.errors)} job(s) raised an exception:", file=sys.stderr)
        for error in outcome.errors:
            print(error, file=sys.stderr)
        return 1
    return 0


COMMAND = Command(
    "evaluate",
    "run controllers on envs; write episodes.csv, summary.json and plots",
    configure,
    run,
    description=(
        "Run every controller on every env for N episodes (zero residual action) and write "
        "episodes.csv (row by row), summary.json (mean, std, 95% CI), summary.txt and PNG "
        "plots into --out. Re-running into the same --out resumes: finished episodes are kept."
    ),
)

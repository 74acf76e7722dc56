"""The ``ortho-gym`` command line: ``list``, ``evaluate`` (here) and further subcommands.

Each subcommand is a :class:`Command` — a name, a help line, a function that adds its
arguments to its subparser and a function that runs it and returns the exit status. The
built-in ones are in :data:`BUILTIN_COMMANDS`; others (``train``, ``compare``) live in their
own modules and are listed in :data:`COMMAND_MODULES` as ``"module:attribute"`` strings naming
a :class:`Command`, imported when the parser is built (a module that cannot be imported yet is
left out). Exit status: 0 success, 1 a run failed, 2 bad usage, 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import json
import re
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

#: Exit status of bad usage (argparse's convention).
EXIT_USAGE = 2
#: Exit status after Ctrl-C.
EXIT_INTERRUPTED = 130


@dataclass(frozen=True)
class Command:
    """A subcommand: ``configure(parser)`` adds its arguments, ``run(args)`` returns a status."""

    name: str
    help: str
    configure: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], int]
    description: str | None = None


#: Subcommands defined in other modules: ``"module:attribute"`` of a :class:`Command`. A
#: module that does not exist (yet) is skipped; add a line here for a new subcommand.
COMMAND_MODULES: tuple[str, ...] = (
    "ortho_gym.rl.cli:TRAIN_COMMAND",
    "ortho_gym.rl.cli:COMPARE_COMMAND",
)


class UsageError(ValueError):
    """Bad command-line input (exit status 2)."""


def _error(prog: str, message: str) -> int:
    print(f"{prog}: error: {message}", file=sys.stderr)
    return EXIT_USAGE


# ---------------------------------------------------------------------------- list
def _configure_list(parser: argparse.ArgumentParser) -> None:
    del parser  # no arguments


def _describe_env(kwargs: dict[str, Any]) -> str:
    def name(value: object, default: str) -> str:
        if value is None:
            return default
        return value if isinstance(value, str) else type(value).__name__

    robot = name(kwargs.get("robot"), "iiwa7")
    surface = name(kwargs.get("surface"), "sphere")
    path = name(kwargs.get("path"), "default path")
    duration = kwargs.get("duration")
    length = f"{duration:g} s" if isinstance(duration, int | float) else "default length"
    if not kwargs:
        return "any robot/surface/path/force via arguments (defaults: iiwa7 on a sphere)"
    return f"{robot}, {surface}, {path}, {length}"


def run_list(args: argparse.Namespace) -> int:
    """Print the env ids and the controllers (family, description, availability)."""
    del args
    from ortho_gym.baselines.evaluation import controller_import_error
    from ortho_gym.baselines.registry import controller_entry, controller_names
    from ortho_gym.envs.registration import ENV_IDS, SUITE

    width = max(len(e) for e in ENV_IDS)
    print(f"Environments ({len(ENV_IDS)}):")
    for env_id in ENV_IDS:
        print(f"  {env_id.ljust(width)}  {_describe_env(SUITE.get(env_id, {}))}")
    names = controller_names()
    entries = [controller_entry(n) for n in names]
    name_w = max(len(n) for n in names)
    family_w = max(len(e.family) for e in entries)
    print(f"\nControllers ({len(names)}):")
    for entry in entries:
        notes = []
        if entry.learns_across_episodes:
            notes.append("learns across episodes")
        if controller_import_error(entry.name) is not None:
            notes.append("not importable yet")
        note = f"  [{'; '.join(notes)}]" if notes else ""
        print(
            f"  {entry.name.ljust(name_w)}  {entry.family.ljust(family_w)}  "
            f"{entry.description}{note}"
        )
    return 0


# ---------------------------------------------------------------------------- evaluate
def _configure_evaluate(parser: argparse.ArgumentParser) -> None:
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


def parse_value(text: str) -> Any:
    """A JSON literal when ``text`` parses as one (``2.0``, ``true``, ``[1, 2]``), else text."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``["duration=2.0", "surface=plane"]`` → ``{"duration": 2.0, "surface": "plane"}``."""
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key.isidentifier():
            raise UsageError(f"expected KEY=VALUE, got {item!r}")
        out[key] = parse_value(value)
    return out


def _json_object(text: str | None, option: str) -> dict[str, Any]:
    if text is None:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UsageError(f"{option}: not valid JSON ({exc}): {text!r}") from exc
    if not isinstance(value, dict):
        raise UsageError(f"{option} must be a JSON object, got {text!r}")
    return value


def split_names(tokens: Sequence[str]) -> list[str]:
    """Names from tokens separated by commas and/or whitespace, duplicates dropped."""
    names = [n for token in tokens for n in re.split(r"[,\s]+", token) if n]
    return list(dict.fromkeys(names))


def _split_tokens(tokens: Sequence[str] | None) -> tuple[list[str], list[str]]:
    """(names, KEY=VALUE items): ``--env ID key=value`` puts the override in the list."""
    names, overrides = [], []
    for token in tokens or ():
        (overrides if "=" in token else names).append(token)
    return names, overrides


def evaluation_config(args: argparse.Namespace) -> Any:
    """The :class:`~ortho_gym.baselines.evaluation.EvaluationConfig` of parsed arguments."""
    import ortho_gym
    from ortho_gym.baselines.evaluation import EvaluationConfig, available_controllers

    env_tokens, env_overrides = _split_tokens(args.envs)
    ctrl_tokens, ctrl_overrides = _split_tokens(args.controllers)
    envs = split_names(env_tokens)
    if not envs:
        raise UsageError(f"give --env ID (valid env ids: {', '.join(ortho_gym.ENV_IDS)})")
    if "all" in envs:
        envs = list(ortho_gym.ENV_IDS)
    controllers = split_names(ctrl_tokens) or ["all"]
    if "all" in controllers:
        controllers = list(available_controllers())
    env_kwargs = _json_object(args.env_kwargs, "--env-kwargs")
    env_kwargs.update(parse_overrides([*env_overrides, *ctrl_overrides, *args.overrides]))
    params = _json_object(args.controller_params, "--controller-params")
    return EvaluationConfig(
        env_ids=tuple(envs),
        controllers=tuple(controllers),
        episodes=args.episodes,
        seed=args.seed,
        trials=args.trials,
        env_kwargs=env_kwargs,
        controller_params=params,
    )


def run_evaluate(args: argparse.Namespace) -> int:
    """Run ``ortho-gym evaluate``: episodes, summary, plots, the table on stdout."""
    from ortho_gym.baselines.evaluation import RunOptions, WorkerPoolError, run_evaluation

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
        )
        outcome = run_evaluation(config, options)
    except ValueError as exc:  # bad names, values, or a directory of another configuration
        return _error(prog, str(exc))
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


LIST_COMMAND = Command("list", "list the env ids and the controllers", _configure_list, run_list)
EVALUATE_COMMAND = Command(
    "evaluate",
    "run controllers on envs; write episodes.csv, summary.json and plots",
    _configure_evaluate,
    run_evaluate,
    description=(
        "Run every controller on every env for N episodes (zero residual action) and write "
        "episodes.csv (row by row), summary.json (mean, std, 95% CI), summary.txt and PNG "
        "plots into --out. Re-running into the same --out resumes: finished episodes are kept."
    ),
)
#: Subcommands defined in this module.
BUILTIN_COMMANDS: tuple[Command, ...] = (LIST_COMMAND, EVALUATE_COMMAND)


# ---------------------------------------------------------------------------- parser
def _load_command(target: str) -> Command | None:
    """The :class:`Command` named by ``"module:attribute"``; None while the module is missing.

    Any other import error of an existing module propagates, so a broken command is not
    silently dropped.
    """
    module_name, _, attribute = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        parts = module_name.split(".")
        if exc.name in {".".join(parts[: k + 1]) for k in range(len(parts))}:
            return None
        raise
    command = getattr(module, attribute)
    if not isinstance(command, Command):
        raise TypeError(f"{target} is a {type(command).__name__}, not a Command")
    return command


def commands() -> tuple[Command, ...]:
    """The built-in subcommands and those of :data:`COMMAND_MODULES` that import."""
    extra = [c for c in map(_load_command, COMMAND_MODULES) if c is not None]
    seen = {c.name for c in BUILTIN_COMMANDS}
    return BUILTIN_COMMANDS + tuple(c for c in extra if c.name not in seen)


def build_parser(available: Sequence[Command] | None = None) -> argparse.ArgumentParser:
    """The ``ortho-gym`` parser with one subparser per command."""
    from ortho_gym import __version__

    parser = argparse.ArgumentParser(
        prog="ortho-gym",
        description="Contact-task Gymnasium environments with orthogonalization-principle "
        "baselines.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in available if available is not None else commands():
        child = sub.add_parser(
            command.name, help=command.help, description=command.description or command.help
        )
        command.configure(child)
        child.set_defaults(_run=command.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ortho-gym``; returns the exit status."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error (status 2)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    status: int = args._run(args)
    return status


if __name__ == "__main__":
    sys.exit(main())

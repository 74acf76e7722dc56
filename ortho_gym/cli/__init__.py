"""The ``ortho-gym`` command line: one module per subcommand.

``list`` (:mod:`.listing`) and ``evaluate`` (:mod:`.evaluate`) need only the core install;
``train`` (:mod:`.train`), ``compare`` (:mod:`.compare`) and ``benchmark``
(:mod:`.benchmark`) import the ``rl`` extra when they run and say how to install it when it is
missing. The library never imports this package.

A subcommand's module (and with it the simulator, the controllers or torch) is imported only
when that subcommand is asked for: ``ortho-gym --help`` lists the commands from
:data:`SUBCOMMANDS` alone. Exit status: 0 success, 1 a run failed, 2 bad usage, 130
interrupted.
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Sequence
from dataclasses import dataclass

from .common import Command


@dataclass(frozen=True)
class Subcommand:
    """A subcommand as ``ortho-gym --help`` lists it: its name, module and one-line help.

    The help line is the module's ``COMMAND.help`` (a test keeps the two equal).
    """

    name: str
    module: str
    help: str

    def command(self) -> Command:
        """The subcommand's :class:`Command`, importing its module."""
        command: Command = importlib.import_module(f"{__name__}.{self.module}").COMMAND
        return command


#: The subcommands, in the order ``ortho-gym --help`` lists them.
SUBCOMMANDS: tuple[Subcommand, ...] = (
    Subcommand("list", "listing", "list the env ids and the controllers"),
    Subcommand(
        "evaluate",
        "evaluate",
        "run controllers on envs; write episodes.csv, summary.json and plots",
    ),
    Subcommand(
        "train",
        "train",
        "train a residual policy (stable-baselines3) on top of an analytic controller",
    ),
    Subcommand(
        "compare", "compare", "compare a trained residual policy against the analytic baselines"
    ),
    Subcommand(
        "benchmark",
        "benchmark",
        "train residuals across seeds and families and rank them against the analytic controllers",
    ),
    Subcommand(
        "tune", "tune", "search the residual's hyperparameters (Optuna) on the validation seeds"
    ),
)


def build_parser(
    available: Sequence[Command] | None = None, chosen: str | None = None
) -> argparse.ArgumentParser:
    """The ``ortho-gym`` parser with one subparser per command.

    ``available``: the commands to configure in full (default: every one, importing them all);
    with ``chosen``, only that subcommand is imported and configured, the others are listed by
    name and help line (what ``main`` does, so a command imports only what it needs).
    """
    from ortho_gym import __version__

    parser = argparse.ArgumentParser(
        prog="ortho-gym",
        description="Contact-task Gymnasium environments with orthogonalization-principle "
        "baselines.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    configured = {command.name: command for command in available or ()}
    if available is None:
        configured = {
            entry.name: entry.command()
            for entry in SUBCOMMANDS
            if chosen is None or entry.name == chosen
        }
    for entry in SUBCOMMANDS:
        command = configured.get(entry.name)
        if command is None:
            sub.add_parser(entry.name, help=entry.help)
            continue
        child = sub.add_parser(
            command.name, help=command.help, description=command.description or command.help
        )
        command.configure(child)
        child.set_defaults(_run=command.run)
    return parser


def _chosen(argv: Sequence[str]) -> str | None:
    """The subcommand named in ``argv`` (its first word that is not an option), if any."""
    names = {entry.name for entry in SUBCOMMANDS}
    for word in argv:
        if not word.startswith("-"):
            return word if word in names else None
    return None


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``ortho-gym``; returns the exit status."""
    import sys

    words = list(sys.argv[1:] if argv is None else argv)
    chosen = _chosen(words)
    parser = build_parser(chosen=chosen) if chosen else build_parser(available=())
    try:
        args = parser.parse_args(words)
    except SystemExit as exc:  # --help, --version, or a usage error (status 2)
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    status: int = args._run(args)
    return status


def __getattr__(name: str) -> object:
    """``COMMANDS``: every subcommand's :class:`Command` (imports every command module)."""
    if name == "COMMANDS":
        return tuple(entry.command() for entry in SUBCOMMANDS)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["SUBCOMMANDS", "Command", "Subcommand", "build_parser", "main"]

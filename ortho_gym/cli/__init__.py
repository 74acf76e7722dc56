"""The ``ortho-gym`` command line: one module per subcommand.

``list`` (:mod:`.listing`) and ``evaluate`` (:mod:`.evaluate`) need only the core install;
``train`` (:mod:`.train`), ``compare`` (:mod:`.compare`) and ``benchmark``
(:mod:`.benchmark`) import the ``rl`` extra when they run and say how to install it when it is
missing. The library never imports this package.
Exit status: 0 success, 1 a run failed, 2 bad usage, 130 interrupted.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

from . import benchmark, compare, evaluate, listing, train
from .common import Command

#: The subcommands, in the order ``ortho-gym --help`` lists them.
COMMANDS: tuple[Command, ...] = (
    listing.COMMAND,
    evaluate.COMMAND,
    train.COMMAND,
    compare.COMMAND,
    benchmark.COMMAND,
)


def build_parser(available: Sequence[Command] = COMMANDS) -> argparse.ArgumentParser:
    """The ``ortho-gym`` parser with one subparser per command."""
    from ortho_gym import __version__

    parser = argparse.ArgumentParser(
        prog="ortho-gym",
        description="Contact-task Gymnasium environments with orthogonalization-principle "
        "baselines.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for command in available:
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


__all__ = ["COMMANDS", "Command", "build_parser", "main"]

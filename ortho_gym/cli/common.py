"""What every ``ortho-gym`` subcommand shares: the command record, exit codes, argument parsing.

Exit status: 0 success, 1 a run failed, 2 bad usage (argparse's convention), 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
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


class UsageError(ValueError):
    """Bad command-line input (exit status 2)."""


def usage_error(prog: str, message: str) -> int:
    """Print ``prog: error: message`` on stderr; returns :data:`EXIT_USAGE`."""
    print(f"{prog}: error: {message}", file=sys.stderr)
    return EXIT_USAGE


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


def json_object(text: str | None, option: str) -> dict[str, Any]:
    """The JSON object given to ``option`` (``{}`` for None); :class:`UsageError` otherwise."""
    if text is None:
        return {}
    try:
        value = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UsageError(f"{option}: not valid JSON ({exc}): {text!r}") from exc
    if not isinstance(value, dict):
        raise UsageError(f"{option} must be a JSON object, got {text!r}")
    return value


def env_kwargs_from_args(json_text: str | None, overrides: Sequence[str]) -> dict[str, Any]:
    """``--env-kwargs`` JSON merged with ``KEY=VALUE`` items (the items win)."""
    kwargs = json_object(json_text, "--env-kwargs")
    kwargs.update(parse_overrides(overrides))
    return kwargs


def split_names(tokens: Sequence[str]) -> list[str]:
    """Names from tokens separated by commas and/or whitespace, duplicates dropped."""
    names = [n for token in tokens for n in re.split(r"[,\s]+", token) if n]
    return list(dict.fromkeys(names))


def split_tokens(tokens: Sequence[str] | None) -> tuple[list[str], list[str]]:
    """(names, KEY=VALUE items): ``--env ID key=value`` puts the override in the list."""
    names, overrides = [], []
    for token in tokens or ():
        (overrides if "=" in token else names).append(token)
    return names, overrides


def needs_rl_extra(exc: ImportError) -> str:
    """The message for a command that needs the ``rl`` extra when it is not installed."""
    return (
        f"this command needs the 'rl' extra ({exc}); install it with pip install -e \".[rl]\" "
        "-c constraints.txt"
    )

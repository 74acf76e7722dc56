"""``ortho-gym list``: the env ids and the controllers."""

from __future__ import annotations

import argparse
from typing import Any

from .common import Command


def configure(parser: argparse.ArgumentParser) -> None:
    del parser  # no arguments


def describe_env(kwargs: dict[str, Any]) -> str:
    """A one-line description of a registered env from its registration arguments."""

    def name(value: object, default: str) -> str:
        if value is None:
            return default
        return value if isinstance(value, str) else type(value).__name__

    if not kwargs:
        return "any robot/surface/path/force via arguments (defaults: iiwa7 on a sphere)"
    robot = name(kwargs.get("robot"), "iiwa7")
    surface = name(kwargs.get("surface"), "sphere")
    path = name(kwargs.get("path"), "default path")
    duration = kwargs.get("duration")
    length = f"{duration:g} s" if isinstance(duration, int | float) else "default length"
    return f"{robot}, {surface}, {path}, {length}"


def run(args: argparse.Namespace) -> int:
    """Print the env ids and the controllers (family, description)."""
    del args
    from ortho_gym.baselines.registry import controller_entry, controller_names
    from ortho_gym.envs.registration import ENV_IDS, SUITE

    width = max(len(e) for e in ENV_IDS)
    print(f"Environments ({len(ENV_IDS)}):")
    for env_id in ENV_IDS:
        print(f"  {env_id.ljust(width)}  {describe_env(SUITE.get(env_id, {}))}")
    names = controller_names()
    entries = [controller_entry(n) for n in names]
    name_w = max(len(n) for n in names)
    family_w = max(len(e.family) for e in entries)
    print(f"\nControllers ({len(names)}):")
    for entry in entries:
        note = "  [learns across episodes]" if entry.learns_across_episodes else ""
        print(
            f"  {entry.name.ljust(name_w)}  {entry.family.ljust(family_w)}  "
            f"{entry.description}{note}"
        )
    return 0


COMMAND = Command("list", "list the env ids and the controllers", configure, run)

"""The ``train`` and ``compare`` subcommands of ``ortho-gym`` (wired in by ``ortho_gym.cli``).

Importing this module is cheap: stable-baselines3 and torch are imported when a command runs,
so ``ortho-gym list`` works without the ``rl`` extra.
"""

from __future__ import annotations

import argparse
from typing import Any

from ortho_gym.cli import Command

from .compare import add_compare_arguments, run_compare
from .train import add_train_arguments, run_train

TRAIN_HELP = "train a residual policy (stable-baselines3) on top of an analytic controller"
COMPARE_HELP = "compare a trained residual policy against the analytic baselines"
TRAIN_DESCRIPTION = (
    "Train a SAC/TD3/PPO residual on top of a base controller (the zero action is the base). "
    "Validates on held-out seeds during training (best model kept), writes checkpoints, "
    "TensorBoard logs, model.zip and config.json into --out; --resume continues from the "
    "newest checkpoint."
)
COMPARE_DESCRIPTION = (
    "Run a trained residual (<base>+residual) and the analytic baselines on the same "
    "held-out seeds; write episodes.csv, summary.json, paired.json (paired differences with "
    "95% CIs), the learning curve and force / tangential-error plots into --out."
)

TRAIN_COMMAND = Command("train", TRAIN_HELP, add_train_arguments, run_train, TRAIN_DESCRIPTION)
COMPARE_COMMAND = Command(
    "compare", COMPARE_HELP, add_compare_arguments, run_compare, COMPARE_DESCRIPTION
)


def add_train_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``train`` to an argparse subparsers object; returns its parser."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "train", help=TRAIN_HELP, description=TRAIN_DESCRIPTION
    )
    add_train_arguments(parser)
    parser.set_defaults(_run=run_train)
    return parser


def add_compare_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``compare`` to an argparse subparsers object; returns its parser."""
    parser: argparse.ArgumentParser = subparsers.add_parser(
        "compare", help=COMPARE_HELP, description=COMPARE_DESCRIPTION
    )
    add_compare_arguments(parser)
    parser.set_defaults(_run=run_compare)
    return parser

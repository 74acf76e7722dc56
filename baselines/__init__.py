"""The analytic controllers: the three of the orthogonalization principle and comparators."""

from .base import Controller, ControllerContext, ControlState
from .hybrid import HybridConfig, HybridController
from .registry import (
    ControllerEntry,
    controller_entry,
    controller_names,
    make_config,
    make_controller,
    register_controller,
)

__all__ = [
    "ControlState",
    "Controller",
    "ControllerContext",
    "ControllerEntry",
    "HybridConfig",
    "HybridController",
    "controller_entry",
    "controller_names",
    "make_config",
    "make_controller",
    "register_controller",
]

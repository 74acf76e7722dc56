"""The analytic controllers: the three of the orthogonalization principle and comparators.

To write your own: subclass :class:`ControllerBase`, implement ``compute(state, reference)``
and add it with :func:`register_controller` (``examples/own_controller.py``).
"""

from .base import Controller, ControllerBase, ControllerContext, ControlState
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
    "ControllerBase",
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

"""The analytic controllers: the three of the orthogonalization principle and comparators.

To write your own: subclass :class:`ControllerBase`, implement ``compute(state, reference)``
and add it with :func:`register_controller` (``examples/own_controller.py``).

The names below are imported from their modules on first use (PEP 562), so that the registry
(``ortho-gym list``) is read without importing the controllers and their compiled kernels.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

#: Where each public name lives.
_HOMES: dict[str, str] = {
    "ControlState": "base",
    "Controller": "base",
    "ControllerBase": "base",
    "ControllerContext": "base",
    "ControllerEntry": "registry",
    "HybridConfig": "hybrid",
    "HybridController": "hybrid",
    "controller_entry": "registry",
    "controller_names": "registry",
    "make_config": "registry",
    "make_controller": "registry",
    "register_controller": "registry",
}

if TYPE_CHECKING:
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


def __getattr__(name: str) -> object:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{home}"), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_HOMES])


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

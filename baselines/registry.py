"""One registry of controllers by name.

``make_controller(name, context, params)`` builds any controller; ``params`` maps the names of
the fields of the controller's frozen config dataclass to values, and unknown names or bad
values raise ``ValueError`` listing what is valid.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from .base import Controller, ControllerContext
from .hybrid import HybridConfig, HybridController
from .simple import FeedforwardController, NoConfig, ZeroController


@dataclass(frozen=True)
class ControllerEntry:
    """A registered controller: its factory, config type and a one-line description."""

    name: str
    factory: Callable[[ControllerContext, object], Controller]
    config_type: type
    family: str
    description: str


_REGISTRY: dict[str, ControllerEntry] = {}


def register_controller(entry: ControllerEntry) -> None:
    """Add a controller to the registry (its name must be new)."""
    if entry.name in _REGISTRY:
        raise ValueError(f"controller {entry.name!r} is already registered")
    _REGISTRY[entry.name] = entry


def controller_names() -> tuple[str, ...]:
    """Registered names, in registration order."""
    return tuple(_REGISTRY)


def controller_entry(name: str) -> ControllerEntry:
    """The entry of ``name``; ``ValueError`` listing the registered names otherwise."""
    if not isinstance(name, str) or name not in _REGISTRY:
        raise ValueError(
            f"unknown controller {name!r}; valid controllers: {', '.join(controller_names())}"
        )
    return _REGISTRY[name]


def make_config(name: str, params: Mapping[str, object] | None = None) -> object:
    """The config of controller ``name`` with ``params`` overriding its defaults."""
    entry = controller_entry(name)
    params = dict(params or {})
    valid = [f.name for f in dataclasses.fields(entry.config_type)]
    unknown = sorted(set(params) - set(valid))
    if unknown:
        raise ValueError(
            f"unknown parameter(s) {unknown} for controller {name!r}; "
            f"valid parameters: {valid or 'none'}"
        )
    return entry.config_type(**params)


def make_controller(
    name: str,
    context: ControllerContext,
    params: Mapping[str, object] | object | None = None,
) -> Controller:
    """Build controller ``name`` for ``context``; ``params`` is a mapping or a config object."""
    entry = controller_entry(name)
    if params is None or isinstance(params, Mapping):
        config = make_config(name, params)  # type: ignore[arg-type]
    elif isinstance(params, entry.config_type):
        config = params
    else:
        raise ValueError(
            f"params for {name!r} must be a mapping or a {entry.config_type.__name__}, "
            f"got {type(params).__name__}"
        )
    return entry.factory(context, config)


register_controller(
    ControllerEntry(
        "hybrid",
        HybridController,  # type: ignore[arg-type]
        HybridConfig,
        "orthogonalization",
        "modified hybrid computed torque, eq. (16), exact model",
    )
)
register_controller(
    ControllerEntry(
        "feedforward",
        FeedforwardController,  # type: ignore[arg-type]
        NoConfig,
        "reference",
        "conventional computed torque along the reference, eq. (31), no feedback",
    )
)
register_controller(
    ControllerEntry(
        "none",
        ZeroController,  # type: ignore[arg-type]
        NoConfig,
        "raw",
        "zero torque: the action is the whole (scaled) torque",
    )
)

"""One registry of controllers by name.

``make_controller(name, context, params)`` builds any controller; ``params`` maps the names of
the fields of the controller's frozen config dataclass to values, and unknown names or bad
values raise ``ValueError`` listing what is valid.
"""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the entries name their modules: listing them imports no controller
    from .base import Controller, ControllerContext


@dataclass(frozen=True)
class ControllerEntry:
    """A registered controller: its factory, config type and a one-line description.

    ``factory`` and ``config_type`` may be given as ``"module:attribute"`` strings, imported
    on first use (so the registry does not import every controller module up front).
    ``learns_across_episodes`` marks controllers whose memory persists across ``reset()``.
    """

    name: str
    factory: Callable[[ControllerContext, object], Controller] | str
    config_type: type | str
    family: str
    description: str
    learns_across_episodes: bool = False

    def resolve(self) -> tuple[Callable[[ControllerContext, object], Controller], type]:
        """The factory and config type, imported if given as strings."""
        return _load(self.factory), _load(self.config_type)  # type: ignore[return-value]


def _load(target: object) -> object:
    if not isinstance(target, str):
        return target
    module_name, _, attribute = target.partition(":")
    return getattr(importlib.import_module(module_name), attribute)


_REGISTRY: dict[str, ControllerEntry] = {}


def register_controller(entry: ControllerEntry) -> None:
    """Add a controller to the registry (its name must be new)."""
    if entry.name in _REGISTRY:
        raise ValueError(f"controller {entry.name!r} is already registered")
    _REGISTRY[entry.name] = entry


#: The families a comparison runs by default: the orthogonalization controllers (the
#: extended laws) and the classic comparators.
BASELINE_FAMILIES: tuple[str, ...] = ("orthogonalization", "comparator")


def controller_names(families: Sequence[str] | None = None) -> tuple[str, ...]:
    """Registered names, in registration order; with ``families``, only those of these families."""
    if families is None:
        return tuple(_REGISTRY)
    return tuple(name for name, entry in _REGISTRY.items() if entry.family in families)


def controller_entry(name: str) -> ControllerEntry:
    """The entry of ``name``; ``ValueError`` listing the registered names otherwise."""
    if not isinstance(name, str) or name not in _REGISTRY:
        raise ValueError(
            f"unknown controller {name!r}; valid controllers: {', '.join(controller_names())}"
        )
    return _REGISTRY[name]


def make_config(name: str, params: Mapping[str, object] | None = None) -> object:
    """The config of controller ``name`` with ``params`` overriding its defaults."""
    _, config_type = controller_entry(name).resolve()
    params = dict(params or {})
    valid = [f.name for f in dataclasses.fields(config_type)]
    unknown = sorted(set(params) - set(valid))
    if unknown:
        raise ValueError(
            f"unknown parameter(s) {unknown} for controller {name!r}; "
            f"valid parameters: {valid or 'none'}"
        )
    for field in dataclasses.fields(config_type):
        if field.name in params:
            _check_type(name, field, params[field.name])
    try:
        return config_type(**params)
    except TypeError as exc:  # a value of a type the config cannot take
        raise ValueError(f"controller {name!r}: bad parameter value in {params!r}: {exc}") from exc


#: What a config field annotated with one of these names accepts (bool is not a number).
_SCALAR_TYPES: dict[str, tuple[type, ...]] = {
    "float": (int, float),
    "int": (int,),
    "bool": (bool,),
    "str": (str,),
}


def _check_type(controller: str, field: dataclasses.Field[object], value: object) -> None:
    """``ValueError`` naming the parameter when ``value`` cannot be a scalar field's type.

    Fields annotated ``float``, ``int``, ``bool`` or ``str`` (optionally ``| None``) are
    checked; others are left to the config's own validation.
    """
    annotation = field.type if isinstance(field.type, str) else getattr(field.type, "__name__", "")
    names = [part.strip() for part in str(annotation).split("|")]
    optional = "None" in names
    names = [n for n in names if n != "None"]
    if len(names) != 1 or names[0] not in _SCALAR_TYPES:
        return
    if value is None and optional:
        return
    allowed = _SCALAR_TYPES[names[0]]
    is_bool = isinstance(value, bool)
    if isinstance(value, allowed) and (names[0] == "bool" or not is_bool):
        return
    raise ValueError(
        f"parameter {field.name!r} of controller {controller!r} must be "
        f"{'a number' if names[0] in ('float', 'int') else 'a ' + names[0]}"
        f"{' or None' if optional else ''}, got {value!r}"
    )


def make_controller(
    name: str,
    context: ControllerContext,
    params: Mapping[str, object] | object | None = None,
) -> Controller:
    """Build controller ``name`` for ``context``; ``params`` is a mapping or a config object."""
    factory, config_type = controller_entry(name).resolve()
    if params is None or isinstance(params, Mapping):
        config = make_config(name, params)  # type: ignore[arg-type]
    elif isinstance(params, config_type):
        config = params
    else:
        raise ValueError(
            f"params for {name!r} must be a mapping or a {config_type.__name__}, "
            f"got {type(params).__name__}"
        )
    return factory(context, config)


register_controller(
    ControllerEntry(
        "hybrid",
        "ortho_gym.baselines.hybrid:HybridController",
        "ortho_gym.baselines.hybrid:HybridConfig",
        "orthogonalization",
        "modified hybrid computed torque, eq. (16), exact model",
    )
)
register_controller(
    ControllerEntry(
        "adaptive",
        "ortho_gym.baselines.adaptive:AdaptiveController",
        "ortho_gym.baselines.adaptive:AdaptiveConfig",
        "orthogonalization",
        "adaptive hybrid control, eqs. (34)-(40), unknown inertial parameters",
    )
)
register_controller(
    ControllerEntry(
        "ilc",
        "ortho_gym.baselines.ilc:LearningController",
        "ortho_gym.baselines.ilc:LearningConfig",
        "orthogonalization",
        "iterative learning control, eqs. (46)-(50), learns from trial to trial",
        learns_across_episodes=True,
    )
)
register_controller(
    ControllerEntry(
        "hybrid_paper",
        "ortho_gym.baselines.hybrid_paper:HybridPaperController",
        "ortho_gym.baselines.hybrid_paper:HybridPaperConfig",
        "orthogonalization (paper)",
        "eq. (16) exactly: modified hybrid computed torque, no added damping (λ = 0)",
    )
)
register_controller(
    ControllerEntry(
        "adaptive_paper",
        "ortho_gym.baselines.adaptive_paper:AdaptivePaperController",
        "ortho_gym.baselines.adaptive_paper:AdaptivePaperConfig",
        "orthogonalization (paper)",
        "eqs. (35), (39) exactly: adaptive hybrid control, no damping, warm-up or projection",
    )
)
register_controller(
    ControllerEntry(
        "ilc_paper",
        "ortho_gym.baselines.ilc_paper:PaperLearningController",
        "ortho_gym.baselines.ilc_paper:PaperLearningConfig",
        "orthogonalization (paper)",
        "eqs. (46)-(49) exactly: D-type learning of torque and force memories",
        learns_across_episodes=True,
    )
)
register_controller(
    ControllerEntry(
        "computed_torque",
        "ortho_gym.baselines.computed_torque:ComputedTorqueController",
        "ortho_gym.baselines.computed_torque:ComputedTorqueConfig",
        "comparator",
        "joint-space computed torque with force feedforward, no projection",
    )
)
register_controller(
    ControllerEntry(
        "raibert_craig",
        "ortho_gym.baselines.raibert_craig:RaibertCraigController",
        "ortho_gym.baselines.raibert_craig:RaibertCraigConfig",
        "comparator",
        "task-space hybrid position/force control with a selection matrix",
    )
)
register_controller(
    ControllerEntry(
        "impedance",
        "ortho_gym.baselines.impedance:ImpedanceController",
        "ortho_gym.baselines.impedance:ImpedanceConfig",
        "comparator",
        "Cartesian impedance control with force feedforward",
    )
)
register_controller(
    ControllerEntry(
        "feedforward",
        "ortho_gym.baselines.simple:FeedforwardController",
        "ortho_gym.baselines.simple:NoConfig",
        "reference",
        "conventional computed torque along the reference, eq. (31), no feedback",
    )
)
register_controller(
    ControllerEntry(
        "none",
        "ortho_gym.baselines.simple:ZeroController",
        "ortho_gym.baselines.simple:NoConfig",
        "raw",
        "zero torque: the action is the whole (scaled) torque",
    )
)

"""The residual's learners: the registry of ``--algo`` names and one interface to their actors.

:data:`ALGORITHMS` is the one list of the algorithms ``ortho-gym train --algo`` and the suites
know (:func:`algorithm` looks a name up, naming the choices when it is unknown;
:func:`algorithm_class` imports its class, naming the extra to install when it is missing).
:func:`actor_access` gives the residual's set-up (the zero residual, ``initial_std``, the
critic warm-up's snapshot and restore of the actor) one small interface over torch models
(:class:`TorchActorAccess`) and JAX ones
(:class:`~ortho_gym.rl.jax_algorithms.JaxActorAccess`).

:class:`~ortho_gym.rl.torch_algorithms.ResidualSAC` (SB3's SAC with the anchor β E‖μ‖²/n on the
pre-tanh mean) is also importable from here, lazily: this module imports neither torch nor
jax, so the CLI builds its parser without them.
"""

from __future__ import annotations

import copy
import importlib
import os
import sys
from dataclasses import dataclass
from typing import Any, Protocol


def __getattr__(name: str) -> Any:
    """``ResidualSAC``, imported on first use (torch)."""
    if name == "ResidualSAC":
        from .torch_algorithms import ResidualSAC

        return ResidualSAC
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


# ---------------------------------------------------------------------------- registry
@dataclass(frozen=True)
class Algorithm:
    """One ``--algo`` choice.

    Parameters
    ----------
    name
        The CLI and suite name.
    module, class_name
        Where its class lives (imported when first used).
    off_policy
        Whether it has a replay buffer (saved with the checkpoints; the critic warm-up
        applies).
    residual_l2
        Whether its actor loss takes the anchor β E‖μ‖²/n (``--residual-l2``).
    extra
        The ``pip install ortho-gym[<extra>]`` that provides it.
    summary
        One line for ``--help``.
    """

    name: str
    module: str
    class_name: str
    off_policy: bool
    residual_l2: bool
    extra: str
    summary: str


#: Every algorithm ``ortho-gym train --algo`` and the suites know, by name (the one list).
ALGORITHMS: dict[str, Algorithm] = {
    a.name: a
    for a in (
        Algorithm(
            "sac",
            "ortho_gym.rl.torch_algorithms",
            "ResidualSAC",
            True,
            True,
            "rl",
            "SB3 SAC (torch), the anchor",
        ),
        Algorithm("td3", "stable_baselines3", "TD3", True, False, "rl", "SB3 TD3 (torch)"),
        Algorithm("ppo", "stable_baselines3", "PPO", False, False, "rl", "SB3 PPO (torch)"),
        Algorithm(
            "crossq",
            "ortho_gym.rl.jax_algorithms",
            "ResidualCrossQ",
            True,
            True,
            "rl-jax",
            "sbx CrossQ (JAX, jit-compiled updates, no target networks), the anchor",
        ),
        Algorithm(
            "sbx_sac",
            "ortho_gym.rl.jax_algorithms",
            "ResidualSbxSAC",
            True,
            True,
            "rl-jax",
            "sbx SAC (JAX, jit-compiled updates; the fastest measured, benchmarks/learners.py), "
            "the anchor",
        ),
    )
}


def algorithm(name: str) -> Algorithm:
    """The registry entry of ``name`` (case-insensitive); ``ValueError`` naming the choices."""
    key = str(name).lower()
    if key not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {name!r}; valid: {', '.join(ALGORITHMS)}")
    return ALGORITHMS[key]


def algorithm_class(name: str) -> type[Any]:
    """The class of ``name``; ``ImportError`` naming the extra when its package is missing."""
    entry = algorithm(name)
    try:
        module = importlib.import_module(entry.module)
    except ImportError as exc:
        raise ImportError(
            f"algorithm {entry.name!r} needs the {entry.extra!r} extra: "
            f"pip install -c constraints.txt -e '.[{entry.extra}]' ({exc})"
        ) from exc
    return getattr(module, entry.class_name)


class ActorAccess(Protocol):
    """What the residual's set-up reads and writes in a model's actor."""

    def zero_residual(self, model: Any, initial_std: float | None) -> None:
        """Make the deterministic action exactly 0; set the initial noise σ when given."""

    def snapshot(self, model: Any) -> Any:
        """A copy of the actor's parameters (not its optimizer state)."""

    def restore(self, model: Any, saved: Any) -> None:
        """Put the parameters of :meth:`snapshot` back."""


@dataclass(frozen=True)
class TorchActorAccess:
    """:class:`ActorAccess` of SB3 / sb3-contrib torch models (``actor``/``actor_target``)."""

    def zero_residual(self, model: Any, initial_std: float | None) -> None:
        """See :func:`~ortho_gym.rl.torch_algorithms.zero_torch_residual`."""
        from .torch_algorithms import zero_torch_residual

        zero_torch_residual(model, initial_std)

    def _modules(self, model: Any) -> dict[str, Any]:
        names = ("actor", "actor_target")
        return {n: getattr(model, n) for n in names if getattr(model, n, None) is not None}

    def snapshot(self, model: Any) -> Any:
        """Deep copies of the actor's (and TD3's target actor's) ``state_dict``."""
        return {n: copy.deepcopy(m.state_dict()) for n, m in self._modules(model).items()}

    def restore(self, model: Any, saved: Any) -> None:
        """``load_state_dict`` of every saved module."""
        modules = self._modules(model)
        for name, state in saved.items():
            modules[name].load_state_dict(state)


#: XLA's flags for one CPU thread (Eigen's and the intra-op pool), as ``torch.set_num_threads(1)``.
XLA_ONE_THREAD = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"


def configure_threads(threads: int) -> None:
    """Torch's CPU threads, and XLA's for one thread when jax is not imported yet.

    XLA reads ``XLA_FLAGS`` once, when jax starts: with ``threads == 1`` and the variable
    unset, it is set to :data:`XLA_ONE_THREAD` (a value already there is kept).
    """
    import torch

    torch.set_num_threads(threads)
    if threads == 1 and "jax" not in sys.modules:
        os.environ.setdefault("XLA_FLAGS", XLA_ONE_THREAD)


def is_jax_model(model: Any) -> bool:
    """Whether ``model`` is an sbx (JAX) algorithm."""
    return any(c.__module__.startswith("sbx.") for c in type(model).__mro__)


def actor_access(model: Any) -> ActorAccess:
    """The :class:`ActorAccess` of ``model`` (torch or JAX)."""
    if is_jax_model(model):
        from .jax_algorithms import JaxActorAccess

        return JaxActorAccess()
    return TorchActorAccess()

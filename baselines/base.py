"""What every controller sees and returns.

Controllers take a typed :class:`ControlState` (measured) and a
:class:`~ortho_gym.reference.task.ReferencePoint` (desired) and return joint torques (N·m).
They never touch PyBullet or Gymnasium, so they can be tested against the model alone. They
run at every physics tick with zero-order hold.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ortho_gym.reference.task import ReferencePoint
from ortho_gym.surfaces.base import Surface
from ortho_gym.type_aliases import JointMatrix, JointVector

from .protocols import DynamicsModel


@dataclass(frozen=True)
class ControlState:
    """Measured state at one tick.

    tick: index k of the tick (t = k·Δt since the start of the episode).
    q, dq: joint positions (rad) and velocities (rad/s).
    force: measured normal contact force f (N, ≥ 0 in contact).
    impulse: F = ∫₀ᵗ f dτ (N·s), eq. (8), integrated by the environment.
    """

    tick: int
    time: float
    q: JointVector
    dq: JointVector
    force: float
    impulse: float


def control_state(
    tick: int, time: float, q: JointVector, dq: JointVector, force: float, impulse: float
) -> ControlState:
    """``ControlState(tick, time, q, dq, force, impulse)`` for the env's tick loop.

    The same frozen instance, made without the dataclass ``__init__`` (its six
    ``object.__setattr__`` calls cost 1.5 µs a tick): the instance's ``__dict__`` is filled
    directly, as :meth:`~ortho_gym.reference.task.Reference.point` does.
    """
    state = object.__new__(ControlState)
    state.__dict__.update(tick=tick, time=time, q=q, dq=dq, force=force, impulse=impulse)
    return state


@dataclass(frozen=True)
class ControllerContext:
    """What a controller is told about the world when it is made.

    model: the *nominal* model (a :class:`~ortho_gym.robot.model.RobotModel`, seen through
        :class:`~ortho_gym.baselines.protocols.DynamicsModel`; it may differ from the plant
        when the environment perturbs payload or inertias).
    surface: the nominal workpiece surface (the tip-centre surface is its offset by the tip
        radius; see :attr:`tip_surface`).
    time_step: tick length Δt (s).
    n_ticks: number of ticks of one episode (the learning controller's memory length).
    tip_friction: the viscous tip-friction coefficient ξ (N·s/m) the controller is told.
    task_id: identity of the task (used by controllers that store memories).
    """

    model: DynamicsModel
    surface: Surface
    time_step: float
    n_ticks: int
    tip_friction: float = 0.0
    task_id: str = ""

    @property
    def tip_surface(self) -> Surface:
        """φ_r = φ − r: the surface on which the tip centre moves."""
        return self.surface.offset(float(self.model.tool_radius))


@runtime_checkable
class Controller(Protocol):
    """A torque controller run at every physics tick.

    A controller may also set a class attribute ``zero_torque = True`` (see
    :attr:`ControllerBase.zero_torque`) to tell the env that :meth:`compute` always returns
    zeros; the env then runs a policy step's ticks in one compiled call.

    Three controllers offer their law to the env's compiled tick loop
    (:mod:`ortho_gym.envs.tick_loop`) through ``tick_arrays()`` and
    ``ticks_computed(arrays, last_tick)``: ``hybrid``
    (:meth:`~.hybrid.HybridController.tick_arrays`), ``adaptive``
    (:meth:`~.adaptive.AdaptiveController.tick_arrays`), both with Pinocchio's C++ called
    from the kernel, and ``ilc`` (:meth:`~.ilc.LearningController.tick_arrays`): a policy
    step in one call, on a spherical or plane tip surface (``hybrid`` falls back to one call
    per tick after Pinocchio's terms in Python when the model's C++ objects cannot be
    reached); the env's results are bit-identical to calling :meth:`compute` (tested).
    ``tick_arrays()`` returns None where the law needs Python, and the env calls
    :meth:`compute`; so it does when ``compute`` is replaced on the instance or overridden
    by a subclass.
    """

    name: str

    def reset(self) -> None:
        """Start of an episode (a trial, for the learning controller)."""
        ...

    def compute(self, state: ControlState, reference: ReferencePoint) -> JointVector:
        """Joint torques u (N·m), shape (n,)."""
        ...

    def end_episode(self) -> None:
        """End of an episode; learning controllers update their memories here."""
        ...

    def diagnostics(self) -> dict[str, float]:
        """Scalars of the last :meth:`compute` (e.g. Lyapunov function V, ‖s‖)."""
        ...


class ControllerBase:
    """Defaults for the parts of the :class:`Controller` protocol most controllers share.

    Subclasses set ``name`` and implement :meth:`compute`, storing the scalars they want to
    report in ``self._diagnostics``; episode-level state is cleared in :meth:`reset`.
    """

    name: str = ""
    #: Whether :meth:`compute` returns zeros whatever the state and the reference (the env
    #: then knows a policy step's torques in advance and runs its ticks in compiled code).
    zero_torque: bool = False

    def __init__(self) -> None:
        self._diagnostics: dict[str, float] = {}

    def reset(self) -> None:
        """Start of an episode: forget the last diagnostics."""
        self._diagnostics = {}

    def end_episode(self) -> None:
        """End of an episode: nothing to learn for a controller without memory."""
        return None

    def diagnostics(self) -> dict[str, float]:
        """Scalars of the last :meth:`compute`."""
        return dict(self._diagnostics)


def check_finite_gain(name: str, value: float, *, positive: bool = False) -> None:
    """ValueError naming the gain when it is not finite (or not > 0 / ≥ 0)."""
    if not np.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and not value > 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if not positive and value < 0:
        raise ValueError(f"{name} must be ≥ 0, got {value!r}")


def trial_ticks(context: ControllerContext) -> int:
    """The ticks of one trial, ``context.n_ticks``, for a controller that learns over trials.

    Raises ``ValueError`` below 2 (a trial needs a next tick to learn from).
    """
    n_ticks = int(context.n_ticks)
    if n_ticks < 2:
        raise ValueError(f"context.n_ticks must be ≥ 2, got {n_ticks}")
    return n_ticks


#: The valid inertia shapings of the learning controllers' gains.
INERTIA_SHAPINGS: tuple[str, ...] = ("full", "diagonal")


def home_inertia_shaping(model: DynamicsModel, shaping: str) -> JointMatrix:
    """S (kg·m², n×n): H(q_home) (``"full"``) or its diagonal (any other ``shaping``).

    The gain shaping of the learning controllers, computed once. Raises ``ValueError`` unless S
    is finite and positive definite.
    """
    home = np.asarray(model.home, dtype=float)
    mass = np.asarray(model.mass_matrix(home), dtype=float)
    scale = mass if shaping == "full" else np.diag(np.diag(mass))
    if not (np.all(np.isfinite(scale)) and np.all(np.linalg.eigvalsh(scale) > 0)):
        raise ValueError(f"H(q_home) must be finite and positive definite, got {mass.tolist()}")
    return scale

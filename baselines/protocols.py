"""What a controller may call on the model, and what the env may ask of a controller.

* :class:`DynamicsModel`: the part of :class:`~ortho_gym.robot.model.RobotModel` a controller
  uses (rigid-body terms, tip kinematics, the Slotine–Li regressor). Controllers are written
  against it, so a reader learns from this one place what they depend on, and a test may
  pass any object that has it.
* :class:`LearningController`: a controller whose memory persists across episodes (trials).
* :class:`EstimatingController`: a controller that estimates the plant's parameters.
* :class:`TorqueObservingController`: a controller whose law uses the torque the plant
  received at the last tick (its own output plus the residual, after the torque limits).

The env checks the last three with ``isinstance`` (they are ``runtime_checkable``).
"""

from __future__ import annotations

import os
from typing import Protocol, runtime_checkable

from ortho_gym.robot.model import RigidBodyTerms, TickTerms, TipKinematics
from ortho_gym.type_aliases import Array, JointMatrix, JointVector, Vec3


class DynamicsModel(Protocol):
    """The nominal robot model as controllers see it (SI units, joint order base outwards)."""

    @property
    def n(self) -> int:
        """Number of joints."""
        ...

    @property
    def tool_radius(self) -> float:
        """Radius of the spherical tool tip (m)."""
        ...

    @property
    def home(self) -> JointVector:
        """Home posture (rad)."""
        ...

    @property
    def damping(self) -> JointVector:
        """Joint viscous damping B₀ (diagonal, N·m·s/rad)."""
        ...

    def mass_matrix(self, q: JointVector) -> JointMatrix:
        """H(q) (n, n), kg·m²."""
        ...

    def gravity(self, q: JointVector) -> JointVector:
        """g(q) (n,), N·m."""
        ...

    def dynamics(self, q: JointVector, dq: JointVector) -> RigidBodyTerms:
        """H(q), C(q, q̇) (Christoffel form) and g(q)."""
        ...

    def tip_position(self, q: JointVector) -> Vec3:
        """Tool-tip centre x(q), world frame (m)."""
        ...

    def tip_jacobian(self, q: JointVector) -> Array:
        """J_x(q) (3, n), m/rad."""
        ...

    def tip_kinematics(self, q: JointVector, dq: JointVector) -> TipKinematics:
        """x, ẋ, J_x, J̇_x and J̇_x q̇ at (q, q̇)."""
        ...

    def tick_terms(self, q: JointVector, dq: JointVector) -> TickTerms:
        """x, ẋ, J_x, J̇_x, J̇_x q̇, H, C and g at (q, q̇) from one pass (the per-tick call)."""
        ...

    def parameters(self) -> Array:
        """Θ (11 n,): ten inertial parameters per link, then the joint damping."""
        ...

    def regressor(
        self, q: JointVector, dq: JointVector, dq_r: JointVector, ddq_r: JointVector
    ) -> Array:
        """Y(q, q̇, q̇_r, q̈_r) (n, 11 n) with YΘ = H q̈_r + C(q, q̇) q̇_r + g + B₀ q̇_r."""
        ...

    def kinetic_energy_regressor(self, q: JointVector, v: JointVector) -> Array:
        """Y_T(q, v) (10 n,) with ½ vᵀH(q)v = Y_T Θ[:10 n]."""
        ...

    def momentum_regressor(self, q: JointVector, dq: JointVector) -> Array:
        """Y_p(q, q̇) (n, 11 n) with Y_p Θ = H(q) q̇."""
        ...

    def momentum_rate_regressor(self, q: JointVector, dq: JointVector) -> Array:
        """Y_r(q, q̇) (n, 11 n) with Y_r Θ = −Cᵀ(q, q̇) q̇ + g(q) + B₀ q̇."""
        ...


@runtime_checkable
class LearningController(Protocol):
    """A controller that learns from trial to trial; its memory persists across ``reset()``."""

    @property
    def trial(self) -> int:
        """Trials since the memory was last cleared (a loaded memory brings its count)."""
        ...

    @property
    def save_error(self) -> str | None:
        """Why the memory could not be written after the last trial (None when it was)."""
        ...

    def reset_learning(self) -> None:
        """Clear the memory: the next episode is trial 0."""
        ...

    def save(self, path: str | os.PathLike[str]) -> None:
        """Store the memory (atomically)."""
        ...

    def load(self, path: str | os.PathLike[str]) -> None:
        """Restore a memory stored by :meth:`save` (``ValueError`` for another task's)."""
        ...


@runtime_checkable
class EstimatingController(Protocol):
    """A controller that estimates the plant's parameters Θ (e.g. the adaptive one)."""

    def parameter_estimate(self) -> Array:
        """Θ̂ (11 n,), the same layout as :meth:`DynamicsModel.parameters`."""
        ...

    def reset_learning(self) -> None:
        """Forget what was learned: back to the nominal estimate."""
        ...


@runtime_checkable
class TorqueObservingController(Protocol):
    """A controller told the torque the plant received (e.g. the adaptive one, whose composite
    term predicts the torque that moved the arm). The env calls :meth:`observe_applied` after
    every physics tick it runs; other controllers are not called."""

    def observe_applied(self, torque: JointVector) -> None:
        """τ_a (N·m, (n,)) applied at the tick just run: the controller's torque plus the
        residual, after the torque limits and the actuation delay line."""
        ...

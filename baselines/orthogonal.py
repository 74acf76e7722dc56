"""The orthogonal decomposition evaluated on a measured state: shared by the controllers.

**Joint-space force.** Eq. (1) of the paper writes the contact as J_φᵀ f with J_φ a *unit* row
in joint space, so its f is the magnitude of the joint-torque vector of the contact,
f_φ = ν(q) f_tip with ν(q) = ‖J_xᵀ(q)∇φ(x(q))‖ (m/rad), not the tip force f_tip (N) a force
sensor reads. The controllers therefore work with

    f_φ = ν(q) f_tip,   F_φ = ∫ f_φ dt,   f_φ,d = ν(q_d) f_d,   F_φ,d = ∫ f_φ,d dt,

so that eqs. (16)–(19) hold exactly (dΔF_φ/dt = Δf_φ), and f_tip → f_d when q → q_d and
ΔF_φ, Δf_φ → 0. Using f_tip directly in eq. (16) would make the tip press with f_d/ν, a
steady error that the integral term then has to cancel (with ΔF ≠ 0 for ever).
"""

from __future__ import annotations

import numpy as np

from ortho_gym.constraint import Decomposition, Gains, TickDecomposition, tick_decomposition
from ortho_gym.kernels import orthogonal_tick
from ortho_gym.reference.task import ReferencePoint
from ortho_gym.robot.model import TickTerms, TipKinematics
from ortho_gym.surfaces.base import Surface, grad_hess_function
from ortho_gym.type_aliases import Array, Vec3

from .base import ControlState
from .protocols import DynamicsModel


class OrthogonalTerms:
    """Evaluates J_φ, Q, q̇_r, q̈_r, s each tick, integrating the joint-space impulse F_φ.

    Stateful: call :meth:`reset` at the start of every episode. The impulse is integrated by
    the trapezoidal rule on the tick grid, as the reference's F_φ,d is.
    """

    def __init__(self, model: DynamicsModel, tip_surface: Surface, time_step: float, gains: Gains):
        self.model = model
        self.tip_surface = tip_surface
        self._grad_hess = grad_hess_function(tip_surface)  # resolved once, called every tick
        self.time_step = float(time_step)
        self.gains = gains
        self._n = int(model.n)
        self.reset()

    def reset(self) -> None:
        self._last_tick = -1
        self._last_force = 0.0
        self.joint_impulse = 0.0

    def integrator_state(self) -> tuple[int, float, float]:
        """(last tick seen, −1: none; f_φ at it, N·m; F_φ, N·m·s): the impulse integrator."""
        return self._last_tick, self._last_force, self.joint_impulse

    def set_integrator_state(self, last_tick: int, last_force: float, impulse: float) -> None:
        """Set the impulse integrator (from a compiled law that ran this object's ticks)."""
        self._last_tick = int(last_tick)
        self._last_force = float(last_force)
        self.joint_impulse = float(impulse)

    def tick(
        self, state: ControlState, reference: ReferencePoint
    ) -> tuple[TickDecomposition, TickTerms]:
        """The decomposition at ``state`` and the model's tick terms (one model pass) it used.

        The per-tick call of the controllers that need the dynamics: kinematics and H, C, g
        come from one :meth:`~ortho_gym.robot.model.RobotModel.tick_terms`, so the controller
        takes them from the returned record instead of asking the model again. The
        decomposition is one compiled kernel (:func:`ortho_gym.kernels.orthogonal_tick`).
        """
        terms = self.model.tick_terms(state.q, state.dq)
        dec = self.decompose(state, reference, terms.position, terms.jacobian, terms.jacobian_dot)
        return dec, terms

    def tick_kinematics(
        self, state: ControlState, reference: ReferencePoint
    ) -> tuple[TickDecomposition, TipKinematics]:
        """As :meth:`tick` for a controller that needs no dynamics (no H, C, g computed)."""
        kin = self.model.tip_kinematics(state.q, state.dq)
        return self.decompose(state, reference, kin.position, kin.jacobian, kin.jacobian_dot), kin

    def decompose(
        self,
        state: ControlState,
        reference: ReferencePoint,
        x: Vec3,
        jacobian: Array,
        jacobian_dot: Array,
    ) -> TickDecomposition:
        """f_φ = ν f, F_φ by the trapezoidal rule on the tick grid, and the decomposition, with
        the tip terms x, J_x, J̇_x at ``state`` given by the caller (:meth:`tick` and
        :meth:`tick_kinematics` take them from the model; the adaptive controller from its own
        model call)."""
        grad, hess = self._grad_hess(x)
        tick = state.tick
        # steps < 0 restarts F_φ at 0 (first tick), 0 keeps it (the same tick again)
        steps = -1 if tick <= 0 or self._last_tick < 0 else tick - self._last_tick
        gains = self.gains
        rows = np.empty((8, self._n))
        norm, joint_force, joint_impulse = orthogonal_tick(
            grad,
            hess,
            jacobian,
            jacobian_dot,
            state.q,
            state.dq,
            reference.q,
            reference.dq,
            reference.ddq,
            float(reference.joint_impulse),
            float(reference.joint_force),
            gains.alpha,
            gains.beta,
            float(state.force),
            self.joint_impulse,
            True,
            self._last_force,
            self.time_step,
            steps,
            rows,
        )
        self._last_tick = tick
        self._last_force = joint_force
        self.joint_impulse = joint_impulse
        return tick_decomposition(
            rows,
            norm,
            joint_impulse - float(reference.joint_impulse),
            joint_force - float(reference.joint_force),
            gains.beta,
        )

    def evaluate(
        self, state: ControlState, reference: ReferencePoint
    ) -> tuple[Decomposition, TipKinematics]:
        """The decomposition at ``state`` and the tip kinematics it used (see :meth:`tick`).

        Q and Q̇ formed; the values are those of :meth:`tick_kinematics`.
        """
        dec, kin = self.tick_kinematics(state, reference)
        return dec.full(), kin

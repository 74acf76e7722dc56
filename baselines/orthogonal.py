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

from ortho_gym.constraint import Decomposition, Gains, decompose
from ortho_gym.reference.task import ReferencePoint
from ortho_gym.robot.model import TipKinematics
from ortho_gym.surfaces.base import Surface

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
        self.time_step = float(time_step)
        self.gains = gains
        self.reset()

    def reset(self) -> None:
        self._last_tick = -1
        self._last_force = 0.0
        self.joint_impulse = 0.0

    def evaluate(
        self, state: ControlState, reference: ReferencePoint
    ) -> tuple[Decomposition, TipKinematics]:
        """The decomposition at ``state`` and the tip kinematics it used."""
        kin = self.model.tip_kinematics(state.q, state.dq)
        x = kin.position
        grad = self.tip_surface.grad(x)
        joint_force = float(np.linalg.norm(kin.jacobian.T @ grad)) * state.force
        if state.tick <= 0 or self._last_tick < 0:
            self.joint_impulse = 0.0
        elif state.tick != self._last_tick:
            steps = state.tick - self._last_tick
            self.joint_impulse += 0.5 * (self._last_force + joint_force) * self.time_step * steps
        self._last_tick = state.tick
        self._last_force = joint_force
        decomposition = decompose(
            grad=grad,
            hess=self.tip_surface.hess(x),
            jacobian=kin.jacobian,
            jacobian_dot=kin.jacobian_dot,
            q=state.q,
            dq=state.dq,
            impulse=self.joint_impulse,
            force=joint_force,
            q_d=reference.q,
            dq_d=reference.dq,
            ddq_d=reference.ddq,
            impulse_d=reference.joint_impulse,
            force_d=reference.joint_force,
            gains=self.gains,
        )
        return decomposition, kin

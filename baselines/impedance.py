"""Cartesian impedance control with a force feedforward (Hogan 1985), the industrial default.

Hogan ("Impedance control: an approach to manipulation", parts I–III, *ASME J. Dyn. Syst.
Meas. Control* 107(1), 1985) makes the tool behave like a spring–damper about a moving
equilibrium x_d; torque-controlled arms ship it as their contact mode (KUKA LBR iiwa
"Cartesian impedance", the Franka ``cartesian_impedance_example_controller``; Albu-Schäffer
et al., "Cartesian impedance control of redundant robots", ICRA 2003). With a force feedforward
for a pressing task the law is::

    u = Jᵀ (K (x_d − x) + D (ẋ_d − ẋ) − n_d f_d) + N τ₀ + C(q, q̇) q̇ + g(q) + B₀ q̇
    τ₀ = H (ω_n² (q_d − q) + 2 ζ_n ω_n (q̇_d − q̇))                 posture (redundancy)

with J = J_x the 3×n tip Jacobian, x the tip centre, ẋ = J q̇, x_d the reference tip position
on the tip-centre surface, ẋ_d = J(q_d) q̇_d, n_d the unit outward surface normal at x_d and
f_d (N) the desired force. The contact force on the arm is +n f along the outward normal, so
the arm pressing with f_d applies −n_d f_d. N = I − Jᵀ J̄ᵀ (J̄ = H⁻¹ Jᵀ Λ) is the dynamically
consistent null-space projector: the posture torque does not disturb the tip. There is no
force feedback and no task-space acceleration feedforward: the tool is a spring, not a
tracker (the lag of the spring is the tangential error ẍ_d Λ / K).

**Steady force.** With x_d on the surface, the tip sinks into the (compliant) contact by
δ = f/k_c and the spring K pulls it back with K δ, so the steady force is
f = f_d k_c / (k_c + K) — f_d minus the stiffness times the penetration — and on a curved
surface the tangential spring adds its own normal component. Practitioners either accept
that error or set the equilibrium slightly inside the surface, x_d − d n_d
(``target_depth`` = d, m); the plain form (d = 0) is the default.

**Gains (with reasons).** K = k I with k = 3000 N/m (the middle of the 2000–5000 N/m that the
industrial controllers use for contact tasks: stiff enough for millimetre tracking, soft
enough to forgive a surface offset of a millimetre with a few newtons). D is critically
damped with respect to the task-space inertia Λ(q) = (J H⁻¹ Jᵀ)⁻¹ at every tick, by the
factorization design of Albu-Schäffer et al. (2003), D = Λ^{1/2} D_ζ K^{1/2} + K^{1/2} D_ζ
Λ^{1/2} with D_ζ = ζ I, i.e. D = 2ζ √k Λ^{1/2} for an isotropic K; ζ = 1. The posture loop
ω_n = 10 rad/s, ζ_n = 1 is inertia-shaped (stable at 1 kHz on the iiwa wrist) and acts only in
the null space of the 7-dof arms (it is empty for the planar arm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ortho_gym.reference.task import ReferencePoint
from ortho_gym.type_aliases import JointVector

from .base import ControllerBase, ControllerContext, ControlState, check_finite_gain
from .raibert_craig import desired_tip_motion, task_space_terms, task_space_torque


@dataclass(frozen=True)
class ImpedanceConfig:
    """Gains of the Cartesian impedance controller.

    Parameters
    ----------
    stiffness:
        k > 0 (N/m), the isotropic translational stiffness K = k I. Default 3000.
    zeta:
        ζ ≥ 0, damping ratio w.r.t. Λ(q): D = 2ζ √k Λ^{1/2}. Default 1 (critical).
    force_feedforward:
        Add −Jᵀ n_d f_d (default True); False is pure impedance (pressing by offset only).
    target_depth:
        d ≥ 0 (m): the spring's equilibrium is x_d − d n_d, inside the surface. Default 0.
    null_omega:
        ω_n ≥ 0 (rad/s) of the null-space posture loop towards q_d. Default 10.
    null_zeta:
        ζ_n ≥ 0 of the posture loop. Default 1.
    """

    stiffness: float = 3000.0
    zeta: float = 1.0
    force_feedforward: bool = True
    target_depth: float = 0.0
    null_omega: float = 10.0
    null_zeta: float = 1.0

    def __post_init__(self) -> None:
        check_finite_gain("stiffness", self.stiffness, positive=True)
        check_finite_gain("zeta", self.zeta)
        check_finite_gain("target_depth", self.target_depth)
        check_finite_gain("null_omega", self.null_omega)
        check_finite_gain("null_zeta", self.null_zeta)
        if not isinstance(self.force_feedforward, bool):
            raise ValueError(
                f"force_feedforward must be True or False, got {self.force_feedforward!r}"
            )


class ImpedanceController(ControllerBase):
    """Cartesian impedance with force feedforward and null-space posture (Hogan 1985)."""

    name = "impedance"

    def __init__(self, context: ControllerContext, config: ImpedanceConfig | None = None) -> None:
        super().__init__()
        self.context = context
        self.config = config or ImpedanceConfig()
        self._model = context.model

    def compute(self, state: ControlState, reference: ReferencePoint) -> JointVector:
        """u (N·m, shape (n,)) of the module's control law."""
        cfg = self.config
        model = self._model
        kin = model.tick_terms(state.q, state.dq)  # tip kinematics and H, C, g: one pass
        dyn = kin.dynamics
        h, jac = dyn.mass_matrix, kin.jacobian
        terms = task_space_terms(h, jac)
        n_d = np.asarray(reference.normal, dtype=float)
        dx_d, _ = desired_tip_motion(model, reference)
        x_eq = reference.position - cfg.target_depth * n_d
        spring = cfg.stiffness * (x_eq - kin.position)
        damper_gain = 2.0 * cfg.zeta * np.sqrt(cfg.stiffness) * terms.inertia_sqrt
        damper = damper_gain @ (dx_d - kin.velocity)
        task_force = spring + damper
        if cfg.force_feedforward:
            task_force = task_force - n_d * reference.force
        u = task_space_torque(
            model, dyn, jac, terms, task_force, state, reference, cfg.null_omega, cfg.null_zeta
        )
        self._diagnostics = {
            "spring_force_normal": float(n_d @ spring),
            "position_error_mm": 1e3 * float(np.linalg.norm(reference.position - kin.position)),
        }
        return u

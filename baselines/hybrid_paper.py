"""The paper's modified hybrid computed-torque method, eq. (16), exactly (no added damping).

Control law (eq. 16 with erratum 9, H q̈_r, and the analytic q̈_r of
:mod:`ortho_gym.constraint`)::

    u = H(q) q̈_r + {B₀ + ½Ḣ + S + ξ J_xᵀJ_x} q̇_r + g(q) − J_φᵀ(q) (f_d − γ ΔF)          (N·m)

    q̇_r = Q(q)(q̇_d − α Δq) + β J_φᵀ(q) ΔF                                                 (9)

½Ḣ + S is the Christoffel-form Coriolis matrix C(q, q̇) of the model, B₀ = diag of the model's
joint damping, ξ the viscous tip-friction coefficient of the context (the paper assumes it is
known, section 3). f, F are the joint-space force and impulse f_φ = ν(q) f_tip (N·m),
F_φ = ∫ f_φ dt (N·m·s), as in :mod:`ortho_gym.baselines.orthogonal`, so α is in 1/s, β in
rad/(N·m·s²) and γ in 1/s. Substituted into eq. (1) it gives eq. (17)::

    H ṡ + {B₀ + C + ξ J_xᵀJ_x} s = J_φᵀ (Δf + γ ΔF)

and V = ½(sᵀHs + βΔF²) of eq. (19) obeys eq. (18),
dV/dt = −sᵀ(B₀ + ξJ_xᵀJ_x)s − βγΔF² ≤ −cV.

What the paper assumes: the exact model H, C, g, B₀ and ξ (the controller uses the *nominal*
model of the context, exact unless the environment perturbs the plant); a bilateral
holonomic constraint (the simulator's contact is unilateral and compliant); continuous time
(the controller runs at every tick with zero-order hold); measured q, q̇, f and F; q̈ never
needed (Δf enters q̈_r through the force sensor). The only damping of s is the plant's own
B₀ (and ξ), so the rate c of eq. (20) is about λ_min(B₀)/λ_max(H): seconds on a real arm.
The extended law :mod:`ortho_gym.baselines.hybrid` adds −λH s; with ``damping=0`` it is this
law, to rounding.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ortho_gym.constraint import Gains
from ortho_gym.reference.task import ReferencePoint
from ortho_gym.type_aliases import JointVector

from .base import ControllerBase, ControllerContext, ControlState, check_finite_gain
from .orthogonal import OrthogonalTerms


@dataclass(frozen=True)
class HybridPaperConfig:
    """Gains of eq. (16), the paper's symbols.

    alpha: α > 0 (1/s) of the nominal reference, eq. (9).
    beta: β ≥ 0 (rad/(N·m·s²)) of the nominal reference, eq. (9) (joint-space impulse ΔF in
        N·m·s).
    gamma: γ > 0 (1/s), impulse-error gain of the force term, eq. (16).
    """

    alpha: float = 20.0
    beta: float = 0.01
    gamma: float = 20.0

    def __post_init__(self) -> None:
        check_finite_gain("alpha", self.alpha, positive=True)
        check_finite_gain("beta", self.beta)
        check_finite_gain("gamma", self.gamma, positive=True)

    @property
    def gains(self) -> Gains:
        return Gains(alpha=self.alpha, beta=self.beta)


class HybridPaperController(ControllerBase):
    """Eq. (16) exactly: the modified hybrid computed-torque method (see the module docstring)."""

    name = "hybrid_paper"

    def __init__(self, context: ControllerContext, config: HybridPaperConfig | None = None) -> None:
        super().__init__()
        self.context = context
        self.config = config or HybridPaperConfig()
        self._model = context.model
        self._terms = OrthogonalTerms(
            context.model, context.tip_surface, context.time_step, self.config.gains
        )
        self._xi = float(context.tip_friction)

    def reset(self) -> None:
        super().reset()
        self._terms.reset()

    def compute(self, state: ControlState, reference: ReferencePoint) -> JointVector:
        """u of eq. (16) (N·m, shape (n,))."""
        cfg = self.config
        dec, kin = self._terms.evaluate(state, reference)
        dyn = self._model.dynamics(state.q, state.dq)
        h = dyn.mass_matrix
        dq_r = dec.nominal_velocity
        jac = kin.jacobian
        u = (
            h @ dec.nominal_acceleration
            + dyn.coriolis_matrix @ dq_r
            + self._model.damping * dq_r
            + self._xi * (jac.T @ (jac @ dq_r))
            + dyn.gravity
            - dec.normal * (reference.joint_force - cfg.gamma * dec.delta_impulse)
        )
        s = dec.residual
        self._diagnostics = {
            "lyapunov": 0.5 * float(s @ h @ s + cfg.beta * dec.delta_impulse**2),
            "residual_norm": float(np.linalg.norm(s)),
            "tangent_residual_norm": float(np.linalg.norm(dec.residual_tangent)),
            "delta_impulse": dec.delta_impulse,
        }
        return u

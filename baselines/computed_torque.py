"""Classic joint-space computed-torque tracking with a force feedforward, no projection.

Control law (the "computed-torque" or inverse-dynamics method, Craig, *Introduction to
Robotics*, 3rd ed., sec. 10.6; Siciliano et al., *Robotics: Modelling, Planning and Control*,
sec. 8.5.2), with the force feedforward of a contact task added::

    u = H(q) (q̈_d − K_d Δq̇ − K_p Δq) + C(q, q̇) q̇ + g(q) + B₀ q̇ − J_φᵀ(q) f_φ,d

with Δq = q − q_d (rad), Δq̇ = q̇ − q̇_d (rad/s), H the inertia matrix, C the Christoffel-form
Coriolis matrix, g the gravity torque and B₀ the joint damping of the nominal model (see
:mod:`ortho_gym.robot.model`). J_φ(q) = ∇φᵀJ_x/‖∇φᵀJ_x‖ is the unit joint-space normal of the
tip-centre surface at the measured tip position (:func:`ortho_gym.constraint.normal_row`) and
f_φ,d = ν(q_d) f_d (N·m) the joint-space desired force of the reference (see
:mod:`ortho_gym.baselines.orthogonal`), so that the feedforward −J_φᵀ f_φ,d presses the tip
with f_d newtons when q = q_d.

Substituted into the dynamics H q̈ + C q̇ + g + B₀ q̇ = u + J_φᵀ f_φ (f_φ = ν(q) f the
joint-space contact force) it gives the closed loop

    Δq̈ + K_d Δq̇ + K_p Δq = H⁻¹(q) J_φᵀ(q) (f_φ − f_φ,d)

**No projection.** The PD loop acts on the whole of Δq, including its component along the
joint-space normal J_φ, which the contact does not let vanish: pressing with f_d squeezes the
compliant contact by f_d/k, and any error of the force makes the tip move along the normal,
which the position loop then resists. The position loop and the force feedforward therefore
fight along the normal (its steady state trades a force error against a normal position
error), and there is no force feedback at all. Removing exactly that conflict is what the
orthogonalization principle's projector Q = I − J_φᵀJ_φ does (eqs. 9–16 of Arimoto et al.).

**Gains.** K_p = ω² I and K_d = 2ζω I (1/s², 1/s) act on accelerations; multiplied by H(q)
they are inertia-shaped, so every joint — the iiwa wrist (H₇₇ ≈ 1e-3 kg·m²) included — gets
the same second-order error dynamics, and the discrete loop at Δt = 1 ms is stable for
ω Δt ≪ 1. A plain diagonal torque gain K Δq would need K Δt²/H₇₇ ≪ 1 and is unstable at
gains that track well on the proximal joints. Defaults ω = 20 rad/s (error time constant
1/ω = 50 ms, ω Δt = 0.02 at 1 kHz) and ζ = 1 (critically damped, no overshoot).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ortho_gym.constraint import normal_row
from ortho_gym.reference.task import ReferencePoint
from ortho_gym.type_aliases import JointVector

from .base import ControllerBase, ControllerContext, ControlState, check_finite_gain


@dataclass(frozen=True)
class ComputedTorqueConfig:
    """Gains of the joint-space computed-torque controller.

    Parameters
    ----------
    omega:
        ω > 0 (rad/s), natural frequency of the joint error dynamics; K_p = ω². Default 20:
        a 50 ms error time constant, ω Δt = 0.02 at 1 kHz.
    zeta:
        ζ > 0, damping ratio of the error dynamics; K_d = 2ζω. Default 1 (critical damping).
    force_feedforward:
        Add −J_φᵀ(q) f_φ,d so that the tip presses with f_d (default True). False gives pure
        position control, which presses only through the contact's compliance.
    """

    omega: float = 20.0
    zeta: float = 1.0
    force_feedforward: bool = True

    def __post_init__(self) -> None:
        check_finite_gain("omega", self.omega, positive=True)
        check_finite_gain("zeta", self.zeta, positive=True)
        if not isinstance(self.force_feedforward, bool):
            raise ValueError(
                f"force_feedforward must be True or False, got {self.force_feedforward!r}"
            )

    @property
    def stiffness(self) -> float:
        """K_p = ω² (1/s²)."""
        return self.omega * self.omega

    @property
    def damping(self) -> float:
        """K_d = 2ζω (1/s)."""
        return 2.0 * self.zeta * self.omega


class ComputedTorqueController(ControllerBase):
    """Joint-space computed torque with force feedforward (Craig; Siciliano), no projection."""

    name = "computed_torque"

    def __init__(
        self, context: ControllerContext, config: ComputedTorqueConfig | None = None
    ) -> None:
        super().__init__()
        self.context = context
        self.config = config or ComputedTorqueConfig()
        self._model = context.model
        self._tip_surface = context.tip_surface

    def compute(self, state: ControlState, reference: ReferencePoint) -> JointVector:
        """u (N·m, shape (n,)) of the module's control law."""
        cfg = self.config
        model = self._model
        q, dq = state.q, state.dq
        delta_q = q - reference.q
        delta_dq = dq - reference.dq
        dyn = model.dynamics(q, dq)
        acceleration = reference.ddq - cfg.damping * delta_dq - cfg.stiffness * delta_q
        u = (
            dyn.mass_matrix @ acceleration
            + dyn.coriolis_matrix @ dq
            + dyn.gravity
            + model.damping * dq
        )
        normal_error = 0.0
        if cfg.force_feedforward:
            jac = model.tip_jacobian(q)
            x = model.tip_position(q)
            normal, _ = normal_row(self._tip_surface.grad(x), jac)
            u = u - normal * reference.joint_force
            normal_error = float(normal @ delta_q)
        self._diagnostics = {
            "joint_error_norm": float(np.linalg.norm(delta_q)),
            "normal_joint_error": normal_error,
        }
        return u

"""Task-space hybrid position/force control with a selection matrix (Raibert & Craig 1981).

Raibert and Craig ("Hybrid position/force control of manipulators", *ASME J. Dyn. Syst.
Meas. Control* 103(2), 1981) split the task space with a *selection matrix* S in a
*constraint frame*: position is controlled in the directions S selects, force in the
complementary directions I − S. Here the task is the tool-tip centre x (3 directions), the
constraint frame has its normal n_c along the surface normal, and

    S = I − n_c n_cᵀ        (position control in the plane ⟂ n_c)
    I − S = n_c n_cᵀ        (force control along n_c)

The position and force commands are combined in the operational-space form of Khatib
("A unified approach for motion and force control of robot manipulators: the operational space
formulation", *IEEE J. Robot. Autom.* 3(1), 1987), which decouples the task-space dynamics
with the task-space inertia Λ = (J H⁻¹ Jᵀ)⁻¹ (J = J_x the 3×n tip Jacobian)::

    a_p = ẍ_d + K_d (ẋ_d − ẋ) + K_p (x_d − x)                 position loop (m/s²)
    a_f = −K_v,f ẋ                                            active damping along n_c (m/s²)
    f_c = f_d − k_f (f_n − f_d) − k_i ∫ (f_n − f_d) dt        force loop (N), pressing along −n_c
    F   = Λ (S a_p + (I − S) a_f − J̇ q̇) − n_c f_c             task-space force (N)
    u   = Jᵀ F + N τ₀ + C(q, q̇) q̇ + g(q) + B₀ q̇
    τ₀  = H (ω_n² (q_d − q) + 2 ζ_n ω_n (q̇_d − q̇))           posture (redundancy)

with N = I − Jᵀ J̄ᵀ, J̄ = H⁻¹ Jᵀ Λ the dynamically consistent generalized inverse, so that N τ₀
does not disturb the tip (J H⁻¹ N = 0). In free motion the closed loop is

    ẍ = S a_p + (I − S) a_f + Λ⁻¹ (f_contact − n_c f_c)

and with the contact force f_contact = n f along the outward normal n it balances the force
command when n = n_c and f = f_c. The desired tip motion comes from the joint reference:
ẋ_d = J(q_d) q̇_d and ẍ_d = J(q_d) q̈_d + J̇(q_d, q̇_d) q̇_d, with x_d the reference position.

**Measured force.** The environment reads the normal contact force f ≥ 0 (N). The force along
the controlled direction is its component f_n = f (n_c · n(x)), with n(x) the unit normal of
the nominal tip-centre surface at the measured tip position (a frictionless contact pushes
along the normal), i.e. what a force sensor's reading projected on n_c gives. The integral is
accumulated by the controller (trapezoidal rule on the tick grid).

**Constraint frame.** By default the frame is *fixed* at the start of the task: n_c is the
surface normal at x_d(0), as in the original method, whose authors assumed a flat surface
(or a frame known along the task). On a curved surface (sphere, cylinder, panel) the true
normal then drifts away from n_c: the force is pushed in the wrong direction, its tangential
part is fought by the position loop, and only the component f (n_c · n) of the force is
regulated, so the force is too large by 1/cos of the drift angle. ``rotate_frame=True``
re-aligns n_c with the local normal n(x) at every tick.

**Gains (with reasons).** K_p = ω² and K_d = 2ζω act on accelerations and are shaped by Λ, so
the tangential error has the same second-order dynamics in every direction and on every arm;
ω = 20 rad/s, ζ = 1 match the computed-torque comparator. Along n_c the arm sits on the
contact spring (k ≈ 1e5 N/m, about 200 rad/s with Λ of a few kg): k_f = 0.5 keeps the added
stiffness k_f k small (the loop gain of a direct force P loop multiplies the contact
stiffness), k_i = 10 1/s removes the steady force error within a few hundred ms, and
K_v,f = 40 1/s damps the normal motion (and slows the approach in free space). The posture
loop ω_n = 10 rad/s, ζ_n = 1 only shapes the null space of the 7-dof arms (it is empty for
the planar arm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ortho_gym.reference.task import ReferencePoint
from ortho_gym.robot.model import RigidBodyTerms
from ortho_gym.type_aliases import Array, JointMatrix, JointVector, Mat3, Vec3

from .base import ControllerBase, ControllerContext, ControlState, check_finite_gain
from .protocols import DynamicsModel

#: Eigenvalues of Λ⁻¹ = J H⁻¹ Jᵀ below this fraction of the largest are treated as zero:
#: directions the tip cannot move in (the y axis of the planar arm) get zero task inertia.
SINGULAR_RCOND = 1e-6


@dataclass(frozen=True)
class TaskSpaceTerms:
    """Operational-space terms of the tip (Khatib 1987) at one configuration.

    inertia: Λ = (J H⁻¹ Jᵀ)⁺ (3×3, kg), pseudo-inverse over the reachable directions.
    inertia_sqrt: Λ^{1/2} (3×3, kg^{1/2}), its symmetric square root.
    null_projector: N = I − Jᵀ Λ J H⁻¹ (n×n): torques N τ₀ leave the tip's acceleration alone.
    """

    inertia: Mat3
    inertia_sqrt: Mat3
    null_projector: JointMatrix


def task_space_terms(
    mass_matrix: JointMatrix, jacobian: Array, rcond: float = SINGULAR_RCOND
) -> TaskSpaceTerms:
    """Λ, Λ^{1/2} and the dynamically consistent null-space projector N.

    Robust to rank-deficient Jacobians (a planar arm's zero y row, or fewer joints than task
    directions): Λ⁻¹ is diagonalised and eigenvalues below ``rcond`` times the largest are
    dropped (a pseudo-inverse). H must be positive definite.
    """
    h_inv_jt = np.linalg.solve(mass_matrix, jacobian.T)  # H⁻¹Jᵀ, n×3
    inverse = jacobian @ h_inv_jt
    inverse = 0.5 * (inverse + inverse.T)
    eig, vec = np.linalg.eigh(inverse)
    largest = float(eig[-1])
    if not largest > 0.0:
        raise ValueError("task-space inertia undefined: the Jacobian is zero")
    keep = eig > rcond * largest
    inv_eig = np.where(keep, 1.0 / np.where(keep, eig, 1.0), 0.0)
    inertia = (vec * inv_eig) @ vec.T
    inertia_sqrt = (vec * np.sqrt(inv_eig)) @ vec.T
    null_projector = np.eye(mass_matrix.shape[0]) - jacobian.T @ (inertia @ h_inv_jt.T)
    return TaskSpaceTerms(inertia, inertia_sqrt, null_projector)


def desired_tip_motion(model: DynamicsModel, reference: ReferencePoint) -> tuple[Vec3, Vec3]:
    """(ẋ_d, ẍ_d) from the joint reference: J(q_d) q̇_d and J(q_d) q̈_d + J̇(q_d, q̇_d) q̇_d."""
    kin = model.tip_kinematics(reference.q, reference.dq)
    return kin.velocity, kin.jacobian @ reference.ddq + kin.bias_acceleration


def posture_torque(
    mass_matrix: JointMatrix,
    state: ControlState,
    reference: ReferencePoint,
    omega: float,
    zeta: float,
) -> JointVector:
    """τ₀ = H (ω² (q_d − q) + 2ζω (q̇_d − q̇)): inertia-shaped posture PD towards q_d."""
    acceleration = omega * omega * (reference.q - state.q) + 2.0 * zeta * omega * (
        reference.dq - state.dq
    )
    return mass_matrix @ acceleration


def task_space_torque(
    model: DynamicsModel,
    dyn: RigidBodyTerms,
    jacobian: Array,
    terms: TaskSpaceTerms,
    task_force: Vec3,
    state: ControlState,
    reference: ReferencePoint,
    null_omega: float,
    null_zeta: float,
) -> JointVector:
    """u = J_xᵀF + C q̇ + g + B₀ q̇ (+ the posture PD in the null space of J_x when ω₀ > 0)."""
    u = (
        jacobian.T @ task_force
        + dyn.coriolis_matrix @ state.dq
        + dyn.gravity
        + model.damping * state.dq
    )
    if null_omega > 0:
        tau0 = posture_torque(
            dyn.mass_matrix,
            state,
            reference,
            null_omega,
            null_zeta,
        )
        u = u + terms.null_projector @ tau0
    return u


def _unit(v: Vec3, what: str) -> Vec3:
    norm = float(np.linalg.norm(v))
    if not norm > 1e-12:
        raise ValueError(f"{what} is undefined (zero vector)")
    return v / norm


@dataclass(frozen=True)
class RaibertCraigConfig:
    """Gains of the hybrid position/force controller.

    Parameters
    ----------
    omega:
        ω > 0 (rad/s) of the position loop; K_p = ω², K_d = 2ζω (Λ-shaped). Default 20.
    zeta:
        ζ > 0 of the position loop. Default 1 (critical damping).
    force_gain:
        k_f ≥ 0 (N/N), proportional gain on f_n − f_d. Default 0.5.
    force_integral:
        k_i ≥ 0 (1/s), integral gain on ∫(f_n − f_d) dt. Default 10.
    force_damping:
        K_v,f ≥ 0 (1/s), active damping of the tip velocity along n_c (Λ-shaped). Default 40.
    null_omega:
        ω_n ≥ 0 (rad/s) of the null-space posture loop towards q_d. Default 10.
    null_zeta:
        ζ_n ≥ 0 of the posture loop. Default 1.
    rotate_frame:
        False (default): the constraint frame is fixed at the surface normal at x_d(0), as in
        the original method. True: it follows the local surface normal n(x) at every tick.
    """

    omega: float = 20.0
    zeta: float = 1.0
    force_gain: float = 0.5
    force_integral: float = 10.0
    force_damping: float = 40.0
    null_omega: float = 10.0
    null_zeta: float = 1.0
    rotate_frame: bool = False

    def __post_init__(self) -> None:
        check_finite_gain("omega", self.omega, positive=True)
        check_finite_gain("zeta", self.zeta, positive=True)
        check_finite_gain("force_gain", self.force_gain)
        check_finite_gain("force_integral", self.force_integral)
        check_finite_gain("force_damping", self.force_damping)
        check_finite_gain("null_omega", self.null_omega)
        check_finite_gain("null_zeta", self.null_zeta)
        if not isinstance(self.rotate_frame, bool):
            raise ValueError(f"rotate_frame must be True or False, got {self.rotate_frame!r}")


class RaibertCraigController(ControllerBase):
    """Hybrid position/force control (Raibert & Craig 1981) in operational space (Khatib 1987).

    Stateful: the force integral and the fixed constraint frame are reset by :meth:`reset`;
    the fixed frame is taken from the first reference point of an episode (tick 0).
    """

    name = "raibert_craig"

    def __init__(
        self, context: ControllerContext, config: RaibertCraigConfig | None = None
    ) -> None:
        super().__init__()
        self.context = context
        self.config = config or RaibertCraigConfig()
        self._model = context.model
        self._tip_surface = context.tip_surface
        self._dt = float(context.time_step)
        self.reset()

    def reset(self) -> None:
        super().reset()
        self._frame_normal: Vec3 | None = None
        self._integral = 0.0
        self._last_error = 0.0
        self._last_tick = -1

    @property
    def frame_normal(self) -> Vec3 | None:
        """The fixed constraint-frame normal n_c of this episode (None before the first tick)."""
        return None if self._frame_normal is None else self._frame_normal.copy()

    def _integrate(self, tick: int, error: float) -> None:
        """∫(f_n − f_d) dt by the trapezoidal rule on the tick grid (N·s)."""
        if tick <= 0 or self._last_tick < 0:
            self._integral = 0.0
        elif tick != self._last_tick:
            steps = tick - self._last_tick
            self._integral += 0.5 * (self._last_error + error) * self._dt * steps
        self._last_tick = tick
        self._last_error = error

    def compute(self, state: ControlState, reference: ReferencePoint) -> JointVector:
        """u (N·m, shape (n,)) of the module's control law."""
        cfg = self.config
        model = self._model
        kin = model.tick_terms(state.q, state.dq)  # tip kinematics and H, C, g: one pass
        dyn = kin.dynamics
        h, jac = dyn.mass_matrix, kin.jacobian

        surface_normal = _unit(self._tip_surface.grad(kin.position), "surface normal n(x)")
        if self._frame_normal is None:
            self._frame_normal = _unit(np.asarray(reference.normal, float), "normal at x_d(0)")
        n_c = surface_normal if cfg.rotate_frame else self._frame_normal
        select = np.eye(3) - np.outer(n_c, n_c)  # S

        force_along = state.force * float(n_c @ surface_normal)  # f_n
        error = force_along - reference.force
        self._integrate(state.tick, error)
        force_command = (
            reference.force - cfg.force_gain * error - cfg.force_integral * self._integral
        )

        dx_d, ddx_d = desired_tip_motion(model, reference)
        x = kin.position
        a_position = (
            ddx_d
            + 2.0 * cfg.zeta * cfg.omega * (dx_d - kin.velocity)
            + cfg.omega**2 * (reference.position - x)
        )
        a_force = -cfg.force_damping * float(n_c @ kin.velocity) * n_c
        terms = task_space_terms(h, jac)
        task_force = (
            terms.inertia @ (select @ a_position + a_force - kin.bias_acceleration)
            - n_c * force_command
        )
        u = task_space_torque(
            model, dyn, jac, terms, task_force, state, reference, cfg.null_omega, cfg.null_zeta
        )
        cos_angle = float(np.clip(n_c @ surface_normal, -1.0, 1.0))
        self._diagnostics = {
            "frame_angle_deg": float(np.degrees(np.arccos(cos_angle))),
            "force_along_frame": force_along,  # f_n (N)
            "force_command": force_command,
            "force_integral": self._integral,
            "position_error_mm": 1e3 * float(np.linalg.norm(select @ (reference.position - x))),
        }
        return u

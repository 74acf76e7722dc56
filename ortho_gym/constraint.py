"""The orthogonalization principle in one place: J_φ, Q, their time derivatives, q̇_r, q̈_r, s.

Equation numbers refer to Arimoto et al., "Orthogonalization Principle for Hybrid Control of
Robot Arms under Geometric Constraint" (see ``docs/notation.md`` for the OCR errata).

Notation (n joints; the surface is the *tool-tip-centre* surface, i.e. the workpiece offset by
the tip radius, so that x below is the tip centre):

* Joint-space normal of the constraint, eq. (2)::

      a(q)  = J_xᵀ(q) ∇φ(x(q))            (n,)
      J_φ(q) = aᵀ / ‖a‖                    (1×n, stored as an (n,) array)

* Its time derivative along (q, q̇), with ẋ = J_x q̇::

      ȧ     = J̇_xᵀ ∇φ + J_xᵀ (∂²φ/∂x²) ẋ
      J̇_φ  = (I − J_φᵀJ_φ) ȧ / ‖a‖

* Tangent projector, eq. (11), and its derivative::

      Q  = I − J_φᵀ J_φ,        Q̇ = −(J̇_φᵀ J_φ + J_φᵀ J̇_φ)

  Q is symmetric and idempotent and J_φ Q = 0 (eq. 13).

* Nominal reference, eq. (9), and its analytic derivative (no finite differences)::

      q̇_r = Q (q̇_d − α Δq) + β J_φᵀ ΔF
      q̈_r = Q̇ (q̇_d − α Δq) + Q (q̈_d − α Δq̇) + β (J̇_φᵀ ΔF + J_φᵀ Δf)

  with Δq = q − q_d, Δq̇ = q̇ − q̇_d, ΔF = F − F_d (N·m·s), Δf = f − f_d (N·m), eq. (10); F
  and f are the joint-space impulse and force (f = ν(q) f_tip, see ``baselines/orthogonal.py``).
  Δf comes from the force sensor, as the paper says in section 3; q̈ is never needed.

* Residual, eqs. (14)–(15)::

      s  = q̇ − q̇_r,   s₀ = Q (Δq̇ + α Δq),   s₁ = −β J_φᵀ ΔF

  On the constraint (J_φ q̇ = 0, eq. 12) s = s₀ + s₁ with s₀ ⟂ s₁. In a compliant simulator the
  tip moves slightly along the normal, and in general s = s₀ + s₁ + J_φᵀ(J_φ q̇); the code
  computes s from its definition s = q̇ − q̇_r and reports s₀ and s₁ as defined.

Units: α in 1/s; β in rad/(N·m·s²) (it turns a joint-space impulse error ΔF in N·m·s into a
joint velocity).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ortho_gym.kernels import orthogonal_tick
from ortho_gym.type_aliases import Array, JointMatrix, JointVector, Mat3, Vec3

#: Below this norm of ∇φᵀJ_x (m per rad) the joint-space normal is undefined: the arm is at a
#: configuration where no joint motion moves the tip along the surface normal.
MIN_NORMAL_NORM = 1e-9


def normal_row(grad: Vec3, jacobian: Array) -> tuple[JointVector, float]:
    """J_φ = ∇φᵀ J_x / ‖∇φᵀ J_x‖ (eq. 2) and the norm ‖∇φᵀ J_x‖.

    Parameters
    ----------
    grad:
        ∂φ/∂x at the tip centre (3,), world frame.
    jacobian:
        J_x (3×n), the tip-centre linear Jacobian.

    Returns
    -------
    (J_φ as an (n,) array, ‖a‖ in metres per radian)
    """
    a = jacobian.T @ grad
    norm = math.sqrt(float(a @ a))
    check_normal_norm(norm)
    return a / norm, norm


def normal_row_dot(
    grad: Vec3,
    hess: Mat3,
    jacobian: Array,
    jacobian_dot: Array,
    tip_velocity: Vec3,
    normal: JointVector,
    norm: float,
) -> JointVector:
    """J̇_φ = (I − J_φᵀJ_φ)(J̇_xᵀ∇φ + J_xᵀ ∂²φ/∂x² ẋ) / ‖a‖, as an (n,) array."""
    a_dot = jacobian_dot.T @ grad + jacobian.T @ (hess @ tip_velocity)
    return (a_dot - normal * (normal @ a_dot)) / norm


def tangent_projector(normal: JointVector) -> JointMatrix:
    """Q = I − J_φᵀJ_φ (eq. 11): projects joint vectors onto the tangent plane of φ(x(q)) = 0."""
    return np.eye(normal.shape[0]) - np.outer(normal, normal)


def tangent_projector_dot(normal: JointVector, normal_dot: JointVector) -> JointMatrix:
    """Q̇ = −(J̇_φᵀJ_φ + J_φᵀJ̇_φ)."""
    return -(np.outer(normal_dot, normal) + np.outer(normal, normal_dot))


@dataclass(frozen=True)
class Gains:
    """Gains of the nominal reference (eq. 9).

    alpha:
        α > 0 (1/s), the rate at which the projected position error decays once s = 0.
    beta:
        β ≥ 0 (rad/(N·m·s²)), weight of the joint-space impulse error ΔF in q̇_r; β = 0
        removes the force terms from s, as the paper remarks after Theorem 1.
    """

    alpha: float = 20.0
    beta: float = 0.01

    def __post_init__(self) -> None:
        if not (np.isfinite(self.alpha) and self.alpha > 0):
            raise ValueError(f"alpha must be a finite number > 0, got {self.alpha!r}")
        if not (np.isfinite(self.beta) and self.beta >= 0):
            raise ValueError(f"beta must be a finite number ≥ 0, got {self.beta!r}")


@dataclass(frozen=True)
class Decomposition:
    """Everything the orthogonalization principle derives at one instant.

    All joint-space quantities are (n,) or (n×n) float64 arrays.
    """

    normal: JointVector  #: J_φ(q)
    normal_norm: float  #: ‖∇φᵀJ_x‖ (m/rad)
    normal_dot: JointVector  #: J̇_φ
    projector: JointMatrix  #: Q(q)
    projector_dot: JointMatrix  #: Q̇
    delta_q: JointVector  #: Δq = q − q_d (rad)
    delta_dq: JointVector  #: Δq̇ = q̇ − q̇_d (rad/s)
    delta_impulse: float  #: ΔF = F − F_d (N·m·s, joint-space impulse)
    delta_force: float  #: Δf = f − f_d (N·m, joint-space force)
    nominal_velocity: JointVector  #: q̇_r, eq. (9)
    nominal_acceleration: JointVector  #: q̈_r (analytic)
    residual: JointVector  #: s = q̇ − q̇_r, eq. (14)
    residual_tangent: JointVector  #: s₀ = Q(Δq̇ + αΔq)
    residual_normal: JointVector  #: s₁ = −βJ_φᵀΔF


def decompose(
    *,
    grad: Vec3,
    hess: Mat3,
    jacobian: Array,
    jacobian_dot: Array,
    q: JointVector,
    dq: JointVector,
    impulse: float,
    force: float,
    q_d: JointVector,
    dq_d: JointVector,
    ddq_d: JointVector,
    impulse_d: float,
    force_d: float,
    gains: Gains,
) -> Decomposition:
    """Compute J_φ, Q, their derivatives, q̇_r, q̈_r and s at one instant.

    ``grad`` and ``hess`` are ∂φ/∂x and ∂²φ/∂x² of the tip-centre surface at x(q);
    ``jacobian`` and ``jacobian_dot`` are J_x(q) and J̇_x(q, q̇). ``impulse`` F and
    ``force`` f are measured; ``impulse_d`` F_d and ``force_d`` f_d come from the task.
    """
    alpha, beta = gains.alpha, gains.beta
    normal, norm = normal_row(grad, jacobian)
    tip_velocity = jacobian @ dq
    normal_dot = normal_row_dot(grad, hess, jacobian, jacobian_dot, tip_velocity, normal, norm)
    projector = tangent_projector(normal)
    projector_dot = tangent_projector_dot(normal, normal_dot)

    delta_q = q - q_d
    delta_dq = dq - dq_d
    delta_impulse = impulse - impulse_d
    delta_force = force - force_d

    tangent_velocity = dq_d - alpha * delta_q
    nominal_velocity = projector @ tangent_velocity + beta * delta_impulse * normal
    nominal_acceleration = (
        projector_dot @ tangent_velocity
        + projector @ (ddq_d - alpha * delta_dq)
        + beta * (delta_impulse * normal_dot + delta_force * normal)
    )
    residual = dq - nominal_velocity
    return Decomposition(
        normal=normal,
        normal_norm=norm,
        normal_dot=normal_dot,
        projector=projector,
        projector_dot=projector_dot,
        delta_q=delta_q,
        delta_dq=delta_dq,
        delta_impulse=delta_impulse,
        delta_force=delta_force,
        nominal_velocity=nominal_velocity,
        nominal_acceleration=nominal_acceleration,
        residual=residual,
        residual_tangent=projector @ (delta_dq + alpha * delta_q),
        residual_normal=-beta * delta_impulse * normal,
    )


class TickDecomposition(NamedTuple):
    """The decomposition of one tick without the n×n matrices (what the controllers use).

    The fields of :class:`Decomposition` except Q, Q̇ and s₁, which are available as
    properties (formed on demand, as :func:`decompose` forms them); every value is
    bit-identical to :func:`decompose`'s. An immutable named tuple: it is built every tick
    (a frozen dataclass costs 4× more).
    """

    normal: JointVector  #: J_φ(q)
    normal_norm: float  #: ‖∇φᵀJ_x‖ (m/rad)
    normal_dot: JointVector  #: J̇_φ
    delta_q: JointVector  #: Δq = q − q_d (rad)
    delta_dq: JointVector  #: Δq̇ = q̇ − q̇_d (rad/s)
    delta_impulse: float  #: ΔF = F − F_d (N·s)
    delta_force: float  #: Δf = f − f_d (N)
    nominal_velocity: JointVector  #: q̇_r, eq. (9)
    nominal_acceleration: JointVector  #: q̈_r (analytic)
    residual: JointVector  #: s = q̇ − q̇_r, eq. (14)
    residual_tangent: JointVector  #: s₀ = Q(Δq̇ + αΔq)
    beta: float  #: β of the gains (for s₁)

    @property
    def projector(self) -> JointMatrix:
        """Q(q) = I − J_φᵀJ_φ (n×n, formed on demand)."""
        return tangent_projector(self.normal)

    @property
    def projector_dot(self) -> JointMatrix:
        """Q̇ = −(J̇_φᵀJ_φ + J_φᵀJ̇_φ) (n×n, formed on demand)."""
        return tangent_projector_dot(self.normal, self.normal_dot)

    @property
    def residual_normal(self) -> JointVector:
        """s₁ = −βJ_φᵀΔF."""
        return -self.beta * self.delta_impulse * self.normal

    def full(self) -> Decomposition:
        """The :class:`Decomposition` with the same values and the matrices formed."""
        return Decomposition(
            normal=self.normal,
            normal_norm=self.normal_norm,
            normal_dot=self.normal_dot,
            projector=self.projector,
            projector_dot=self.projector_dot,
            delta_q=self.delta_q,
            delta_dq=self.delta_dq,
            delta_impulse=self.delta_impulse,
            delta_force=self.delta_force,
            nominal_velocity=self.nominal_velocity,
            nominal_acceleration=self.nominal_acceleration,
            residual=self.residual,
            residual_tangent=self.residual_tangent,
            residual_normal=self.residual_normal,
        )


def check_normal_norm(norm: float) -> None:
    """``ValueError`` when ‖∇φᵀJ_x‖ ≤ :data:`MIN_NORMAL_NORM` (J_φ undefined), as
    :func:`normal_row` raises."""
    if not norm > MIN_NORMAL_NORM:
        raise ValueError(
            f"joint-space normal undefined: ‖∇φᵀJ_x‖ = {norm:.3e} ≤ {MIN_NORMAL_NORM:.0e} "
            "(the arm cannot move the tip along the surface normal here)"
        )


def decompose_tick(
    *,
    grad: Vec3,
    hess: Mat3,
    jacobian: Array,
    jacobian_dot: Array,
    q: JointVector,
    dq: JointVector,
    impulse: float,
    force: float,
    q_d: JointVector,
    dq_d: JointVector,
    ddq_d: JointVector,
    impulse_d: float,
    force_d: float,
    gains: Gains,
) -> TickDecomposition:
    """:func:`decompose` in one compiled kernel (:func:`ortho_gym.kernels.orthogonal_tick`).

    The same arguments and the same quantities, bit for bit, without numpy's per-call
    overhead (Q and Q̇ stay inside the kernel; the result's properties form them when
    asked). Inputs are float64 arrays.
    """
    q = np.asarray(q, dtype=np.float64)
    out = np.empty((8, q.shape[0]))
    norm, joint_force, joint_impulse = orthogonal_tick(
        np.asarray(grad, dtype=np.float64),
        np.asarray(hess, dtype=np.float64),
        np.asarray(jacobian, dtype=np.float64),
        np.asarray(jacobian_dot, dtype=np.float64),
        q,
        np.asarray(dq, dtype=np.float64),
        np.asarray(q_d, dtype=np.float64),
        np.asarray(dq_d, dtype=np.float64),
        np.asarray(ddq_d, dtype=np.float64),
        float(impulse_d),
        float(force_d),
        float(gains.alpha),
        float(gains.beta),
        float(force),
        float(impulse),
        False,
        0.0,
        0.0,
        0,
        out,
    )
    return tick_decomposition(
        out, norm, joint_impulse - impulse_d, joint_force - force_d, gains.beta
    )


def tick_decomposition(
    rows: Array, norm: float, delta_impulse: float, delta_force: float, beta: float
) -> TickDecomposition:
    """The :class:`TickDecomposition` of :func:`ortho_gym.kernels.orthogonal_tick`'s output
    rows (checks the normal's norm first)."""
    check_normal_norm(norm)
    return TickDecomposition(
        rows[0],
        norm,
        rows[1],
        rows[2],
        rows[3],
        delta_impulse,
        delta_force,
        rows[4],
        rows[5],
        rows[6],
        rows[7],
        float(beta),
    )

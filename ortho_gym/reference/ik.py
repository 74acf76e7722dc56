"""Inverse kinematics of the tool-tip centre, with posture regularisation for redundant arms.

Only the tip-centre *position* is constrained (the tool is a sphere, so its orientation does not
change the contact). For an arm with n > 3 joints (or a planar arm whose task space is 2-D)
the remaining freedom is resolved by pulling the posture towards a preferred one in the null
space of J_x:

    q̇ = J_x⁺ (ẋ_d + k_x (x_d − x(q))) + (I − J_x⁺ J_x) k_q (q_post − q)

Integrated along a path, this gives a joint trajectory that is smooth (it solves an ODE with a
smooth right-hand side) and whose velocity is exactly consistent with the task velocity,
J_x q̇_d = ẋ_d; a Newton correction on each sample keeps ‖x(q_d) − x_d‖ below 1e-10 m.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from ortho_gym.type_aliases import Array, JointVector, Vec3

#: Smallest singular value of J_x (m/rad) accepted along a reference; below it the arm is
#: too close to a singular configuration for the task.
MIN_SINGULAR_VALUE = 1e-3


class KinematicModel(Protocol):
    """What the IK needs from a robot model."""

    @property
    def n(self) -> int: ...

    def tip_position(self, q: JointVector) -> Vec3: ...

    def tip_jacobian(self, q: JointVector) -> Array: ...


def _pinv(jacobian: Array) -> tuple[Array, float]:
    """Pseudo-inverse of J_x over its non-trivial rows and J_x's smallest relevant singular value.

    Rows that are identically zero (the out-of-plane row of a planar arm) are dropped first so
    that the rank test is meaningful.
    """
    u, sv, vt = np.linalg.svd(jacobian, full_matrices=False)
    keep = sv > 1e-12 * max(1.0, sv[0])
    sv_kept = sv[keep]
    pinv = (vt[keep].T / sv_kept) @ u[:, keep].T
    return pinv, float(sv_kept[-1])


class IKError(ValueError):
    """The inverse kinematics could not reach a target (unreachable or singular)."""


def solve_position(
    model: KinematicModel,
    target: Vec3,
    q_start: JointVector,
    posture: JointVector,
    *,
    posture_gain: float = 0.2,
    tolerance: float = 1e-11,
    max_iterations: int = 500,
) -> JointVector:
    """q with x(q) = target, close to ``posture`` (damped Newton with null-space pull).

    Raises
    ------
    IKError
        If the target is not reached within ``max_iterations``.
    """
    q = np.array(q_start, dtype=float)
    target = np.asarray(target, dtype=float)
    error = np.inf
    for _ in range(max_iterations):
        x = model.tip_position(q)
        jac = model.tip_jacobian(q)
        pinv, _ = _pinv(jac)
        e = target - x
        error = float(np.linalg.norm(e))
        step_task = pinv @ e
        step_null = (np.eye(q.size) - pinv @ jac) @ (posture - q)
        scale = min(1.0, 0.2 / max(float(np.linalg.norm(step_task)), 1e-12))
        q = q + scale * step_task + posture_gain * step_null
        if error < tolerance and float(np.linalg.norm(step_null)) < 1e-6:
            return q
    if error < 1e-9:
        return q
    raise IKError(f"target {np.round(target, 4).tolist()} not reached (residual {error:.2e} m)")


def track_path(
    model: KinematicModel,
    positions: Array,
    velocities: Array,
    q_start: JointVector,
    posture: JointVector,
    time_step: float,
    *,
    posture_gain: float = 2.0,
    newton_tolerance: float = 1e-11,
) -> tuple[Array, Array]:
    """Joint positions and velocities along a tip-centre trajectory.

    Parameters
    ----------
    positions, velocities:
        x_d (N×3, m) and ẋ_d (N×3, m/s) on the tick grid ``t_k = k·time_step``.
    q_start:
        A configuration with x(q_start) = positions[0] (from :func:`solve_position`).
    posture:
        Preferred posture q_post; ``posture_gain`` k_q (1/s) is the null-space pull rate.

    Returns
    -------
    (q_d (N×n), q̇_d (N×n)) with J_x(q_d) q̇_d = ẋ_d exactly and x(q_d) = x_d to
    ``newton_tolerance``.
    """
    count = positions.shape[0]
    n = q_start.size
    q_path = np.empty((count, n))
    dq_path = np.empty((count, n))
    eye = np.eye(n)
    q = np.array(q_start, dtype=float)

    def velocity(qk: JointVector, k: int) -> tuple[JointVector, Array, Array]:
        jac = model.tip_jacobian(qk)
        pinv, smallest = _pinv(jac)
        if smallest < MIN_SINGULAR_VALUE:
            raise IKError(
                f"reference passes near a singular configuration at t = {k * time_step:.3f} s "
                f"(smallest singular value of J_x {smallest:.1e} m/rad)"
            )
        dq = pinv @ velocities[k] + (eye - pinv @ jac) @ (posture_gain * (posture - qk))
        return dq, jac, pinv

    for k in range(count):
        # Newton correction onto x_d(t_k): minimum-norm steps, so the null-space motion is
        # that of the ODE.
        for _ in range(20):
            e = positions[k] - model.tip_position(q)
            if float(np.linalg.norm(e)) < newton_tolerance:
                break
            pinv, _ = _pinv(model.tip_jacobian(q))
            q = q + pinv @ e
        else:
            raise IKError(
                f"tip target at t = {k * time_step:.3f} s not reached "
                f"(residual {float(np.linalg.norm(e)):.2e} m)"
            )
        dq, _, _ = velocity(q, k)
        q_path[k] = q
        dq_path[k] = dq
        if k + 1 < count:
            # Heun step of the IK ODE towards the next sample.
            q_pred = q + time_step * dq
            dq_next, _, _ = velocity(q_pred, k + 1)
            q = q + 0.5 * time_step * (dq + dq_next)
    return q_path, dq_path

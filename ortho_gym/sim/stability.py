"""Numerical stability of the simulated plant at the chosen tick, checked before an episode.

PyBullet applies the URDF joint damping B₀ explicitly, as the torque −B₀q̇ of the velocity at
the start of the tick (see :mod:`ortho_gym.sim.world`). Its velocity update is then

    q̇⁺ = q̇ − Δt H(q)⁻¹ B₀ q̇ + …,

explicit Euler on q̈ = −H⁻¹B₀q̇, which is stable only while Δt·λ_max(H⁻¹B₀) < 2 and
oscillates from one tick to the next above 1. A light link behind a damped joint (H_jj small,
B₀,j Δt/H_jj large) violates it: the joint's speed grows each tick until PyBullet's velocity
clamp (:data:`MAX_JOINT_VELOCITY`) holds it, with a state that stays finite and an episode that
looks plausible. :func:`check_plant_stability` refuses such a plant at make time, over the
postures the task visits, with the ratio the controllers' own damping still has to fit
under (:data:`DAMPING_STEP_LIMIT` = 1, half the stability bound; the named robots have 0.51).
It also refuses a reference whose joint speeds reach the clamp.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from ortho_gym.type_aliases import Array

if TYPE_CHECKING:
    from ortho_gym.reference.task import Reference
    from ortho_gym.robot.model import RobotModel

#: PyBullet's clamp on every joint speed (rad/s); the world sets it explicitly.
MAX_JOINT_VELOCITY = 100.0
#: Largest accepted Δt·λ_max(H⁻¹B₀) over the task's postures (stability needs < 2).
DAMPING_STEP_LIMIT = 1.0
#: Postures sampled along the reference for the check.
POSTURE_SAMPLES = 200


def damping_step_ratio(
    model: RobotModel, postures: Array, time_step: float
) -> tuple[float, int, int]:
    """(max over ``postures`` of Δt·λ_max(H⁻¹B₀), index of that posture, joint most concerned).

    The joint is the one with the largest Δt·B₀,j·(H⁻¹)_jj at that posture.
    """
    damping = np.asarray(model.damping, dtype=float)
    if not np.any(damping > 0.0):
        return 0.0, 0, 0
    root = np.sqrt(damping)
    worst, where, joint = 0.0, 0, 0
    for k, q in enumerate(postures):
        inverse = np.linalg.inv(model.mass_matrix(q))
        symmetric = root[:, None] * inverse * root[None, :]  # B^½ H⁻¹ B^½: same eigenvalues
        ratio = time_step * float(np.linalg.eigvalsh(symmetric)[-1])
        if ratio > worst:
            worst, where = ratio, k
            joint = int(np.argmax(damping * np.diag(inverse)))
    return worst, where, joint


def check_plant_stability(model: RobotModel, reference: Reference, time_step: float) -> None:
    """``ValueError`` when the plant cannot be simulated faithfully at ``time_step``.

    Checked over every posture q_d(t) of the reference (:data:`POSTURE_SAMPLES` of them) and
    the home posture: Δt·λ_max(H⁻¹B₀) ≤ :data:`DAMPING_STEP_LIMIT`; and max |q̇_d| below both
    :data:`MAX_JOINT_VELOCITY` (the URDF's velocity limits are the controllers' concern: the
    simulator does not enforce them under torque control).
    """
    q = np.asarray(reference.q)
    step = max(1, q.shape[0] // POSTURE_SAMPLES)
    postures = np.vstack([q[::step], np.asarray(model.home)[None, :]])
    ratio, where, j = damping_step_ratio(model, postures, time_step)
    names = model.joint_names
    if ratio > DAMPING_STEP_LIMIT:
        h_jj = float(model.mass_matrix(postures[where])[j, j])
        b_j = float(model.damping[j])
        raise ValueError(
            f"the plant is numerically unstable at time_step={time_step!r} s: joint "
            f"{names[j]!r} has joint damping B₀ = {b_j:.3g} N·m·s/rad against an inertia "
            f"H_jj = {h_jj:.3g} kg·m² (Δt·λ_max(H⁻¹B₀) = {ratio:.3g}; PyBullet integrates the "
            f"damping explicitly, which needs it ≤ {DAMPING_STEP_LIMIT:g}); use "
            f"time_step ≤ {time_step * DAMPING_STEP_LIMIT / ratio:.3g} s, a smaller "
            "joint_damping for that joint, or a link with more inertia"
        )
    speed = np.max(np.abs(np.asarray(reference.dq)), axis=0)
    over = np.flatnonzero(speed >= MAX_JOINT_VELOCITY)
    if over.size:
        j = int(over[0])
        raise ValueError(
            f"the reference moves joint {names[j]!r} at {speed[j]:.3g} rad/s, at or above the "
            f"simulator's velocity clamp {MAX_JOINT_VELOCITY:g} rad/s; make the task slower "
            "(a longer duration)"
        )

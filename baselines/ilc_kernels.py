"""The per-tick law of the iterative learning controller as one compiled call (numba).

:meth:`~ortho_gym.baselines.ilc.LearningController.compute` made about forty small numpy and
Python calls per tick (the decomposition's wrappers, the torque of eq. (49′), the tangent
error, the records, a diagnostics dict), each costing more in its overhead than in its
arithmetic at n ≤ 7. :func:`ilc_tick` does that work in one call; what stays in Python is the
model's kinematics (Pinocchio) and, for a surface other than a sphere, ∇φ(x).

The arithmetic is that of the code it replaced, in its order, so the torques and the records
are bit-identical to it (the golden trajectories run two trials of the ILC):

* the joint-space normal, f_φ and the trapezoidal F_φ are those of
  :func:`ortho_gym.kernels.orthogonal_tick` (``integrate=True``), of which the ILC uses only
  J_φ, Δq, ΔF_φ and Δf_φ (the rest, J̇_φ, q̇_r, q̈_r, s, needs ∇²φ and J̇_x and is not formed);
* every matrix product is ``np.dot``, the BLAS call numpy's ``@`` makes; ‖v‖ is
  √(v·v), as ``np.linalg.norm`` computes it; elementwise sums keep numpy's order;
* the oblique tangent error is :func:`ortho_gym.kernels.oblique_tangent_error` itself and the
  sphere's ∇φ is :func:`ortho_gym.kernels.sphere_grad_hess` itself.

Compiled once and cached on disk (``cache=True``), as :mod:`ortho_gym.kernels`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ortho_gym.kernels import oblique_tangent_error, sphere_grad_hess
from ortho_gym.type_aliases import Array

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}

#: :func:`ilc_tick`'s status (``scratch[0]``): the torque is valid.
DONE = 0
#: ∇φ(x) must come from the surface in Python (a sphere's centre or a non-finite point):
#: nothing was changed.
NEEDS_GRADIENT = 1
#: ‖J_xᵀ∇φ‖ is not above the minimum (``scratch[1]`` holds it): the impulse integrator has
#: advanced, as the decomposition's did before it raised, and nothing was recorded.
NORMAL_UNDEFINED = 2

#: Layout of the integrator state (float64): the last tick seen (−1: none; integers are
#: exact), f_φ at it (N·m), F_φ (N·m·s).
LAST_TICK, LAST_FORCE, IMPULSE = 0, 1, 2


@njit(**_JIT)
def posture_cached(postures: Array, k: int, q_d: Array) -> bool:
    """Whether row ``k`` of ``postures`` equals q_d element by element (``np.array_equal``:
    a NaN row, the empty cache, never does)."""
    n = q_d.shape[0]
    if postures.shape[1] != n:
        return False
    for i in range(n):
        if not postures[k, i] == q_d[i]:
            return False
    return True


@njit(**_JIT)
def ilc_tick(
    q: Array,
    dq: Array,
    q_d: Array,
    tip_normal: Array,
    position: Array,
    jacobian: Array,
    grad: Array,
    sphere_rotation: Array,
    sphere_origin: Array,
    use_sphere: bool,
    degenerate: float,
    tick: int,
    force: float,
    impulse_d: float,
    force_d: float,
    time_step: float,
    min_norm: float,
    integrator: Array,
    torque_memory: Array,
    force_memory: Array,
    stiffness: Array,
    damping: Array,
    desired_jacobian: Array,
    fill_desired: bool,
    desired_postures: Array,
    desired_normals: Array,
    impulse_feedback: float,
    force_feedforward: bool,
    desired_direction: bool,
    tip_error: bool,
    rec_e: Array,
    rec_normal: Array,
    rec_f: Array,
    seen: Array,
    scratch: Array,
) -> Array:
    """v of eq. (49′) (N·m, (n,)) at tick ``tick``, with the records of the tick written.

    With k = clip(tick, 0, n_ticks − 1), a = J_xᵀ∇φ(x), J_φ = a/‖a‖, f_φ = ‖a‖ f,
    F_φ by the trapezoidal rule over the ticks since ``integrator[LAST_TICK]`` (restarted at
    0 on tick ≤ 0 or when no tick was seen), ΔF_φ = F_φ − F_φ,d, Δf_φ = f_φ − f_φ,d::

        v = u_k − A Δq − B₁ q̇ + J_φᵀ(q_d) σ_k + J_φᵀ (γ ΔF_φ − f_φ,d)

    (σ along J_φ(q) when not ``desired_direction``; −f_φ,d only with ``force_feedforward``).
    Records at row k: the tangent error (P Δq, oblique, when ``tip_error``, else Q Δq), J_φ,
    Δf_φ + γ ΔF_φ, and ``seen[k]``.

    Inputs: ``jacobian`` J_x (its first three rows are used, any layout), x (m), ∇φ(x) in
    ``grad`` unless ``use_sphere`` (then ∇φ of the sphere of ``sphere_rotation``,
    ``sphere_origin`` at x; ``degenerate``: the distance from its centre below which
    ∇φ is left to the surface), ``force`` f (N), ``impulse_d`` F_φ,d (N·m·s), ``force_d``
    f_φ,d (N·m). When ``fill_desired``, row k of the desired-normal cache becomes
    J_xᵀ(q_d) n_d / ‖J_xᵀ(q_d) n_d‖ from ``desired_jacobian`` J_x(q_d) (3, n) and row k of
    ``desired_postures`` q_d. ``scratch[0]`` receives the status (:data:`DONE`,
    :data:`NEEDS_GRADIENT`, :data:`NORMAL_UNDEFINED`), ``scratch[1]`` ‖a‖; the torque is
    valid for :data:`DONE` only.
    """
    n = q.shape[0]
    if use_sphere:
        if not (
            math.isfinite(position[0]) and math.isfinite(position[1]) and math.isfinite(position[2])
        ):
            scratch[0] = NEEDS_GRADIENT
            return np.empty(0)
        grad, _, rho = sphere_grad_hess(sphere_rotation, sphere_origin, position)
        if rho < degenerate:
            scratch[0] = NEEDS_GRADIENT
            return np.empty(0)
    jac = np.empty((3, n))
    for i in range(3):
        for j in range(n):
            jac[i, j] = jacobian[i, j]
    # orthogonal_tick's normal, force and impulse (integrate=True), in its order
    a = np.dot(jac.T, grad)
    norm = math.sqrt(np.dot(a, a))
    normal = a / norm
    joint_force = norm * force
    # steps < 0 restarts F_φ at 0 (first tick), 0 keeps it (the same tick again)
    last_tick = integrator[LAST_TICK]
    steps = -1 if tick <= 0 or last_tick < 0 else tick - int(last_tick)
    if steps < 0:
        joint_impulse = 0.0
    elif steps == 0:
        joint_impulse = integrator[IMPULSE]
    else:
        joint_impulse = (
            integrator[IMPULSE] + 0.5 * (integrator[LAST_FORCE] + joint_force) * time_step * steps
        )
    integrator[LAST_TICK] = tick
    integrator[LAST_FORCE] = joint_force
    integrator[IMPULSE] = joint_impulse
    scratch[1] = norm
    if not norm > min_norm:
        scratch[0] = NORMAL_UNDEFINED
        return np.empty(0)
    delta_q = q - q_d
    delta_impulse = joint_impulse - impulse_d
    delta_force = joint_force - force_d

    n_ticks = torque_memory.shape[0]
    k = min(max(tick, 0), n_ticks - 1)
    along_measured = impulse_feedback * delta_impulse
    if force_feedforward:
        along_measured -= force_d
    sigma = force_memory[k]
    if desired_direction:
        if fill_desired:
            a_d = np.dot(desired_jacobian.T, tip_normal)
            norm_d = math.sqrt(np.dot(a_d, a_d))
            for i in range(n):
                desired_normals[k, i] = a_d[i] / norm_d
                desired_postures[k, i] = q_d[i]
        direction = desired_normals[k]
    else:
        direction = normal
    stiff = np.dot(stiffness, delta_q)
    damp = np.dot(damping, dq)
    torque = np.empty(n)
    for i in range(n):
        learned = torque_memory[k, i] - stiff[i] - damp[i] + direction[i] * sigma
        torque[i] = learned + normal[i] * along_measured

    if tip_error:
        error = oblique_tangent_error(jac, tip_normal, normal, delta_q)
    else:
        projector = np.empty((n, n))
        for i in range(n):
            for j in range(n):
                projector[i, j] = (1.0 if i == j else 0.0) - normal[i] * normal[j]
        error = np.dot(projector, delta_q)
    for i in range(n):
        rec_e[k, i] = error[i]
        rec_normal[k, i] = normal[i]
    rec_f[k] = delta_force + impulse_feedback * delta_impulse
    seen[k] = True
    scratch[0] = DONE
    return torque

"""Compiled per-tick kernels (numba): the orthogonal decomposition and the controllers' laws.

At n ≤ 7 joints every numpy call costs more in its Python overhead (~1 µs) than in its
arithmetic, and one tick of the hybrid controller made about a hundred of them. These kernels
do the same arithmetic in plain loops, compiled once by numba and cached on disk
(``cache=True``, next to this file in ``__pycache__``), so that vector-env workers and Ray
tasks load the machine code instead of compiling again. ``error_model="numpy"``: a division
by zero gives inf/nan as in numpy (the callers check the norm they divide by and raise).

The math is that of :mod:`ortho_gym.constraint` (see its docstring for the equations), and
so is the arithmetic: every product is ``np.dot``, which numba sends to the same BLAS calls
as numpy's ``@`` (measured bit-identical for every shape used here), and every elementwise
expression keeps the numpy code's order. The results are bit-identical to the numpy code:
they must be, since one ulp of torque grows through the contact solver to ~1e-9 of the
trajectory within 0.4 s (measured; the golden tests' tolerance). The closed form
Q v = v − J_φᵀ(J_φ v) would save a few multiplications but round differently; in compiled
code forming the 7×7 Q costs less than 0.1 µs, so Q is formed as the numpy code forms it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ortho_gym.surfaces.linked import linked_surface_grad_hess
from ortho_gym.type_aliases import Array

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}


@njit(**_JIT)
def orthogonal_tick(
    grad: Array,
    hess: Array,
    jacobian: Array,
    jacobian_dot: Array,
    q: Array,
    dq: Array,
    q_d: Array,
    dq_d: Array,
    ddq_d: Array,
    impulse_d: float,
    force_d: float,
    alpha: float,
    beta: float,
    force: float,
    impulse: float,
    integrate: bool,
    last_force: float,
    time_step: float,
    steps: int,
    out: Array,
) -> tuple:
    """(‖a‖, f_φ, F_φ) at one instant, and the rows of ``out`` (8, n) set to J_φ, J̇_φ, Δq,
    Δq̇, q̇_r, q̈_r, s, s₀ (one buffer: returning eight arrays costs 2 µs more, measured).

    The operations of :func:`ortho_gym.constraint.decompose`, in its order (Q and Q̇ are
    formed as it forms them, each product is a BLAS ``np.dot`` as numpy's ``@`` is), so the
    results are bit-identical to it.

    ``integrate`` False: ``force`` and ``impulse`` are the joint-space f_φ and F_φ. True:
    ``force`` is the tip force f (N), f_φ = ‖a‖ f, and F_φ is ``impulse`` advanced by the
    trapezoidal rule over ``steps`` ticks from ``last_force`` (``steps`` < 0 restarts it at
    0, ``steps`` = 0 keeps it), exactly as :class:`~ortho_gym.baselines.orthogonal
    .OrthogonalTerms` integrates it.
    """
    n = q.shape[0]
    a = np.dot(jacobian.T, grad)
    norm = math.sqrt(np.dot(a, a))
    normal = a / norm
    if integrate:
        joint_force = norm * force
        if steps < 0:
            joint_impulse = 0.0
        elif steps == 0:
            joint_impulse = impulse
        else:
            joint_impulse = impulse + 0.5 * (last_force + joint_force) * time_step * steps
    else:
        joint_force = force
        joint_impulse = impulse
    tip_velocity = np.dot(jacobian, dq)
    a_dot = np.dot(jacobian_dot.T, grad) + np.dot(jacobian.T, np.dot(hess, tip_velocity))
    normal_dot = (a_dot - normal * np.dot(normal, a_dot)) / norm
    projector = np.empty((n, n))
    projector_dot = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            projector[i, j] = (1.0 if i == j else 0.0) - normal[i] * normal[j]
            projector_dot[i, j] = -(normal_dot[i] * normal[j] + normal[i] * normal_dot[j])

    delta_q = q - q_d
    delta_dq = dq - dq_d
    delta_impulse = joint_impulse - impulse_d
    delta_force = joint_force - force_d
    tangent_velocity = dq_d - alpha * delta_q
    nominal_velocity = np.dot(projector, tangent_velocity) + beta * delta_impulse * normal
    nominal_acceleration = (
        np.dot(projector_dot, tangent_velocity)
        + np.dot(projector, ddq_d - alpha * delta_dq)
        + beta * (delta_impulse * normal_dot + delta_force * normal)
    )
    residual = dq - nominal_velocity
    residual_tangent = np.dot(projector, delta_dq + alpha * delta_q)
    out[0] = normal
    out[1] = normal_dot
    out[2] = delta_q
    out[3] = delta_dq
    out[4] = nominal_velocity
    out[5] = nominal_acceleration
    out[6] = residual
    out[7] = residual_tangent
    return norm, joint_force, joint_impulse


@njit(**_JIT)
def hybrid_torque(
    mass: Array,
    coriolis: Array,
    gravity: Array,
    damping: Array,
    normal: Array,
    nominal_velocity: Array,
    nominal_acceleration: Array,
    residual: Array,
    force_term: float,
    shaping: float,
    friction: float,
    jacobian: Array,
) -> tuple:
    """u of eq. (16) with −λHs and ξJ_xᵀJ_x q̇_r, and sᵀHs (see :mod:`.baselines.hybrid`).

    u = H q̈_r + C q̇_r + B₀ q̇_r + g − J_φᵀ ``force_term`` − λ H s (+ ξ J_xᵀ(J_x q̇_r) when
    ``friction`` ξ ≠ 0), ``force_term`` = f_φ,d − γΔF_φ, λ = ``shaping``: the hybrid
    controller's operations in its order, bit-identical to them.
    """
    u = (
        np.dot(mass, nominal_acceleration)
        + np.dot(coriolis, nominal_velocity)
        + damping * nominal_velocity
        + gravity
        - normal * force_term
        - shaping * np.dot(mass, residual)
    )
    if friction != 0.0:
        u = u + friction * np.dot(jacobian.T, np.dot(jacobian, nominal_velocity))
    return u, np.dot(np.dot(residual, mass), residual)


@njit(**_JIT)
def oblique_tangent_error(jacobian: Array, tip_normal: Array, normal: Array, delta: Array) -> Array:
    """P Δq, the tip-tangential part of Δq, with P = I − w J_φ/(J_φ w).

    w = J_x⁺ n_d (least squares, LAPACK gelsd as ``np.linalg.lstsq``) is the least-norm joint
    motion that moves the tip centre along the surface normal n_d only (defined for
    redundant and planar arms alike). P is idempotent, J_φ P = 0 and P w = 0, so J_x PΔq is,
    to first order, the tangential part of the tip error J_xΔq (the ILC's tangent error).
    P is formed and applied as the ILC formed it (bit-identical).
    """
    w = np.linalg.lstsq(np.ascontiguousarray(jacobian), np.ascontiguousarray(tip_normal))[0]
    return oblique_projection(w, normal, delta)


@njit(**_JIT)
def oblique_projection(w: Array, normal: Array, delta: Array) -> Array:
    """P Δq with P = I − w J_φ/(J_φ w), formed and applied as the ILC formed it (the shared
    last step of :func:`oblique_tangent_error` and of the ILC's compiled tick)."""
    n = normal.shape[0]
    scaled = w / np.dot(normal, w)
    projector = np.empty((n, n))
    for i in range(n):
        for j in range(n):
            projector[i, j] = (1.0 if i == j else 0.0) - scaled[i] * normal[j]
    return np.dot(projector, delta)


#: Layout of :func:`hybrid_law`'s parameters: α (1/s), β, γ (1/s), λ (1/s), ξ (N·s/m),
#: Δt (s), the sphere's degenerate distance (m), the minimum ‖J_xᵀ∇φ‖ (m/rad).
(HYBRID_ALPHA, HYBRID_BETA, HYBRID_GAMMA, HYBRID_SHAPING, HYBRID_FRICTION, HYBRID_TIME_STEP,
 HYBRID_DEGENERATE, HYBRID_MIN_NORM) = range(8)  # fmt: skip
#: Layout of its state: the impulse integrator of
#: :class:`~ortho_gym.baselines.orthogonal.OrthogonalTerms` (last tick seen, −1: none; f_φ at
#: it, N·m; F_φ, N·m·s), then the last tick computed's ‖J_xᵀ∇φ‖, ΔF_φ, Δf_φ and sᵀHs (its
#: rows of :func:`orthogonal_tick` are in ``rows``): the controller's diagnostics.
(LAW_LAST_TICK, LAW_LAST_FORCE, LAW_IMPULSE, LAW_NORM, LAW_DELTA_IMPULSE, LAW_DELTA_FORCE,
 LAW_S_H_S) = range(7)  # fmt: skip
#: :func:`hybrid_law`'s statuses: the torque is formed; or not, and the caller's
#: Python law must run the tick (the sphere's centre, or J_φ undefined, where it raises).
LAW_DONE, LAW_LEFT = 0, 1


@njit(**_JIT)
def integrated_tick(
    grad: Array, hess: Array, jacobian: Array, jacobian_dot: Array, q: Array, dq: Array,
    q_d: Array, dq_d: Array, ddq_d: Array, impulse_d: float, force_d: float, alpha: float,
    beta: float, force: float, tick: int, time_step: float, state: Array, out: Array,
) -> tuple:  # fmt: skip
    """:func:`orthogonal_tick` at the env tick ``tick`` with the measured tip force ``force``
    (N), F_φ advanced by the trapezoidal rule over the ticks since the last one seen, as
    :class:`~ortho_gym.baselines.orthogonal.OrthogonalTerms` does: ``state[:3]`` is that
    integrator (:data:`LAW_LAST_TICK`, :data:`LAW_LAST_FORCE`, :data:`LAW_IMPULSE`; a last
    tick < 0 or ``tick`` ≤ 0 restarts F_φ at 0, the same tick again keeps it), advanced here.
    (‖a‖, f_φ, F_φ), the rows into ``out``: the compiled laws' decomposition."""
    last_tick = state[LAW_LAST_TICK]
    steps = -1 if tick <= 0 or last_tick < 0 else tick - int(last_tick)
    norm, joint_force, joint_impulse = orthogonal_tick(
        grad, hess, jacobian, jacobian_dot, q, dq, q_d, dq_d, ddq_d, impulse_d, force_d, alpha,
        beta, force, state[LAW_IMPULSE], True, state[LAW_LAST_FORCE], time_step, steps, out,
    )  # fmt: skip
    state[LAW_LAST_TICK] = tick
    state[LAW_LAST_FORCE] = joint_force
    state[LAW_IMPULSE] = joint_impulse
    return norm, joint_force, joint_impulse


@njit(**_JIT)
def hybrid_law(
    position: Array, jacobian: Array, jacobian_dot: Array, mass: Array, coriolis: Array,
    gravity: Array, q: Array, dq: Array, q_d: Array, dq_d: Array, ddq_d: Array,
    impulse_d: float, force_d: float, force: float, tick: int, surface: Array, grad: Array,
    hess: Array, params: Array, damping: Array, state: Array, rows: Array, torque: Array,
) -> int:  # fmt: skip
    """:meth:`HybridController.compute <ortho_gym.baselines.hybrid.HybridController.compute>`
    in one call, on a tip surface described for
    :func:`~ortho_gym.surfaces.compiled.surface_grad_hess` (``surface``: a sphere, a cylinder,
    a panel) or one of constant ∇φ, ∇²φ (``surface`` empty, ``grad``, ``hess``: a plane): u
    (N·m) into ``torque``, the status.

    The model's terms at (q, q̇) (x, J_x, J̇_x, H, C, g of ``tick_terms``), then ∇φ, ∇²φ of the
    surface at x (:func:`~ortho_gym.surfaces.linked.linked_surface_grad_hess`), the
    decomposition with the trapezoidal F_φ (:func:`orthogonal_tick`, ``integrate``), and u of
    :func:`hybrid_torque` with the force term f_φ,d − γΔF_φ: the Python law's calls in its
    order, so u is bit-identical to it.
    ``force`` is the measured tip force f (N); ``params`` and ``state`` as laid out above.
    :data:`LAW_LEFT` where the surface's ``grad_hess`` raises (the sphere's centre, the
    cylinder's axis, a non-finite x; nothing changed) or when ‖J_xᵀ∇φ‖ is not above the
    minimum (the integrator has advanced, as the Python law's before it raises).
    """
    if surface.shape[0] > 0:
        found, grad, hess = linked_surface_grad_hess(surface, position, params[HYBRID_DEGENERATE])
        if not found:
            return LAW_LEFT
    out = np.empty(rows.shape)
    norm, joint_force, joint_impulse = integrated_tick(
        grad, hess, jacobian, jacobian_dot, q, dq, q_d, dq_d, ddq_d, impulse_d, force_d,
        params[HYBRID_ALPHA], params[HYBRID_BETA], force, tick, params[HYBRID_TIME_STEP],
        state, out,
    )  # fmt: skip
    if not norm > params[HYBRID_MIN_NORM]:
        return LAW_LEFT
    delta_impulse = joint_impulse - impulse_d
    u, s_h_s = hybrid_torque(
        mass, coriolis, gravity, damping, out[0], out[4], out[5], out[6],
        force_d - params[HYBRID_GAMMA] * delta_impulse, params[HYBRID_SHAPING],
        params[HYBRID_FRICTION], jacobian,
    )  # fmt: skip
    torque[:] = u
    rows[:, :] = out
    state[LAW_NORM] = norm
    state[LAW_DELTA_IMPULSE] = delta_impulse
    state[LAW_DELTA_FORCE] = joint_force - force_d
    state[LAW_S_H_S] = s_h_s
    return LAW_DONE

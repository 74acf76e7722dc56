"""The per-tick law of the iterative learning controller as one compiled call (numba).

:meth:`~ortho_gym.baselines.ilc.LearningController.compute` made about forty small numpy and
Python calls per tick (the decomposition's wrappers, the torque of eq. (49′), the tangent
error, the records, a diagnostics dict), each costing more in its overhead than in its
arithmetic at n ≤ 7. :func:`ilc_tick` does that work in one call; what stays in Python is the
model's kinematics (Pinocchio: x(q), J_x(q), and J_x(q_d) when a tick's q_d is not in the
desired-normal cache, i.e. in a first trial), ∇φ(x) for a surface other than a sphere, and
the diagnostics, formed from the records when the env asks for them (once per policy step).

Where the time goes (PolishSphere, iiwa7, ~20 µs per tick on a busy 2-core EPYC): LAPACK's
dgelsd for w = J_x⁺ n_d about half, numba's argument unboxing (30 arguments) ~2 µs,
Pinocchio with its Python wrappers ~3 µs, the BLAS calls (6 dgemv, 3 ddot) ~1.5 µs.

The arithmetic is that of the code it replaced, in its order, so the torques and the records
are bit-identical to it (the golden trajectories run two trials of the ILC):

* the joint-space normal, f_φ and the trapezoidal F_φ are those of
  :func:`ortho_gym.kernels.orthogonal_tick` (``integrate=True``), of which the ILC uses only
  J_φ, Δq, ΔF_φ and Δf_φ (the rest, J̇_φ, q̇_r, q̈_r, s, needs ∇²φ and J̇_x and is not formed);
* every matrix product is ``np.dot``, the BLAS call numpy's ``@`` makes; ‖v‖ is
  √(v·v), as ``np.linalg.norm`` computes it; elementwise sums keep numpy's order;
* the oblique tangent error is :func:`ortho_gym.kernels.oblique_tangent_error`'s, with its
  least-squares solve the very LAPACK call numba's ``np.linalg.lstsq`` makes, without the
  workspace query and the allocations (:func:`tip_tangent_error`); the sphere's ∇φ is
  :func:`ortho_gym.surfaces.compiled.sphere_grad_hess`'s (without its ∇²φ).

Compiled once and cached on disk (``cache=True``), as :mod:`ortho_gym.kernels`.
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import binding
from numba import njit, types
from numba.extending import get_cython_function_address

from ortho_gym.kernels import oblique_projection
from ortho_gym.type_aliases import Array

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}

# LAPACK's dgelsd, the routine numba's np.linalg.lstsq calls (scipy's LAPACK), linked by name
# so that the cached machine code finds it in every process; called directly, it needs no
# workspace query and no allocation per tick.
_DGELSD = "ortho_gym_ilc_dgelsd"
binding.add_symbol(_DGELSD, get_cython_function_address("scipy.linalg.cython_lapack", "dgelsd"))
_dgelsd = types.ExternalFunction(_DGELSD, types.void(*([types.voidptr] * 14)))

#: Layout of the int32 LAPACK workspace: m, n, nrhs, lda, ldb, rank, lwork, info, then iwork.
_M, _N, _NRHS, _LDA, _LDB, _RANK, _LWORK, _INFO, _IWORK = range(9)

#: Layout of :func:`ilc_tick`'s constant parameters (float64; flags are 0 or 1): Δt (s),
#: the minimum ‖J_xᵀ∇φ‖ (m/rad), the distance from a sphere's centre below which its ∇φ is
#: left to the surface (m), γ (1/s), and the flags force feedforward, σ along J_φ(q_d),
#: oblique (tip) tangent error.
TIME_STEP, MIN_NORM, DEGENERATE, IMPULSE_FEEDBACK, FEEDFORWARD, DESIRED, TIP_ERROR = range(7)
#: Layout of :func:`ilc_tick`'s state (float64): the last tick seen (−1: none; integers are
#: exact), f_φ at it (N·m), F_φ (N·m·s) — the impulse integrator of
#: :class:`~ortho_gym.baselines.orthogonal.OrthogonalTerms` — then ‖J_xᵀ∇φ‖ (m/rad) of the
#: last call, and 1 when its tick was not in the desired-normal cache (the caller's guess
#: for the next tick: every tick of a first trial misses, none after).
LAST_TICK, LAST_FORCE, IMPULSE, NORM, MISSED = range(5)

#: :func:`ilc_tick`'s status: the torque is formed.
DONE = 0
#: ∇φ(x) must come from the surface in Python (a sphere's centre or a non-finite x):
#: nothing was changed.
NEEDS_GRADIENT = 1
#: ‖J_xᵀ∇φ‖ is not above the minimum (state[NORM] holds it): the impulse integrator has
#: advanced, as the decomposition's did before it raised, and nothing was recorded.
NORMAL_UNDEFINED = 2
#: The tick's q_d is not in the desired-normal cache and J_x(q_d) was not given: nothing
#: was changed.
NEEDS_DESIRED = 3


def ilc_parameters(
    time_step: float,
    min_norm: float,
    degenerate: float,
    impulse_feedback: float,
    force_feedforward: bool,
    desired_direction: bool,
    tip_error: bool,
) -> Array:
    """The parameter array of :func:`ilc_tick` (layout :data:`TIME_STEP` …)."""
    return np.array(
        [
            time_step,
            min_norm,
            degenerate,
            impulse_feedback,
            float(force_feedforward),
            float(desired_direction),
            float(tip_error),
        ]
    )


def ilc_state() -> Array:
    """The state array of :func:`ilc_tick` at the start of a trial (no tick seen)."""
    return np.array([-1.0, 0.0, 0.0, 0.0, 0.0])


@njit(**_JIT)
def lstsq_workspace(m: int, n: int) -> tuple:
    """(float64, int32) workspaces of :func:`tip_tangent_error` for a J_x of shape (m, n):
    the float one holds A (m·n, column-major), B (max(m, n)), the singular values
    (min(m, n)), rcond = −1 (machine precision, numba's default) and dgelsd's work array;
    the int one the dimensions and iwork. Sizes from dgelsd's workspace query, as numba's
    ``np.linalg.lstsq`` asks them."""
    maxmn = max(m, n)
    head = m * n + maxmn + min(m, n) + 1
    ints = np.array([m, n, 1, m, maxmn, 0, -1, 0, 0], dtype=np.int32)
    query = np.zeros(head + 1)
    _dgelsd(
        ints[_M:].ctypes, ints[_N:].ctypes, ints[_NRHS:].ctypes, query.ctypes, ints[_LDA:].ctypes,
        query.ctypes, ints[_LDB:].ctypes, query.ctypes, query.ctypes, ints[_RANK:].ctypes,
        query[head:].ctypes, ints[_LWORK:].ctypes, ints[_IWORK:].ctypes, ints[_INFO:].ctypes,
    )  # fmt: skip
    if ints[_INFO] != 0:
        raise ValueError("dgelsd's workspace query failed")
    lwork = int(query[head])
    floats = np.zeros(head + lwork)
    floats[head - 1] = -1.0
    out = np.zeros(_IWORK + max(int(ints[_IWORK]), 1), dtype=np.int32)
    out[:_IWORK] = ints[:_IWORK]
    out[_LWORK] = lwork
    return floats, out


@njit(**_JIT)
def tip_tangent_error(
    jacobian: Array, tip_normal: Array, normal: Array, delta: Array, floats: Array, ints: Array
) -> Array:
    """P Δq of :func:`ortho_gym.kernels.oblique_tangent_error` (P = I − w J_φ/(J_φ w),
    w = J_x⁺ n_d), bit-identical to it: w from the same LAPACK dgelsd call as numba's
    ``np.linalg.lstsq`` (rcond −1, the workspace size of its query), in the workspaces of
    :func:`lstsq_workspace` instead of fresh ones, with the same errors (``LinAlgError`` on
    a non-finite input, ``ValueError`` when the SVD does not converge)."""
    m, n = jacobian.shape
    for i in range(m):
        if not np.isfinite(tip_normal[i]):
            raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")
        for j in range(n):
            if not np.isfinite(jacobian[i, j]):
                raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")
    maxmn = max(m, n)
    b0 = m * n
    s0 = b0 + maxmn
    r0 = s0 + min(m, n)
    for j in range(n):
        for i in range(m):
            floats[j * m + i] = jacobian[i, j]
    for i in range(maxmn):
        floats[b0 + i] = tip_normal[i] if i < m else 0.0
    _dgelsd(
        ints[_M:].ctypes, ints[_N:].ctypes, ints[_NRHS:].ctypes, floats.ctypes, ints[_LDA:].ctypes,
        floats[b0:].ctypes, ints[_LDB:].ctypes, floats[s0:].ctypes, floats[r0:].ctypes,
        ints[_RANK:].ctypes, floats[r0 + 1 :].ctypes, ints[_LWORK:].ctypes, ints[_IWORK:].ctypes,
        ints[_INFO:].ctypes,
    )  # fmt: skip
    if ints[_INFO] > 0:
        raise ValueError("Internal algorithm failed to converge.")
    w = np.empty(n)
    for i in range(n):
        w[i] = floats[b0 + i]
    return oblique_projection(w, normal, delta)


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
    tick: int,
    force: float,
    impulse_d: float,
    force_d: float,
    params: Array,
    state: Array,
    torque_memory: Array,
    force_memory: Array,
    stiffness: Array,
    damping: Array,
    desired_jacobian: Array,
    have_desired: bool,
    desired_postures: Array,
    desired_normals: Array,
    rec_e: Array,
    rec_normal: Array,
    rec_f: Array,
    seen: Array,
    lapack: Array,
    lapack_int: Array,
    torque: Array,
) -> int:
    """v of eq. (49′) (N·m, into ``torque`` (n,)) at tick ``tick``, with the records of the
    tick written; the status (:data:`DONE` when the torque is formed).

    With k = clip(tick, 0, n_ticks − 1), a = J_xᵀ∇φ(x), J_φ = a/‖a‖, f_φ = ‖a‖ f,
    F_φ by the trapezoidal rule over the ticks since ``state[LAST_TICK]`` (restarted at 0
    on tick ≤ 0 or when no tick was seen), ΔF_φ = F_φ − F_φ,d, Δf_φ = f_φ − f_φ,d::

        v = u_k − A Δq − B₁ q̇ + J_φᵀ(q_d) σ_k + J_φᵀ (γ ΔF_φ − f_φ,d)

    (σ along J_φ(q) without the DESIRED flag; −f_φ,d only with FEEDFORWARD). Records at row
    k: the tangent error (P Δq, oblique, with TIP_ERROR, else Q Δq), J_φ, Δf_φ + γ ΔF_φ,
    and ``seen[k]``.

    Inputs: q, q̇, q_d (rad, rad/s), n_d (``tip_normal``), x (m), ``jacobian`` J_x (its first
    three rows are read, any layout), ∇φ(x) in ``grad`` unless ``use_sphere`` (then ∇φ of
    the sphere of ``sphere_rotation``, ``sphere_origin`` at x, as
    :func:`ortho_gym.surfaces.compiled.sphere_grad_hess` computes it), ``force`` f (N),
    ``impulse_d`` F_φ,d (N·m·s), ``force_d`` f_φ,d (N·m), ``params`` (:func:`ilc_parameters`),
    ``lapack``, ``lapack_int`` (:func:`lstsq_workspace` for J_x).

    σ's direction J_φ(q_d) is cached per tick: when row k of ``desired_postures`` is not q_d
    (``np.array_equal``), row k of ``desired_normals`` becomes J_xᵀ(q_d) n_d /
    ‖J_xᵀ(q_d) n_d‖ from ``desired_jacobian`` J_x(q_d) (3, n), valid when ``have_desired``,
    and row k of ``desired_postures`` q_d.

    The other statuses (:data:`NEEDS_DESIRED`, :data:`NEEDS_GRADIENT`,
    :data:`NORMAL_UNDEFINED`) say why the torque was not formed. The caller passes a fresh
    ``torque`` array: returning one from compiled code costs more (boxing).
    """
    n = q.shape[0]
    n_ticks = torque_memory.shape[0]
    k = min(max(tick, 0), n_ticks - 1)
    fill_desired = False
    if params[DESIRED] != 0.0:
        fill_desired = not posture_cached(desired_postures, k, q_d)
        state[MISSED] = 1.0 if fill_desired else 0.0
        if fill_desired and not have_desired:
            return NEEDS_DESIRED
    if use_sphere:
        if not (
            math.isfinite(position[0]) and math.isfinite(position[1]) and math.isfinite(position[2])
        ):
            return NEEDS_GRADIENT
        # sphere_grad_hess's ∇φ, in its order (its ∇²φ is not needed here)
        local = np.dot(sphere_rotation.T, position - sphere_origin)
        rho = math.sqrt(np.dot(local, local))
        if rho < params[DEGENERATE]:
            return NEEDS_GRADIENT
        grad = np.dot(sphere_rotation, local / rho)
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
    last_tick = state[LAST_TICK]
    steps = -1 if tick <= 0 or last_tick < 0 else tick - int(last_tick)
    if steps < 0:
        joint_impulse = 0.0
    elif steps == 0:
        joint_impulse = state[IMPULSE]
    else:
        joint_impulse = (
            state[IMPULSE] + 0.5 * (state[LAST_FORCE] + joint_force) * params[TIME_STEP] * steps
        )
    state[LAST_TICK] = tick
    state[LAST_FORCE] = joint_force
    state[IMPULSE] = joint_impulse
    state[NORM] = norm
    if not norm > params[MIN_NORM]:
        return NORMAL_UNDEFINED
    delta_q = q - q_d
    delta_impulse = joint_impulse - impulse_d
    delta_force = joint_force - force_d

    gamma = params[IMPULSE_FEEDBACK]
    along_measured = gamma * delta_impulse
    if params[FEEDFORWARD] != 0.0:
        along_measured -= force_d
    sigma = force_memory[k]
    if params[DESIRED] != 0.0:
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
    for i in range(n):
        learned = torque_memory[k, i] - stiff[i] - damp[i] + direction[i] * sigma
        torque[i] = learned + normal[i] * along_measured

    if params[TIP_ERROR] != 0.0:
        error = tip_tangent_error(jac, tip_normal, normal, delta_q, lapack, lapack_int)
    else:
        projector = np.empty((n, n))
        for i in range(n):
            for j in range(n):
                projector[i, j] = (1.0 if i == j else 0.0) - normal[i] * normal[j]
        error = np.dot(projector, delta_q)
    for i in range(n):
        rec_e[k, i] = error[i]
        rec_normal[k, i] = normal[i]
    rec_f[k] = delta_force + gamma * delta_impulse
    seen[k] = True
    return DONE

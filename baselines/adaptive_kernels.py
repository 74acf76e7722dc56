"""Compiled per-tick arithmetic (numba) of the adaptive controller (:mod:`.adaptive`).

With Θ of 11 n = 77 entries on the iiwa, one tick of the controller made some sixty numpy
calls on (7, 77) matrices and 77-vectors, each costing more in Python overhead than in
arithmetic (~150 µs a tick against ~40 µs for the hybrid controller's whole tick). The
kernels here do the same arithmetic in plain loops: the torque u, the update Γ⁻¹Yᵀs, the
filters of the composite torque term and its normalised update, the explicit Euler step of
Θ̂ with its projection. They follow :mod:`ortho_gym.kernels`' conventions: every product is
``np.dot`` (the BLAS call numpy's ``@`` makes: bit-identical), every elementwise expression
keeps the numpy code's order, and ``np.sum`` of an array is numpy's pairwise summation
(:func:`pairwise_sum`), so the results are bit-identical to the numpy code they replace.

:func:`adaptive_tick` compiles :func:`~ortho_gym.robot.regressor_kernels.assemble_regressors`
into itself, and numba's on-disk cache checks only this file's time stamp: after editing that
kernel, touch this file (or clear ``__pycache__``) or the cached tick keeps the old code.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ortho_gym.kernels import integrated_tick
from ortho_gym.robot.pinocchio_capi import inertia_terms, torque_regressor
from ortho_gym.robot.regressor_kernels import assemble_regressors, regressor_inputs
from ortho_gym.surfaces.linked import linked_surface_grad_hess
from ortho_gym.type_aliases import Array

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}

#: Rows of the (5, p) parameter-vector table of :func:`adaptive_tick`.
NOMINAL, SCALE, SCALE_SQUARED, GAIN_INVERSE, ADAPTED = range(5)
#: Entries of the constant gains vector of :func:`adaptive_tick`.
DAMPING, FRICTION, FILTER_STEP, FILTER_RATE, TORQUE_RATE, TORQUE_REGULARIZER, RADIUS = range(7)
#: Matrices (n, p) of :func:`adaptive_tick`'s workspace: Y; Y_p and Y_r of two ticks (slot
#: k at 1 + 2k and 2 + 2k: this tick's and the last tick's, alternating); the torque
#: filter's P and R; the filtered regressor W.
REGRESSOR = 0
SLOT_MOMENTUM = 1
SLOT_RATE = 2
MOMENTUM_FILTER = 5
RATE_FILTER = 6
FILTERED_REGRESSOR = 7
WORKSPACE_MATRICES = 8
#: Vectors (n,) of the torque filter's state, :func:`adaptive_tick`'s ``filter_vectors``: τ_f;
#: the torque the plant received at the last tick (N·m: the law's u, which the env replaces
#: by the torque it applied, base + residual after the torque limits, through
#: ``AdaptiveController.observe_applied`` or :func:`observe_applied`); the last contact row
#: ‖a‖J_φ; the last tick's tip-friction torque ξJ_xᵀJ_x q̇ (N·m, only written when ξ ≠ 0).
TORQUE_FILTER, LAST_APPLIED, LAST_CONTACT, LAST_FRICTION = range(4)
FILTER_VECTORS = 4
#: Bits of :func:`adaptive_tick`'s ``flags``.
ALL_ADAPTED, TORQUE_ON, TORQUE_ACTIVE, FILTER_STARTED, ASSEMBLE, SLOT = (1, 2, 4, 8, 16, 32)


@njit(**_JIT)
def _block_sum(values: Array, start: int, count: int) -> float:
    """Σ values[start : start + count], count ≤ 128, in the order of numpy's pairwise sum:
    under 8 values in order, else eight interleaved partial sums combined as
    ((r₀+r₁)+(r₂+r₃))+((r₄+r₅)+(r₆+r₇)), then the remainder in order."""
    if count < 8:
        total = 0.0
        for i in range(count):
            total += values[start + i]
        return total
    r0 = values[start]
    r1 = values[start + 1]
    r2 = values[start + 2]
    r3 = values[start + 3]
    r4 = values[start + 4]
    r5 = values[start + 5]
    r6 = values[start + 6]
    r7 = values[start + 7]
    i = 8
    blocks = count - count % 8
    while i < blocks:
        k = start + i
        r0 += values[k]
        r1 += values[k + 1]
        r2 += values[k + 2]
        r3 += values[k + 3]
        r4 += values[k + 4]
        r5 += values[k + 5]
        r6 += values[k + 6]
        r7 += values[k + 7]
        i += 8
    total = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
    while i < count:
        total += values[start + i]
        i += 1
    return total


@njit(**_JIT)
def pairwise_sum(values: Array, start: int, count: int) -> float:
    """Σ values[start : start + count] in the order of numpy's pairwise summation.

    ``np.sum`` of a contiguous float64 array (also of an (m, k) one, which numpy reduces as
    one run of m·k values): runs up to 128 values as :func:`_block_sum`, longer runs split
    in two halves (the first a multiple of 8) whose sums are added. Bit-identical to numpy's
    ``pairwise_sum`` (its reduction starts from 0.0, which adds nothing). numpy's recursion
    is walked with an explicit stack here: numba's on-disk cache does not relocate a
    recursive call (a cached recursive kernel crashed when loaded, measured).
    """
    if count <= 128:
        return _block_sum(values, start, count)
    depth = 64  # a run of 2⁶⁴ values is far beyond any regressor
    starts = np.empty(depth, np.int64)
    counts = np.empty(depth, np.int64)
    phases = np.empty(depth, np.int64)  # 0: left half next, 1: right half next, 2: add
    sums = np.empty(depth)
    top = 0
    starts[0] = start
    counts[0] = count
    phases[0] = 0
    done = 0  # sums on the value stack
    while top >= 0:
        first = starts[top]
        size = counts[top]
        if size <= 128:
            sums[done] = _block_sum(values, first, size)
            done += 1
            top -= 1
            continue
        half = size // 2
        half -= half % 8
        phase = phases[top]
        phases[top] = phase + 1
        if phase == 2:
            sums[done - 2] = sums[done - 2] + sums[done - 1]
            done -= 1
            top -= 1
            continue
        top += 1
        starts[top] = first if phase == 0 else first + half
        counts[top] = half if phase == 0 else size - half
        phases[top] = 0
    return sums[0]


@njit(**_JIT)
def apply_update(
    theta: Array,
    pending: Array,
    step: float,
    nominal: Array,
    scale: Array,
    adapted: Array,
    all_adapted: bool,
    radius: float,
    out: Array,
) -> bool:
    """``out`` = Π(Θ̂ − ``step``·``pending``), the explicit Euler step of the update law with
    ``step`` = kΔt (s) and its projection; whether the projection was active.

    Π: with d = Θ − Θ₀ and r = √Σ_j (d_j/θ_c(j))² over the adapted entries (dimensionless),
    Θ₀ + d·R/r when r > R = ``radius`` (none when R is not finite). ``adapted`` holds 1.0
    for the adapted entries, 0.0 for the others (``all_adapted``: every entry is).
    """
    p = theta.shape[0]
    for j in range(p):
        out[j] = theta[j] - step * pending[j]
    if not math.isfinite(radius):
        return False
    delta = np.empty(p)
    squares = np.empty(p)
    count = 0
    for j in range(p):
        delta[j] = out[j] - nominal[j]
        if all_adapted or adapted[j] != 0.0:
            scaled = delta[j] / scale[j]
            squares[count] = scaled * scaled  # numpy's x**2 of an array is x·x
            count += 1
    distance = math.sqrt(pairwise_sum(squares, 0, count))
    if distance > radius:
        factor = radius / distance
        for j in range(p):
            out[j] = nominal[j] + delta[j] * factor
        return True
    return False


@njit(**_JIT)
def adaptive_tick(
    work: Array,
    flags: int,
    gravity_part: Array,
    free_part: Array,
    momentum_part: Array,
    rate_part: Array,
    rate_plus: Array,
    rate_minus: Array,
    eps: float,
    theta: Array,
    theta_next: Array,
    update_step: float,
    pending: Array,
    parameters: Array,
    gains: Array,
    mass: Array,
    jacobian: Array,
    dq: Array,
    normal: Array,
    dq_r: Array,
    residual: Array,
    residual_tangent: Array,
    force_term: float,
    normal_norm: float,
    force: float,
    warmup: float,
    filter_vectors: Array,
) -> tuple:
    """One tick of :class:`~ortho_gym.baselines.adaptive.AdaptiveController` after the
    decomposition and Pinocchio's regressor calls (see its module docstring for the math).

    0. With ``flags`` & ASSEMBLE: Y, and with TORQUE_ON this tick's Y_p, Y_r (into slot
       ``flags`` & SLOT of ``work``), are assembled from Pinocchio's blocks by
       :func:`~ortho_gym.robot.regressor_kernels.assemble_regressors` (``eps`` ε and the six
       blocks of ``RobotModel._tick_regressor_blocks``); otherwise ``work`` holds them
       already and the blocks are not read.
    1. When ``update_step`` kΔt > 0: Θ̂ ← :func:`apply_update` of the ``pending`` update
       (parameter units per s) of the last tick, into ``theta_next``; otherwise Θ̂ =
       ``theta``.
    2. u = YΘ̂ − J_φ ``force_term`` − λH₀s (+ ξJ_xᵀ(J_x q̇_r) when ξ ≠ 0) (N·m), with
       ``force_term`` = f_φ,d − γΔF_φ (N·m) and H₀ = ``mass``.
    3. ``pending`` ← w Γ⁻¹ ⊙ Yᵀs (w = ``warmup``), plus, with TORQUE_ACTIVE (from
       t = T_w), the composite term r_τθ_c²Wᵀe/(c_τ + ‖W diag θ_c‖²_F), e = WΘ̂ − τ_f.
       With TORQUE_ON the filters of :class:`~ortho_gym.baselines.adaptive._TorqueFilter`
       advance (a = ``gains[FILTER_STEP]``) from the last tick's Y_p, Y_r (the other slot)
       and ``filter_vectors`` (τ_f; the torque τ_a the plant received at the last tick, the
       last contact row ‖a‖J_φ and tip-friction torque ξJ_xᵀJ_x q̇: the filtered torque is
       τ_a − ξJ_xᵀJ_x q̇ + f‖a‖J_φ), which are then set to this tick's (τ_a to u: the env
       replaces it with the torque it applied, :func:`observe_applied`); on the first tick
       (no FILTER_STARTED) they only start (P = Y_p) and the term is 0.

    ``parameters`` (5, p): Θ₀, θ_c, θ_c², Γ⁻¹ at the full rate, the adapted mask (1.0/0.0;
    ALL_ADAPTED: every entry is). ``gains``: λ, ξ, a = min(1, λ_fΔt), λ_f, r_τ, c_τ, R.
    Returns (u, projected, finite, ‖e‖ (NaN when not computed), s·s, s₀·s₀): ``projected``
    whether the step's projection was active, ``finite`` whether every entry of the new
    ``pending`` is finite.
    """
    n = dq.shape[0]
    p = theta.shape[0]
    all_adapted = (flags & ALL_ADAPTED) != 0
    torque_on = (flags & TORQUE_ON) != 0
    torque_active = (flags & TORQUE_ACTIVE) != 0
    filter_started = (flags & FILTER_STARTED) != 0
    slot = 1 if (flags & SLOT) != 0 else 0
    y = work[REGRESSOR]
    momentum = work[SLOT_MOMENTUM + 2 * slot]
    rate = work[SLOT_RATE + 2 * slot]
    if (flags & ASSEMBLE) != 0:
        assemble_regressors(
            y,
            momentum,
            rate,
            gravity_part,
            free_part,
            momentum_part,
            rate_part,
            rate_plus,
            rate_minus,
            dq,
            dq_r,
            eps,
            torque_on,
        )
    nominal = parameters[NOMINAL]
    scale = parameters[SCALE]
    adapted = parameters[ADAPTED]
    projected = False
    updated = theta
    if update_step > 0.0:
        radius = gains[RADIUS]
        projected = apply_update(
            theta, pending, update_step, nominal, scale, adapted, all_adapted, radius, theta_next
        )
        updated = theta_next
    friction = gains[FRICTION]
    u = np.dot(y, updated) - normal * force_term - gains[DAMPING] * np.dot(mass, residual)
    if friction != 0.0:
        u = u + friction * np.dot(jacobian.T, np.dot(jacobian, dq_r))
    gradient = np.dot(y.T, residual)
    gain_inverse = parameters[GAIN_INVERSE]
    for j in range(p):
        pending[j] = (warmup * gain_inverse[j]) * gradient[j]
    error_norm = math.nan
    if torque_on:
        flt = work[MOMENTUM_FILTER]
        rate_flt = work[RATE_FILTER]
        torque_flt = filter_vectors[TORQUE_FILTER]
        last_applied = filter_vectors[LAST_APPLIED]
        last_contact = filter_vectors[LAST_CONTACT]
        if filter_started:
            last_momentum = work[SLOT_MOMENTUM + 2 * (1 - slot)]
            last_rate = work[SLOT_RATE + 2 * (1 - slot)]
            w = work[FILTERED_REGRESSOR]
            a = gains[FILTER_STEP]
            rate_constant = gains[FILTER_RATE]
            for i in range(n):
                for j in range(p):
                    flt[i, j] += a * (last_momentum[i, j] - flt[i, j])
                    rate_flt[i, j] += a * (last_rate[i, j] - rate_flt[i, j])
                    w[i, j] = rate_constant * (momentum[i, j] - flt[i, j]) + rate_flt[i, j]
            if friction != 0.0:  # τ = applied − ξJ_xᵀJ_x q̇ + f J_φ
                last_friction = filter_vectors[LAST_FRICTION]
                for i in range(n):
                    applied = last_applied[i] - last_friction[i]
                    torque_flt[i] += a * (applied + force * last_contact[i] - torque_flt[i])
            else:
                for i in range(n):
                    torque_flt[i] += a * (last_applied[i] + force * last_contact[i] - torque_flt[i])
            error = np.dot(w, updated) - torque_flt
            error_norm = math.sqrt(np.dot(error, error))
            if torque_active:
                squares = np.empty(n * p)
                for i in range(n):
                    for j in range(p):
                        scaled = w[i, j] * scale[j]
                        squares[i * p + j] = scaled * scaled  # numpy's x**2 of an array
                total = pairwise_sum(squares, 0, n * p)  # np.sum of the (n, p) squares
                weight = gains[TORQUE_RATE] / (gains[TORQUE_REGULARIZER] + total)
                scale_squared = parameters[SCALE_SQUARED]
                direction = np.dot(w.T, error)
                for j in range(p):
                    term = weight * scale_squared[j] * direction[j]
                    if not (all_adapted or adapted[j] != 0.0):
                        term = 0.0
                    pending[j] = pending[j] + term
        else:
            for i in range(n):
                for j in range(p):
                    flt[i, j] = momentum[i, j]
            if torque_active:
                for j in range(p):
                    pending[j] = pending[j] + 0.0  # the term is 0 until the filter has started
        if friction != 0.0:
            friction_torque = friction * np.dot(jacobian.T, np.dot(jacobian, dq))
            filter_vectors[LAST_FRICTION, :] = friction_torque
        for i in range(n):
            last_applied[i] = u[i]  # until the env tells the torque it applied
            last_contact[i] = normal_norm * normal[i]
    finite = True
    for j in range(p):
        if not math.isfinite(pending[j]):
            finite = False
    return (
        u,
        projected,
        finite,
        error_norm,
        np.dot(residual, residual),
        np.dot(residual_tangent, residual_tangent),
    )


@njit(**_JIT)
def observe_applied(filter_vectors: Array, applied: Array) -> None:
    """The torque τ_a (N·m, (n,)) the plant received at the tick just run (the law's u plus
    the residual, after the torque limits) into ``filter_vectors``, for the composite term's
    filtered torque at the next tick (a compiled tick loop's
    ``AdaptiveController.observe_applied``)."""
    last_applied = filter_vectors[LAST_APPLIED]
    for i in range(applied.shape[0]):
        last_applied[i] = applied[i]


#: Layout of :func:`adaptive_law`'s parameters: α (1/s), β, γ (1/s), Δt (s), the warm-up
#: time T_w (s), the sphere's degenerate distance (m), the minimum ‖J_xᵀ∇φ‖ (m/rad), the
#: step of the momentum-rate regressor's central difference (rad), the controller's flags.
(LAW_ALPHA, LAW_BETA, LAW_GAMMA, LAW_TIME_STEP, LAW_WARMUP_TIME, LAW_DEGENERATE,
 LAW_MIN_NORM, LAW_RATE_STEP, LAW_FLAGS) = range(9)  # fmt: skip
#: Layout of its state: the impulse integrator (last tick seen, −1: none; f_φ at it, N·m;
#: F_φ, N·m·s; as in :data:`ortho_gym.kernels.LAW_LAST_TICK`), then what
#: :meth:`AdaptiveController.compute` keeps between ticks: the tick of the pending update,
#: whether one is pending (1.0/0.0), which row of the Θ̂ table is Θ̂ (0: the copy of Θ̂
#: made for the call, 1 and 2: the controller's two buffers), the projections counted, the
#: torque filter's started and slot flags (1.0/0.0) and last ‖e‖; then the last tick
#: computed's w, s·s, s₀·s₀ and ΔF_φ (its diagnostics).
(STATE_LAST_TICK, STATE_LAST_FORCE, STATE_IMPULSE, STATE_PENDING_TICK, STATE_PENDING,
 STATE_THETA, STATE_PROJECTIONS, STATE_STARTED, STATE_SLOT, STATE_TORQUE_ERROR,
 STATE_WARMUP, STATE_S_S, STATE_S0_S0, STATE_DELTA_IMPULSE) = range(14)  # fmt: skip
STATE_SIZE = 14
#: :func:`adaptive_law`'s statuses: the torque is formed; or not, and the Python law must
#: run the tick (the sphere's centre, or J_φ undefined, where it raises).
ADAPTIVE_DONE, ADAPTIVE_LEFT = 0, 1


@njit(**_JIT)
def adaptive_law(
    model: int, data: int, free_model: int, free_data: int, frame: int, words: Array,
    scratch: Array, q: Array, dq: Array, q_d: Array, dq_d: Array, ddq_d: Array,
    impulse_d: float, force_d: float, force: float, tick: int, surface: Array, grad: Array,
    hess: Array, params: Array, state: Array, terms: Array, mass: Array, rows: Array,
    inputs: Array, blocks: Array, zeros: Array, work: Array, parameters: Array, gains: Array,
    thetas: Array, pending: Array, filter_vectors: Array, last_q: Array, torque: Array,
) -> int:  # fmt: skip
    """:meth:`AdaptiveController.compute <ortho_gym.baselines.adaptive.AdaptiveController
    .compute>` at the env tick ``tick`` in one call, on a tip surface described for
    :func:`~ortho_gym.surfaces.compiled.surface_grad_hess` (``surface``: a sphere, a cylinder,
    a panel) or one of constant ∇φ, ∇²φ (``surface`` empty: a plane): u (N·m) into
    ``torque``, the status (:data:`ADAPTIVE_DONE`, or :data:`ADAPTIVE_LEFT` with nothing but
    the impulse integrator changed, as the Python law before it raises).

    The Python law's steps in its order, each bit-identical to it: x, J_x, J̇_x and H₀ of
    the nominal model (:func:`~ortho_gym.robot.pinocchio_capi.inertia_terms` on ``model``,
    ``data``; J_x into rows 0–2 of ``terms`` (6, n), J̇_x into rows 3–5), ∇φ, ∇²φ, the
    decomposition with the trapezoidal F_φ (:func:`~ortho_gym.kernels.integrated_tick`, rows
    into ``rows``), the inputs of the
    regressors (:func:`~ortho_gym.robot.regressor_kernels.regressor_inputs`, into
    ``inputs``), Pinocchio's six regressor blocks (two without the composite term; the
    model without gravity is ``free_model``, ``free_data``; into ``blocks`` (6, n, 10 n)),
    then :func:`adaptive_tick` with the flags, the warm-up w and the pending update's
    ticks as ``compute`` forms them. ``thetas`` (3, p): rows 1 and 2 the controller's Θ̂
    buffers, row 0 a copy of Θ̂ when it is neither; ``params``, ``state`` as laid out above.
    A tick computed leaves its decomposition in ``rows`` and its q in ``last_q`` (for the
    diagnostics; a tick left does not).
    """
    n = q.shape[0]
    position = np.empty(3)  # (not a row of terms: n may be below 3)
    jacobian = terms[:3]
    jacobian_dot = terms[3:6]
    inertia_terms(model, data, frame, q, dq, words, scratch, position, jacobian, jacobian_dot, mass)
    if surface.shape[0] > 0:
        found, grad, hess = linked_surface_grad_hess(surface, position, params[LAW_DEGENERATE])
        if not found:
            return ADAPTIVE_LEFT
    dt = params[LAW_TIME_STEP]
    out = np.empty(rows.shape)  # (into rows when the tick is computed)
    norm, _, joint_impulse = integrated_tick(
        grad, hess, jacobian, jacobian_dot, q, dq, q_d, dq_d, ddq_d, impulse_d, force_d,
        params[LAW_ALPHA], params[LAW_BETA], force, tick, dt, state, out,
    )  # fmt: skip
    if not norm > params[LAW_MIN_NORM]:
        return ADAPTIVE_LEFT
    delta_impulse = joint_impulse - impulse_d
    normal, dq_r, ddq_r, s, s0 = out[0], out[4], out[5], out[6], out[7]
    flags = int(params[LAW_FLAGS])
    torque_on = (flags & TORQUE_ON) != 0
    # RobotModel._tick_regressor_blocks
    eps = regressor_inputs(q, dq, dq_r, params[LAW_RATE_STEP], inputs)
    torque_regressor(model, data, q, inputs[0], ddq_r, words, scratch, blocks[0])
    torque_regressor(free_model, free_data, q, inputs[1], zeros, words, scratch, blocks[1])
    plus, minus = 3, 3
    if torque_on:
        torque_regressor(free_model, free_data, q, zeros, dq, words, scratch, blocks[2])
        torque_regressor(model, data, q, dq, zeros, words, scratch, blocks[3])
        if eps > 0.0:
            torque_regressor(free_model, free_data, inputs[2], zeros, dq, words, scratch, blocks[4])
            torque_regressor(free_model, free_data, inputs[3], zeros, dq, words, scratch, blocks[5])
            plus, minus = 4, 5
    # compute's bookkeeping around adaptive_tick
    ticks = 0
    if state[STATE_PENDING] != 0.0:
        pending_tick = int(state[STATE_PENDING_TICK])
        if tick > pending_tick:
            ticks = tick - pending_tick
        elif tick < pending_tick:  # a new episode without reset()
            ticks = 1
    if state[STATE_SLOT] != 0.0:
        flags |= SLOT
    flags |= ASSEMBLE
    warmup_time = params[LAW_WARMUP_TIME]
    warmup = 1.0 if warmup_time <= 0 else min(1.0, (tick + 1) * dt / warmup_time)
    if torque_on and (tick + 1) * dt >= warmup_time:
        flags |= TORQUE_ACTIVE
    started = state[STATE_STARTED] != 0.0
    if started:
        flags |= FILTER_STARTED
    current = int(state[STATE_THETA])
    following = 2 if current == 1 else 1
    target = following if ticks > 0 else current
    u, projected, finite, error_norm, s_s, s0_s0 = adaptive_tick(
        work, flags, blocks[0], blocks[1], blocks[2], blocks[3], blocks[plus], blocks[minus],
        eps, thetas[current], thetas[target], ticks * dt, pending, parameters, gains, mass,
        jacobian, dq, normal, dq_r, s, s0, force_d - params[LAW_GAMMA] * delta_impulse, norm,
        force, warmup, filter_vectors,
    )  # fmt: skip
    if ticks > 0:
        state[STATE_THETA] = following
        if projected:
            state[STATE_PROJECTIONS] += 1.0
    if torque_on:
        state[STATE_STARTED] = 1.0
        state[STATE_SLOT] = 0.0 if state[STATE_SLOT] != 0.0 else 1.0
        if started:
            state[STATE_TORQUE_ERROR] = error_norm
    state[STATE_PENDING] = 1.0 if finite else 0.0
    state[STATE_PENDING_TICK] = tick
    state[STATE_WARMUP] = warmup
    state[STATE_S_S] = s_s
    state[STATE_S0_S0] = s0_s0
    state[STATE_DELTA_IMPULSE] = delta_impulse
    for i in range(n):
        torque[i] = u[i]
        last_q[i] = q[i]
    rows[:, :] = out
    return ADAPTIVE_DONE

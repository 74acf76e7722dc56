"""A policy step's physics ticks in one compiled call, for torques known before the step.

With the ``none`` controller the torque of every tick of a policy step is the residual
a ⊙ τ_scale, and the tick loop of :meth:`ContactEnv.step` is all bookkeeping around the
simulator: send the torque, step, read q, q̇ and the contact force, integrate the sensor,
x(q), the errors, sums and failure checks. :func:`planned_ticks` runs that loop in compiled
code over PyBullet's C API (:mod:`ortho_gym.sim.bullet_capi`), with x(q) from
:func:`~ortho_gym.robot.chain_kernels.chain_tip_position` (Pinocchio's arithmetic) and the
bookkeeping of :func:`~ortho_gym.envs.tick_account.account_tick`, so a step makes one call
instead of ~20 Python ticks. Every operation is the Python loop's, in its order: the episode
is bit-identical to it (tested against the Python loop on every kind of ending).

With a controller, :func:`driven_tick` is one tick after the controller's ``compute`` in
Python; three controllers' laws are compiled in too (``tick_arrays`` of the controller, on
the package's plane, sphere, cylinder and panel, ∇φ and ∇²φ from
:func:`~ortho_gym.surfaces.compiled.surface_grad_hess`): :func:`learning_ticks` runs the
iterative learning controller's law (:func:`~ortho_gym.baselines.ilc_kernels.ilc_tick` on
this module's x(q), J_x(q), which are Pinocchio's bit for bit) and a whole policy step in one
call; :func:`hybrid_ticks` and
:func:`adaptive_ticks` run the hybrid and the adaptive controllers' laws
(:func:`~ortho_gym.kernels.hybrid_law`,
:func:`~ortho_gym.baselines.adaptive_kernels.adaptive_law`) the same way, the model's terms
and regressors from Pinocchio's C++ functions called from the kernel
(:mod:`~ortho_gym.robot.pinocchio_capi`); when those cannot be reached, the hybrid law runs
one tick a call (:func:`law_driven_tick`) after H, C, g, J_x, J̇_x from Pinocchio in Python,
and the adaptive controller's ``compute`` runs in Python. A tick such a law cannot run
(:data:`LEFT`) is computed again by the Python loop, which is idempotent for it.

The status codes (:data:`RAN` … :data:`LEFT`) tell what stopped it; the last tick run is
the one concerned.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ortho_gym.baselines.adaptive_kernels import ADAPTIVE_DONE, adaptive_law, observe_applied
from ortho_gym.baselines.ilc_kernels import (
    DEGENERATE,
    DESIRED,
    DONE,
    MISSED,
    NEEDS_DESIRED,
    ilc_tick,
)
from ortho_gym.kernels import LAW_DONE, hybrid_law
from ortho_gym.robot.chain_kernels import (
    chain_tip_jacobian,
    chain_tip_position,
    chain_tip_position_jacobian,
)
from ortho_gym.robot.pinocchio_capi import tick_terms
from ortho_gym.sim.bullet_capi import (
    read_contact_points,
    read_joint_states,
    send_torques,
    send_torques_and_step,
    step_simulation,
)
from ortho_gym.sim.proxy import place_proxy
from ortho_gym.surfaces.linked import linked_surface_grad_hess
from ortho_gym.type_aliases import Array

from .tick_account import account_tick

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}

#: Every tick ran, accounted, and none failed.
RAN = 0
#: The last tick failed the checks (the code is returned; its bookkeeping is done).
FAILED = 1
#: The joint state after the last tick is not finite: the episode ends, ``"unstable"`` (the
#: tick is not accounted, as in the Python loop).
UNSTABLE = 2
#: The last tick has several contact points (or more than the buffer holds): its sensing and
#: bookkeeping are left to the Python loop (the world reads the points again).
CONTACT = 3
#: The physics server did not answer a command.
SERVER_ERROR = 4
#: ‖τ‖² is not finite (NaN or ±inf in the torque): nothing was sent, the episode ends
#: ``"unstable"`` (the Python loop's check before a tick).
TORQUE_NOT_FINITE = 5
#: The controller's law of the next tick cannot run compiled (it raised, or needs Python: a
#: degenerate normal, ∇φ from the surface): nothing of that tick ran; the Python loop
#: computes it again (the law is idempotent for a tick it has seen) and goes on.
LEFT = 6

#: Layout of the sensing state: F = ∫f dt (N·s), the measured force f_m (N), the true force f
#: (N), the contact flag (0/1), then the last tick's ‖e_t‖ and e·n (m).
IMPULSE, MEASURED, TRUE_FORCE, IN_CONTACT, TANGENTIAL, OFFSET = range(6)


@njit(**_JIT)
def driven_tick(
    handle: int, robot: int, dofs: Array, joints: Array, scratch: Array, contact_body: int,
    tool: int, contact_info: Array, contact_rows: Array, torque_limit: Array, proxy: Array,
    torque: Array, tick: int, last_row: int,
    desired: Array, normals: Array, desired_force: Array,
    sense: Array, bias: float, time_step: float, contact_threshold: float,
    rotations: Array, translations: Array, axes: Array, tip: Array,
    sums: Array, settle_ticks: int, cost: Array, weights: Array,
    failure_state: Array, limits: Array, lower: Array, upper: Array,
    q: Array, dq: Array, applied: Array,
) -> tuple:  # fmt: skip
    """One physics tick of the env with the joint torque ``torque`` (N·m): (status, failure
    code). The Python loop's tick: ‖τ‖² finite (else :data:`TORQUE_NOT_FINITE`, nothing
    sent), the torque clipped and sent, a step, q and q̇ read into ``q`` and ``dq``, the
    contact force, the sensor, x(q), the bookkeeping.

    World: the fields of :class:`~ortho_gym.sim.world.TickDriver` (``torque_limit`` empty:
    none; the clipped torque is written to ``applied``; ``proxy`` empty: no tangent-plane
    proxy, else its surface's description, and the proxy is placed between the torques and
    the step, :func:`~ortho_gym.sim.proxy.place_proxy`). Reference: ``desired`` (T, 3) m,
    ``normals`` (T, 3), ``desired_force`` (T,) N, row min(tick, last_row) for the env tick
    ``tick`` this tick reaches. Sensor: ``sense`` (see :data:`IMPULSE`) is updated as the
    env's ``_sense`` does, f_m = f + ``bias`` and F += ½(f_m,prev + f_m) Δt, in contact when
    f > threshold. x(q): the chain of :meth:`RobotModel.kinematic_chain`. Bookkeeping: the
    arrays of :func:`~ortho_gym.envs.tick_account.account_tick`.
    """
    torque_sq = np.dot(torque, torque)  # the BLAS call of numpy's τ @ τ
    if not np.isfinite(torque_sq):
        return TORQUE_NOT_FINITE, 0
    for i in range(applied.shape[0]):
        value = torque[i]
        if torque_limit.shape[0] > 0:  # np.clip(τ, −limit, limit)
            value = min(max(value, -torque_limit[i]), torque_limit[i])
        applied[i] = value
    if proxy.shape[0] == 0:
        if not send_torques_and_step(handle, robot, dofs, applied):
            return SERVER_ERROR, 0
    elif not (  # World.step_owned's order: the torques, the proxy's pose, the step
        send_torques(handle, robot, dofs, applied)
        and place_proxy(handle, robot, tool, contact_body, proxy, scratch)
        and step_simulation(handle)
    ):
        return SERVER_ERROR, 0
    finite = read_joint_states(handle, robot, joints, scratch, q, dq)
    if finite < 0:
        return SERVER_ERROR, 0
    if finite == 0:
        return UNSTABLE, 0
    points = read_contact_points(handle, robot, contact_body, tool, -1, contact_info, contact_rows)
    if points < 0:
        return SERVER_ERROR, 0
    if points > 1 or points > contact_rows.shape[0]:
        return CONTACT, 0
    force = contact_rows[0, 13] if points == 1 else 0.0
    measured = force + bias
    sense[IMPULSE] += 0.5 * (sense[MEASURED] + measured) * time_step
    sense[MEASURED] = measured
    sense[TRUE_FORCE] = force
    in_contact = force > contact_threshold
    sense[IN_CONTACT] = 1.0 if in_contact else 0.0
    k = min(tick, last_row)
    code, tangential, offset = account_tick(
        chain_tip_position(rotations, translations, axes, tip, q), desired[k], normals[k],
        desired_force[k], force, in_contact, torque_sq, q, dq, sums, settle_ticks, cost,
        weights, failure_state, limits, lower, upper,
    )  # fmt: skip
    sense[TANGENTIAL] = tangential
    sense[OFFSET] = offset
    return (FAILED if code else RAN), code


@njit(**_JIT)
def planned_ticks(
    handle: int, robot: int, dofs: Array, joints: Array, scratch: Array, contact_body: int,
    tool: int, contact_info: Array, contact_rows: Array, torque_limit: Array, proxy: Array,
    torques: Array, tick: int, last_row: int,
    desired: Array, normals: Array, desired_force: Array,
    sense: Array, bias: float, time_step: float, contact_threshold: float,
    rotations: Array, translations: Array, axes: Array, tip: Array,
    sums: Array, settle_ticks: int, cost: Array, weights: Array,
    failure_state: Array, limits: Array, lower: Array, upper: Array,
    q_log: Array, dq_log: Array, applied: Array,
) -> tuple:  # fmt: skip
    """:func:`driven_tick` for up to ``len(torques)`` ticks, tick j with ``torques[j]``
    (``tick`` is the env tick before the first; q and q̇ of tick j into ``q_log[j]`` and
    ``dq_log[j]``): (ticks run, status, failure code), stopping at the first tick whose
    status is not :data:`RAN` (a torque that is not finite is not run)."""
    for j in range(torques.shape[0]):
        status, code = driven_tick(
            handle, robot, dofs, joints, scratch, contact_body, tool, contact_info,
            contact_rows, torque_limit, proxy, torques[j], tick + j + 1, last_row, desired, normals,
            desired_force, sense, bias, time_step, contact_threshold, rotations,
            translations, axes, tip, sums, settle_ticks, cost, weights, failure_state, limits,
            lower, upper, q_log[j], dq_log[j], applied,
        )  # fmt: skip
        if status != RAN:
            return (j if status == TORQUE_NOT_FINITE else j + 1), status, code
    return torques.shape[0], RAN, 0


@njit(**_JIT)
def _learning_law(
    q: Array, dq: Array, q_d: Array, tip_normal: Array, x: Array, jacobian: Array, tick: int,
    force: float, impulse_d: float, force_d: float, desired_jacobian: Array,
    have_desired: bool, arrays: tuple, law: Array,
) -> int:  # fmt: skip
    """:func:`~ortho_gym.baselines.ilc_kernels.ilc_tick` on a sphere or with a constant
    ∇φ (a plane), its other arrays in ``arrays`` (use_sphere, R, p, ∇φ, then from the
    parameters on, in its order)."""
    (use_sphere, rotation, origin, gradient, params, state, torque_memory, force_memory,
     stiffness, damping, postures, normals, rec_e, rec_normal, rec_f, seen, lapack,
     lapack_int) = arrays  # fmt: skip
    return ilc_tick(
        q, dq, q_d, tip_normal, x, jacobian, gradient, rotation, origin, use_sphere, tick, force,
        impulse_d, force_d, params, state, torque_memory, force_memory, stiffness, damping,
        desired_jacobian, have_desired, postures, normals, rec_e, rec_normal, rec_f, seen,
        lapack, lapack_int, law,
    )  # fmt: skip


@njit(**_JIT)
def learning_ticks(
    handle: int, robot: int, dofs: Array, joints: Array, scratch: Array, contact_body: int,
    tool: int, contact_info: Array, contact_rows: Array, torque_limit: Array, proxy: Array,
    residual: Array, tick: int, last_row: int,
    desired: Array, normals: Array, desired_force: Array,
    sense: Array, bias: float, time_step: float, contact_threshold: float,
    rotations: Array, translations: Array, axes: Array, tip: Array,
    sums: Array, settle_ticks: int, cost: Array, weights: Array,
    failure_state: Array, limits: Array, lower: Array, upper: Array,
    q_log: Array, dq_log: Array, applied: Array,
    q0: Array, dq0: Array, torque_log: Array, reference_q: Array,
    joint_impulse_d: Array, joint_force_d: Array,
    law_rotations: Array, law_translations: Array, law_axes: Array, law_tip: Array,
    use_sphere: bool, sphere_rotation: Array, sphere_origin: Array, gradient: Array,
    surface: Array, params: Array, state: Array,
    torque_memory: Array, force_memory: Array, stiffness: Array, damping: Array,
    desired_postures: Array, desired_normals: Array, rec_e: Array, rec_normal: Array,
    rec_f: Array, seen: Array, lapack: Array, lapack_int: Array,
) -> tuple:  # fmt: skip
    """Up to ``len(torque_log)`` ticks of the iterative learning controller (on a sphere, a
    plane's constant ∇φ ``gradient``, or the cylinder or panel ``surface`` describes, whose
    ∇φ(x) each tick is :func:`~ortho_gym.surfaces.compiled.surface_grad_hess`'s) with the
    residual ``residual`` (N·m): (ticks run, status, failure code), as :func:`planned_ticks`.

    Each tick is :meth:`LearningController.compute` at the env tick ``tick + j`` (its
    :func:`~ortho_gym.baselines.ilc_kernels.ilc_tick` on x(q), J_x(q) of the controller's
    chain ``law_*``, bit-identical to Pinocchio's, and J_x(q_d) when the tick's q_d is not
    in the desired-normal cache), with q, q̇ the state of the tick before (``q0``, ``dq0``
    first), f_m = ``sense[MEASURED]`` and the reference row min(tick + j, last_row); then
    τ = v + residual (into ``torque_log[j]``) and :func:`driven_tick`. A tick whose law
    does not give :data:`~ortho_gym.baselines.ilc_kernels.DONE` stops the loop with
    :data:`LEFT`, before anything of it is sent.
    """
    n = q0.shape[0]
    q, dq = q0.copy(), dq0.copy()  # (read-only inputs: the type of the rows below)
    law = np.empty(n)
    no_jacobian = np.zeros((3, n))
    gradient = gradient.copy()  # ∇φ(x) of each tick on a described surface
    arrays = (
        use_sphere, sphere_rotation, sphere_origin, gradient, params, state,
        torque_memory, force_memory, stiffness, damping, desired_postures,
        desired_normals, rec_e, rec_normal, rec_f, seen, lapack, lapack_int,
    )  # fmt: skip
    for j in range(torque_log.shape[0]):
        now = tick + j
        k = min(max(now, 0), last_row)
        q_d = reference_q[k]
        desired_jacobian, have_desired = no_jacobian, False
        if params[DESIRED] != 0.0 and state[MISSED] != 0.0:  # as compute guesses
            desired_jacobian = chain_tip_jacobian(
                law_rotations, law_translations, law_axes, law_tip, q_d
            )
            have_desired = True
        x, jacobian = chain_tip_position_jacobian(
            law_rotations, law_translations, law_axes, law_tip, q
        )
        if surface.shape[0] > 0:  # compute's ∇φ of grad_hess(surface, x)
            found, grad, _ = linked_surface_grad_hess(surface, x, params[DEGENERATE])
            if not found:
                return j, LEFT, 0
            gradient[:] = grad
        status = -1
        for _ in range(2):
            try:  # (a call of at most 30 arguments: Python 3.11 builds a longer one's tuple)
                status = _learning_law(
                    q, dq, q_d, normals[k], x, jacobian, now, sense[MEASURED],
                    joint_impulse_d[k], joint_force_d[k], desired_jacobian, have_desired,
                    arrays, law,
                )  # fmt: skip
            except Exception:  # compute raises it again in Python
                status = -1
            if status != NEEDS_DESIRED or have_desired:
                break
            desired_jacobian = chain_tip_jacobian(
                law_rotations, law_translations, law_axes, law_tip, q_d
            )
            have_desired = True
        if status != DONE:
            return j, LEFT, 0
        torque = torque_log[j]
        for i in range(n):
            torque[i] = law[i] + residual[i]
        status, code = driven_tick(
            handle, robot, dofs, joints, scratch, contact_body, tool, contact_info,
            contact_rows, torque_limit, proxy, torque, now + 1, last_row, desired, normals,
            desired_force, sense, bias, time_step, contact_threshold, rotations,
            translations, axes, tip, sums, settle_ticks, cost, weights, failure_state, limits,
            lower, upper, q_log[j], dq_log[j], applied,
        )  # fmt: skip
        if status != RAN:
            return (j if status == TORQUE_NOT_FINITE else j + 1), status, code
        q, dq = q_log[j], dq_log[j]
    return torque_log.shape[0], RAN, 0


@njit(**_JIT)
def law_driven_tick(
    handle: int, robot: int, dofs: Array, joints: Array, scratch: Array, contact_body: int,
    tool: int, contact_info: Array, contact_rows: Array, torque_limit: Array, proxy: Array,
    torque: Array, tick: int, last_row: int,
    desired: Array, normals: Array, desired_force: Array,
    sense: Array, bias: float, time_step: float, contact_threshold: float,
    rotations: Array, translations: Array, axes: Array, tip: Array,
    sums: Array, settle_ticks: int, cost: Array, weights: Array,
    failure_state: Array, limits: Array, lower: Array, upper: Array,
    q: Array, dq: Array, applied: Array,
    residual: Array, q_now: Array, dq_now: Array, reference_q: Array, reference_dq: Array,
    reference_ddq: Array, joint_impulse_d: Array, joint_force_d: Array,
    position: Array, jacobian: Array, jacobian_dot: Array, mass: Array, coriolis: Array,
    gravity: Array, surface: Array, grad: Array, hess: Array, params: Array, damping: Array,
    state: Array, rows: Array,
) -> tuple:  # fmt: skip
    """The hybrid controller's tick with the model's terms at (``q_now``, ``dq_now``) given
    (x, J_x, J̇_x, H, C, g from Pinocchio): its law
    (:func:`~ortho_gym.kernels.hybrid_law`) at the env tick ``tick − 1`` with the
    reference row min(tick − 1, last_row) and f_m = ``sense[MEASURED]``, τ = u + ``residual``
    into ``torque``, then :func:`driven_tick` (which reaches ``tick``): (status, code), or
    (:data:`LEFT`, 0) when the law leaves the tick to Python (nothing sent)."""
    now = tick - 1
    k = min(max(now, 0), last_row)
    law = np.empty(q_now.shape[0])
    status = hybrid_law(
        position, jacobian, jacobian_dot, mass, coriolis, gravity, q_now, dq_now,
        reference_q[k], reference_dq[k], reference_ddq[k], joint_impulse_d[k],
        joint_force_d[k], sense[MEASURED], now, surface, grad, hess, params, damping, state,
        rows, law,
    )  # fmt: skip
    if status != LAW_DONE:
        return LEFT, 0
    for i in range(law.shape[0]):
        torque[i] = law[i] + residual[i]
    return driven_tick(
        handle, robot, dofs, joints, scratch, contact_body, tool, contact_info, contact_rows,
        torque_limit, proxy, torque, tick, last_row, desired, normals, desired_force, sense, bias,
        time_step, contact_threshold, rotations, translations, axes, tip, sums, settle_ticks,
        cost, weights, failure_state, limits, lower, upper, q, dq, applied,
    )  # fmt: skip


@njit(**_JIT)
def hybrid_ticks(
    handle: int, robot: int, dofs: Array, joints: Array, scratch: Array, contact_body: int,
    tool: int, contact_info: Array, contact_rows: Array, torque_limit: Array, proxy: Array,
    residual: Array, tick: int, last_row: int,
    desired: Array, normals: Array, desired_force: Array,
    sense: Array, bias: float, time_step: float, contact_threshold: float,
    rotations: Array, translations: Array, axes: Array, tip: Array,
    sums: Array, settle_ticks: int, cost: Array, weights: Array,
    failure_state: Array, limits: Array, lower: Array, upper: Array,
    q_log: Array, dq_log: Array, applied: Array,
    q0: Array, dq0: Array, torque_log: Array, reference_q: Array, reference_dq: Array,
    reference_ddq: Array, joint_impulse_d: Array, joint_force_d: Array,
    model: int, data: int, frame: int, words: Array, work: Array,
    surface: Array, grad: Array, hess: Array, params: Array, damping: Array, state: Array,
    rows: Array,
) -> tuple:  # fmt: skip
    """Up to ``len(torque_log)`` ticks of the hybrid controller with the residual
    ``residual`` (N·m): (ticks run, status, failure code), as :func:`learning_ticks`.

    Each tick is the model's terms at the state of the tick before (``q0``, ``dq0`` first)
    from Pinocchio's C++ functions
    (:func:`~ortho_gym.robot.pinocchio_capi.tick_terms` on ``model``, ``data``, the tip
    ``frame``: the values of ``RobotModel.tick_terms`` bit for bit), then
    :func:`law_driven_tick` at the env tick ``tick + j + 1`` (τ into ``torque_log[j]``). A
    tick whose law leaves it to Python stops the loop with :data:`LEFT`, nothing of it sent.
    """
    n = q0.shape[0]
    q, dq = q0.copy(), dq0.copy()  # (read-only inputs: the type of the rows below)
    position, jacobian, jacobian_dot = np.empty(3), np.empty((3, n)), np.empty((3, n))
    mass, coriolis, gravity = np.empty((n, n)), np.empty((n, n)), np.empty(n)
    for j in range(torque_log.shape[0]):
        tick_terms(
            model, data, frame, q, dq, words, work, position, jacobian, jacobian_dot, mass,
            coriolis, gravity,
        )  # fmt: skip
        status, code = law_driven_tick(
            handle, robot, dofs, joints, scratch, contact_body, tool, contact_info,
            contact_rows, torque_limit, proxy, torque_log[j], tick + j + 1, last_row, desired,
            normals, desired_force, sense, bias, time_step, contact_threshold, rotations,
            translations, axes, tip, sums, settle_ticks, cost, weights, failure_state, limits,
            lower, upper, q_log[j], dq_log[j], applied, residual, q, dq, reference_q,
            reference_dq, reference_ddq, joint_impulse_d, joint_force_d, position, jacobian,
            jacobian_dot, mass, coriolis, gravity, surface, grad, hess, params, damping, state,
            rows,
        )  # fmt: skip
        if status == LEFT:
            return j, LEFT, 0
        if status != RAN:
            return (j if status == TORQUE_NOT_FINITE else j + 1), status, code
        q, dq = q_log[j], dq_log[j]
    return torque_log.shape[0], RAN, 0


@njit(**_JIT)
def adaptive_ticks(
    handle: int, robot: int, dofs: Array, joints: Array, scratch: Array, contact_body: int,
    tool: int, contact_info: Array, contact_rows: Array, torque_limit: Array, proxy: Array,
    residual: Array, tick: int, last_row: int,
    desired: Array, normals: Array, desired_force: Array,
    sense: Array, bias: float, time_step: float, contact_threshold: float,
    rotations: Array, translations: Array, axes: Array, tip: Array,
    sums: Array, settle_ticks: int, cost: Array, weights: Array,
    failure_state: Array, limits: Array, lower: Array, upper: Array,
    q_log: Array, dq_log: Array, applied: Array,
    q0: Array, dq0: Array, torque_log: Array, reference_q: Array, reference_dq: Array,
    reference_ddq: Array, joint_impulse_d: Array, joint_force_d: Array,
    model: int, data: int, free_model: int, free_data: int, frame: int, words: Array,
    work_scratch: Array, surface: Array,
    grad: Array, hess: Array, params: Array, state: Array, terms: Array, mass: Array,
    rows: Array, inputs: Array, blocks: Array, zeros: Array, work: Array,
    parameter_table: Array, gains: Array, thetas: Array, pending: Array,
    filter_vectors: Array, last_q: Array,
) -> tuple:  # fmt: skip
    """Up to ``len(torque_log)`` ticks of the adaptive controller with the residual
    ``residual`` (N·m): (ticks run, status, failure code), as :func:`learning_ticks`.

    Each tick is :func:`~ortho_gym.baselines.adaptive_kernels.adaptive_law` (its Pinocchio
    calls from the kernel) at the env tick ``tick + j`` with q, q̇ the state of the tick
    before (``q0``, ``dq0`` first), f_m = ``sense[MEASURED]`` and the reference row
    min(tick + j, last_row); then τ = u + residual (into ``torque_log[j]``),
    :func:`driven_tick`, and the torque it sent (clipped to the limits, ``applied``) told to
    the law (:func:`~ortho_gym.baselines.adaptive_kernels.observe_applied`, as the env's
    Python loop calls ``AdaptiveController.observe_applied``). A tick the law leaves to
    Python stops the loop with :data:`LEFT`, before anything of it is sent.
    """
    n = q0.shape[0]
    q, dq = q0.copy(), dq0.copy()  # (read-only inputs: the type of the rows below)
    law = np.empty(n)
    for j in range(torque_log.shape[0]):
        now = tick + j
        k = min(max(now, 0), last_row)
        status = adaptive_law(
            model, data, free_model, free_data, frame, words, work_scratch, q, dq,
            reference_q[k], reference_dq[k], reference_ddq[k], joint_impulse_d[k],
            joint_force_d[k], sense[MEASURED], now, surface, grad, hess, params, state, terms,
            mass, rows, inputs, blocks, zeros, work, parameter_table, gains, thetas, pending,
            filter_vectors, last_q, law,
        )  # fmt: skip
        if status != ADAPTIVE_DONE:
            return j, LEFT, 0
        torque = torque_log[j]
        for i in range(n):
            torque[i] = law[i] + residual[i]
        status, code = driven_tick(
            handle, robot, dofs, joints, scratch, contact_body, tool, contact_info,
            contact_rows, torque_limit, proxy, torque, now + 1, last_row, desired, normals,
            desired_force, sense, bias, time_step, contact_threshold, rotations,
            translations, axes, tip, sums, settle_ticks, cost, weights, failure_state, limits,
            lower, upper, q_log[j], dq_log[j], applied,
        )  # fmt: skip
        if status != TORQUE_NOT_FINITE:  # (it was sent)
            observe_applied(filter_vectors, applied)
        if status != RAN:
            return (j if status == TORQUE_NOT_FINITE else j + 1), status, code
        q, dq = q_log[j], dq_log[j]
    return torque_log.shape[0], RAN, 0

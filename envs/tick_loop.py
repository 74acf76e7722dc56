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

The status codes (:data:`RAN` … :data:`SERVER_ERROR`) tell what stopped it; the last tick
run is the one concerned.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ortho_gym.robot.chain_kernels import chain_tip_position
from ortho_gym.sim.bullet_capi import (
    read_contact_points,
    read_joint_states,
    send_torques_and_step,
)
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

#: Layout of the sensing state: F = ∫f dt (N·s), the measured force f_m (N), the true force f
#: (N), the contact flag (0/1), then the last tick's ‖e_t‖ and e·n (m).
IMPULSE, MEASURED, TRUE_FORCE, IN_CONTACT, TANGENTIAL, OFFSET = range(6)


@njit(**_JIT)
def driven_tick(
    handle: int, robot: int, dofs: Array, joints: Array, scratch: Array, contact_body: int,
    tool: int, contact_info: Array, contact_rows: Array, torque_limit: Array,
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
    none; the clipped torque is written to ``applied``). Reference: ``desired`` (T, 3) m,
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
    if not send_torques_and_step(handle, robot, dofs, applied):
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
    tool: int, contact_info: Array, contact_rows: Array, torque_limit: Array,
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
            contact_rows, torque_limit, torques[j], tick + j + 1, last_row, desired, normals,
            desired_force, sense, bias, time_step, contact_threshold, rotations,
            translations, axes, tip, sums, settle_ticks, cost, weights, failure_state, limits,
            lower, upper, q_log[j], dq_log[j], applied,
        )  # fmt: skip
        if status != RAN:
            return (j if status == TORQUE_NOT_FINITE else j + 1), status, code
    return torques.shape[0], RAN, 0

"""Compiled pieces (numba) of the per-tick regressors of :class:`~ortho_gym.robot.model.RobotModel`.

The adaptive controller needs three regressors every tick: the Slotine–Li Y, the momentum
Y_p and the momentum rate Y_r, from six ``computeJointTorqueRegressor`` calls. Pinocchio's
calls are cheap (~4 µs each); what the public methods add around them (input checks, an
(n, 11 n) ``np.zeros`` each, block copies, the inputs' vector arithmetic: ~25 µs a tick in
all) is done here in two compiled calls: one forms the inputs of the Pinocchio calls, one
assembles their outputs into a buffer the caller owns. The arithmetic is the public
methods', in their order (each element the same IEEE operations), so the values are
bit-identical to :meth:`~ortho_gym.robot.model.RobotModel.regressor`,
:meth:`~ortho_gym.robot.model.RobotModel.momentum_regressor` and
:meth:`~ortho_gym.robot.model.RobotModel.momentum_rate_regressor`. Conventions as in
:mod:`ortho_gym.kernels` (cached, ``error_model="numpy"``). :func:`assemble_regressors` is
also compiled into :func:`ortho_gym.baselines.adaptive_kernels.adaptive_tick`, whose cache
does not see a change here: touch that file too when editing it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ortho_gym.type_aliases import Array

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}


@njit(**_JIT)
def regressor_inputs(q: Array, dq: Array, dq_r: Array, step: float, out: Array) -> float:
    """ε = ``step``/‖q̇‖ (rad·s; 0 when ‖q̇‖ is not > 0), and the rows of ``out`` (4, n)
    set to (q̇ + q̇_r)/2, (q̇ − q̇_r)/2 (rad/s), q + εq̇ and q − εq̇ (rad).

    The inputs of the Pinocchio calls of the Slotine–Li regressor (the first two) and of the
    central difference of Ḣq̇ in the momentum-rate regressor (the last two, used only when
    ε > 0); ‖q̇‖ = √(q̇·q̇) with the BLAS dot numpy's ``@`` calls.
    """
    n = q.shape[0]
    speed = math.sqrt(np.dot(dq, dq))
    eps = step / speed if speed > 0.0 else 0.0
    for i in range(n):
        out[0, i] = 0.5 * (dq[i] + dq_r[i])
        out[1, i] = 0.5 * (dq[i] - dq_r[i])
        out[2, i] = q[i] + eps * dq[i]
        out[3, i] = q[i] - eps * dq[i]
    return eps


@njit(**_JIT)
def assemble_regressors(
    y: Array,
    y_momentum: Array,
    y_rate: Array,
    gravity_part: Array,
    free_part: Array,
    momentum: Array,
    rate: Array,
    rate_plus: Array,
    rate_minus: Array,
    dq: Array,
    dq_r: Array,
    eps: float,
    with_momentum: bool,
) -> None:
    """Fill ``y``, ``y_momentum``, ``y_rate`` (n, 11 n each) with Y, Y_p and Y_r from
    Pinocchio's (n, 10 n) blocks.

    Y = [Y_g − Y_0 | diag(q̇_r)] (N·m per parameter unit), with Y_g = ``gravity_part`` the
    RNEA regressor at (q, (q̇ + q̇_r)/2, q̈_r) and Y_0 = ``free_part`` the one without gravity
    at (q, (q̇ − q̇_r)/2, 0). Y_p = [``momentum`` | 0] (N·m·s per unit), the regressor without
    gravity at (q, 0, q̇). Y_r = [R − R₊/(2ε) + R₋/(2ε) | diag(q̇)] (N·m per unit), R =
    ``rate`` at (q, q̇, 0) and R± = ``rate_plus``/``rate_minus`` without gravity at
    (q ± εq̇, 0, q̇); [R | diag(q̇)] when ε = 0 (R± are then not read). With
    ``with_momentum`` False only ``y`` is written (the other blocks are not read).
    """
    n = y.shape[0]
    inertial = 10 * n
    width = y.shape[1]
    moving = eps > 0.0
    twice = 2.0 * eps
    for i in range(n):
        for j in range(inertial):
            y[i, j] = gravity_part[i, j] - free_part[i, j]
        for j in range(inertial, width):
            y[i, j] = dq_r[i] if j - inertial == i else 0.0
    if not with_momentum:
        return
    for i in range(n):
        for j in range(inertial):
            y_momentum[i, j] = momentum[i, j]
            if moving:
                y_rate[i, j] = (rate[i, j] - rate_plus[i, j] / twice) + rate_minus[i, j] / twice
            else:
                y_rate[i, j] = rate[i, j]
        for j in range(inertial, width):
            y_momentum[i, j] = 0.0
            y_rate[i, j] = dq[i] if j - inertial == i else 0.0

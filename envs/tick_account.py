"""The per-tick bookkeeping of an episode as compiled kernels: errors, sums, cost, failures.

After every physics tick the env splits the tip error, adds the tick to the episode sums
(:class:`~ortho_gym.envs.metrics.EpisodeAccumulator`), to the policy step's capped cost
(:class:`~ortho_gym.envs.reward.StepCost`), and runs the failure checks
(:class:`~ortho_gym.envs.termination.FailureCheck`). Those classes hold their running state in
small float arrays and update it through the kernels below; :func:`account_tick` does all
three in one call, which is what the env's tick loop makes (one compiled call instead of a
few dozen small numpy and Python calls, measured 13 → 2 µs per tick).

The arithmetic is that of the plain Python it replaced, in its order (``e @ n`` is the BLAS
``np.dot`` both in numpy and in numba, ``x ** 2`` is libm's ``pow``, sums run tick by tick), so the
episode figures are bit-identical to it (the golden tests compare them exactly). Compiled once
and cached on disk (``cache=True``), as :mod:`ortho_gym.kernels`.

Layouts (float64 arrays, integers stored exactly):

* episode sums, :data:`EPISODE_FIELDS`: ``[ticks, max_force]`` then two blocks of
  :data:`SUM_FIELDS`, the settling window's ticks (``everything``) and the settled ones;
* step cost: ``[tangential, force]`` (the step's capped cost sums);
* failure state: ``[ticks without contact]``; limits, :data:`LIMIT_FIELDS`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ortho_gym.type_aliases import Array

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}

#: One block of tick sums (errors in m and N, torque² in (N·m)²).
SUM_FIELDS: tuple[str, ...] = (
    "count",
    "tangential_sq",
    "max_tangential",
    "normal_sq",
    "force_error_sq",
    "max_abs_force_error",
    "in_contact",
    "torque_sq",
)
#: Offsets of the two blocks in the episode-sums array.
EVERYTHING, SETTLED = 2, 2 + len(SUM_FIELDS)
EPISODE_FIELDS = 2 + 2 * len(SUM_FIELDS)
#: The failure limits: N, N, m, ticks, rad/s (joint limits are passed as arrays).
LIMIT_FIELDS: tuple[str, ...] = (
    "max_force",
    "contact_wanted",
    "max_tracking_error",
    "contact_loss_ticks",
    "velocity_limit",
)
#: The failure of a tick by code (0: none); the order of the checks.
FAILURES: tuple[str | None, ...] = (
    None,
    "force_limit",
    "joint_limit",
    "velocity_limit",
    "tracking_lost",
    "contact_lost",
)


@njit(**_JIT)
def split_error_kernel(position: Array, desired: Array, normal: Array) -> tuple:
    """(‖e_t‖, e·n) in metres for e = position − desired: tangential error, normal offset."""
    e = position - desired
    offset = np.dot(e, normal)
    tangential = e - offset * normal
    return math.sqrt(np.dot(tangential, tangential)), offset


@njit(**_JIT)
def add_episode_tick(
    sums: Array,
    settle_ticks: int,
    tangential: float,
    normal_offset: float,
    force: float,
    force_error: float,
    contact: bool,
    torque_sq: float,
) -> None:
    """Record one tick in the episode sums (the settling window's or the settled block)."""
    sums[0] += 1.0
    sums[1] = max(sums[1], force)
    b = SETTLED if sums[0] > settle_ticks else EVERYTHING
    sums[b] += 1.0
    sums[b + 1] += tangential * tangential
    sums[b + 2] = max(sums[b + 2], tangential)
    sums[b + 3] += normal_offset * normal_offset
    sums[b + 4] += force_error * force_error
    sums[b + 5] = max(sums[b + 5], abs(force_error))
    sums[b + 6] += 1.0 if contact else 0.0
    sums[b + 7] += torque_sq


@njit(**_JIT)
def add_step_cost_tick(
    cost: Array,
    tangential: float,
    force_error: float,
    weight_tangential: float,
    weight_force: float,
    cost_cap: float,
    two: float,
) -> None:
    """Add one tick's capped (c_t, c_f) = w_t (1e3 e_t)², w_f Δf² (scaled so c_t + c_f ≤ cap).

    ``two`` is the exponent 2.0, passed at run time: the square is then libm's ``pow(x, 2)``,
    which is what Python's ``x ** 2`` computes (and differs from ``x * x`` in the last bit for
    about one value in a thousand, measured); a literal 2.0 is folded to ``x * x`` by LLVM.
    """
    c_t = weight_tangential * (tangential * 1e3) ** two
    c_f = weight_force * force_error**two
    scale = min(1.0, cost_cap / (c_t + c_f)) if c_t + c_f > 0 else 1.0
    cost[0] += c_t * scale
    cost[1] += c_f * scale


@njit(**_JIT)
def failure_after_tick(
    state: Array,
    limits: Array,
    lower: Array,
    upper: Array,
    q: Array,
    dq: Array,
    force: float,
    tangential: float,
    in_contact: bool,
    force_desired: float,
) -> int:
    """The failure code of this tick (index into :data:`FAILURES`; 0: none)."""
    if force > limits[0]:
        return 1
    for i in range(q.shape[0]):
        if q[i] < lower[i] or q[i] > upper[i]:
            return 2
    fastest = 0.0
    for i in range(dq.shape[0]):
        fastest = max(fastest, abs(dq[i]))
    if fastest >= limits[4]:
        return 3
    if tangential > limits[2]:
        return 4
    if in_contact:
        state[0] = 0.0
    elif force_desired >= limits[1]:
        state[0] += 1.0
        if state[0] > limits[3]:
            return 5
    return 0


@njit(**_JIT)
def account_tick(
    tip: Array,
    desired: Array,
    normal: Array,
    force_desired: float,
    true_force: float,
    in_contact: bool,
    torque_sq: float,
    q: Array,
    dq: Array,
    sums: Array,
    settle_ticks: int,
    cost: Array,
    weights: Array,
    failure_state: Array,
    limits: Array,
    lower: Array,
    upper: Array,
) -> tuple:
    """One tick's bookkeeping: (failure code, ‖e_t‖ m, e·n m).

    ``weights`` = (w_t, w_f, cost cap, 2.0) (see :func:`add_step_cost_tick` for the 2.0);
    the other arrays as in the module docstring.
    """
    tangential, offset = split_error_kernel(tip, desired, normal)
    force_error = true_force - force_desired
    add_episode_tick(sums, settle_ticks, tangential, offset, true_force, force_error, in_contact,
                     torque_sq)  # fmt: skip
    add_step_cost_tick(
        cost, tangential, force_error, weights[0], weights[1], weights[2], weights[3]
    )
    code = failure_after_tick(
        failure_state, limits, lower, upper, q, dq, true_force, tangential, in_contact,
        force_desired,
    )  # fmt: skip
    return code, tangential, offset

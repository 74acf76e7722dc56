"""Forward kinematics of a serial chain of revolute joints, compiled, bit-identical to Pinocchio.

The compiled tick loop (:mod:`ortho_gym.envs.tick_loop`) needs the tool-tip centre x(q) of
every tick for the tracking errors and the failure checks, without a call into Pinocchio.
This kernel computes

    ⁰Mᵢ = ⁰Mᵢ₋₁ · (R_i, p_i) · Rot(a_i, qᵢ),      x(q) = ⁰Mₙ · p_tip,

from the joint placements (R_i, p_i), the joint axes a_i ∈ {x, y, z} and the tip's offset
p_tip of Pinocchio's model, with Pinocchio's own arithmetic (``forwardKinematics`` and
``updateFramePlacement``, Pinocchio 3 with Eigen's SSE2 products, measured element by element):

* (R, p) · Rot(a, q): the column a of R stays; the next column b = (a + 1) mod 3 becomes
  cos q · R_b + sin q · R_d (d = (a + 2) mod 3); the column d is then the cross product
  R_a × R_b' (``TransformRevoluteTpl``'s product);
* a 3×3 product and a rotation times a vector add the three terms of rows 0 and 1 as
  (t₀ + t₁) + t₂ (one SSE2 packet) and of row 2 as t₀ + (t₁ + t₂) (Eigen's scalar reduction);
* the first joint's frame is its local frame (no product with the identity).

sin and cos are libm's, as Pinocchio's ``sincos``. The result equals
:meth:`RobotModel.tip_position` bit for bit (tested on every robot over random postures). It
depends on how Pinocchio's wheel was compiled (an FMA build would round differently); the
test catches that, and the env's Python loop, which calls Pinocchio, stays the reference.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ortho_gym.type_aliases import Array

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}


@njit(**_JIT)
def _row_sum(t0: float, t1: float, t2: float, row: int) -> float:
    """Eigen's sum of a row's three products: (t₀ + t₁) + t₂ for rows 0, 1, else t₀ + (t₁ + t₂)."""
    if row < 2:
        return (t0 + t1) + t2
    return t0 + (t1 + t2)


@njit(**_JIT)
def chain_tip_position(
    rotations: Array, translations: Array, axes: Array, tip: Array, q: Array
) -> Array:
    """x(q) (3,), m, of the chain: ``rotations`` (n, 3, 3) and ``translations`` (n, 3) the
    joint placements in their parents' frames, ``axes`` (n,) int 0/1/2 the joint axes (x, y,
    z, positive), ``tip`` (3,) the tip centre in the last joint's frame, ``q`` (n,) rad."""
    return _chain_axes(rotations, translations, axes, tip, q)[0]


@njit(**_JIT)
def _chain_axes(
    rotations: Array, translations: Array, axes: Array, tip: Array, q: Array
) -> tuple[Array, Array, Array]:
    """(x (3,), the joint origins pᵢ (n, 3), the joint axes ωᵢ = ⁰Rᵢ e_a (n, 3)) in world
    axes, by the arithmetic of :func:`chain_tip_position`."""
    n = q.shape[0]
    rot = np.empty((3, 3))
    pos = np.empty(3)
    local = np.empty((3, 3))
    product = np.empty((3, 3))
    origins = np.empty((n, 3))
    omegas = np.empty((n, 3))
    for i in range(n):
        s, c = math.sin(q[i]), math.cos(q[i])
        placement = rotations[i]
        a = axes[i]
        b, d = (a + 1) % 3, (a + 2) % 3
        for r in range(3):
            local[r, a] = placement[r, a]
            local[r, b] = c * placement[r, b] + s * placement[r, d]
        local[0, d] = local[1, a] * local[2, b] - local[2, a] * local[1, b]
        local[1, d] = local[2, a] * local[0, b] - local[0, a] * local[2, b]
        local[2, d] = local[0, a] * local[1, b] - local[1, a] * local[0, b]
        p = translations[i]
        if i == 0:
            rot[:, :] = local
            pos[:] = p
        else:
            for r in range(3):
                pos[r] = pos[r] + _row_sum(
                    rot[r, 0] * p[0], rot[r, 1] * p[1], rot[r, 2] * p[2], r
                )
            for r in range(3):
                for k in range(3):
                    product[r, k] = _row_sum(
                        rot[r, 0] * local[0, k], rot[r, 1] * local[1, k],
                        rot[r, 2] * local[2, k], r,
                    )  # fmt: skip
            rot[:, :] = product
        origins[i] = pos
        for r in range(3):
            omegas[i, r] = rot[r, a]
    x = np.empty(3)
    for r in range(3):
        x[r] = pos[r] + _row_sum(rot[r, 0] * tip[0], rot[r, 1] * tip[1], rot[r, 2] * tip[2], r)
    return x, origins, omegas


@njit(**_JIT)
def chain_tip_position_jacobian(
    rotations: Array, translations: Array, axes: Array, tip: Array, q: Array
) -> tuple[Array, Array]:
    """(x(q) (3,), m; J_x(q) (3, n), m/rad) of the chain (arguments of
    :func:`chain_tip_position`), bit-identical to :meth:`RobotModel.tip_position_jacobian`.

    Pinocchio's ``computeJointJacobians`` column of joint i is (pᵢ × ωᵢ, ωᵢ) with ωᵢ = ⁰Rᵢ
    e_a, pᵢ the joint's origin; ``getFrameJacobian`` in LOCAL_WORLD_ALIGNED axes subtracts
    x × ωᵢ from the linear part: J_x[:, i] = pᵢ × ωᵢ − x × ωᵢ (= ωᵢ × (x − pᵢ)).
    """
    x, origins, omegas = _chain_axes(rotations, translations, axes, tip, q)
    jacobian = np.empty((3, q.shape[0]))
    for i in range(q.shape[0]):
        p, w = origins[i], omegas[i]
        jacobian[0, i] = (p[1] * w[2] - p[2] * w[1]) - (x[1] * w[2] - x[2] * w[1])
        jacobian[1, i] = (p[2] * w[0] - p[0] * w[2]) - (x[2] * w[0] - x[0] * w[2])
        jacobian[2, i] = (p[0] * w[1] - p[1] * w[0]) - (x[0] * w[1] - x[1] * w[0])
    return x, jacobian


@njit(**_JIT)
def chain_tip_jacobian(
    rotations: Array, translations: Array, axes: Array, tip: Array, q: Array
) -> Array:
    """J_x(q) (3, n), m/rad, bit-identical to :meth:`RobotModel.tip_jacobian`
    (``computeFrameJacobian``, LOCAL_WORLD_ALIGNED): the origin is moved first,
    J_x[:, i] = (pᵢ − x) × ωᵢ."""
    x, origins, omegas = _chain_axes(rotations, translations, axes, tip, q)
    jacobian = np.empty((3, q.shape[0]))
    d = np.empty(3)
    for i in range(q.shape[0]):
        w = omegas[i]
        for r in range(3):
            d[r] = origins[i, r] - x[r]
        jacobian[0, i] = d[1] * w[2] - d[2] * w[1]
        jacobian[1, i] = d[2] * w[0] - d[0] * w[2]
        jacobian[2, i] = d[0] * w[1] - d[1] * w[0]
    return jacobian

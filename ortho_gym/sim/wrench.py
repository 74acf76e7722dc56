"""The contact wrench on the tool from PyBullet's contact-point rows, compiled.

:meth:`ortho_gym.sim.world.World.contact_wrench` sums, over the tick's tip–surface contact
points, each point's normal force along ``contactNormalOnB`` plus its two lateral friction
forces along their directions, and the moments of these forces about the tip centre c:

    l = f₁ d₁ + f₂ d₂,   f = f_n n + l,   r = p_A − c,   M = r × f,

F = Σ f, F_t = Σ l, M = Σ r × f (N, N·m; world frame). Its Python form does the arithmetic in
Python floats; :func:`wrench_from_rows` does the same operations in the same order on the
rows the C API wrote (``ortho_gym.sim.bullet_capi.read_contact_points``: 3–5 positionOnA,
9–11 contactNormalOnB, 13 normal force, 14 and 15 the lateral friction forces, 16–18 and
19–21 their directions), so every value is the Python form's bit for bit (tested), without
building ``getContactPoints``'s tuples.
"""

from __future__ import annotations

from numba import njit

from ortho_gym.type_aliases import Array


@njit(cache=True, error_model="numpy")
def wrench_from_rows(rows: Array, count: int, centre: Array, out: Array) -> None:
    """Σ over the first ``count`` contact rows of the force, moment about ``centre`` (m) and
    friction force into ``out`` (3, 3): rows force (N), torque (N·m), friction (N)."""
    for i in range(3):
        for j in range(3):
            out[i, j] = 0.0
    cx, cy, cz = centre[0], centre[1], centre[2]
    for k in range(count):
        normal_force, first, second = rows[k, 13], rows[k, 14], rows[k, 15]
        l0 = first * rows[k, 16] + second * rows[k, 19]
        l1 = first * rows[k, 17] + second * rows[k, 20]
        l2 = first * rows[k, 18] + second * rows[k, 21]
        f0 = normal_force * rows[k, 9] + l0
        f1 = normal_force * rows[k, 10] + l1
        f2 = normal_force * rows[k, 11] + l2
        rx, ry, rz = rows[k, 3] - cx, rows[k, 4] - cy, rows[k, 5] - cz
        out[0, 0] += f0
        out[0, 1] += f1
        out[0, 2] += f2
        out[1, 0] += ry * f2 - rz * f1
        out[1, 1] += rz * f0 - rx * f2
        out[1, 2] += rx * f1 - ry * f0
        out[2, 0] += l0
        out[2, 1] += l1
        out[2, 2] += l2

"""The pose of the tangent-plane contact proxy, in compiled code, as the surfaces compute it.

A world with ``contact_geometry="tangent_plane"`` puts, before every physics tick, a box whose
top face is the tangent plane of the true surface at the point closest to the tool tip x:

    p = project(x),  n = ∇φ(x)/‖∇φ(x)‖,  centre = p − depth·n,  orientation = the shortest arc
    turning the local z axis onto n, (−n_y, n_x, 0, 1 + n_z)/‖·‖ (x, y, z, w),

or far away when there is no closest point (a non-finite x, a foot-point Newton that does not
converge, ∇φ = 0). :func:`tangent_plane_pose` is that computation for the four surfaces of
:mod:`ortho_gym.surfaces` (plane, sphere, cylinder, panel) in the operations and the order
of their Python methods — the local frame x_l = Rᵀ(x − o) and the world R p_l + o as BLAS
``np.dot`` calls (numpy's ``@`` makes the same calls), norms as √(v·v) (``np.linalg.norm``'s),
``math.hypot`` as CPython 3.11 computes it (:func:`python_hypot`, not the C library's, which
differs in the last bit for about one argument pair in 150), and the panel's foot-point
Newton of ``Panel._closest_xy_scalar`` — so the pose is the Python one bit for bit (tested on
random points for each surface and posed surfaces). It lets a compiled tick loop place the
proxy itself (:func:`ortho_gym.sim.bullet_capi.place_proxy`) and the world place it without
~25 µs of Python a tick.

:func:`proxy_description` packs a surface for the kernel, or returns ``None`` for a surface
it does not know (any other :class:`~ortho_gym.surfaces.base.Surface`: the world then calls
the surface's own methods).
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit

from ortho_gym.surfaces.base import Surface
from ortho_gym.surfaces.panel import NEWTON_MAX_ITER, NEWTON_STALL, NEWTON_TOL, Panel
from ortho_gym.surfaces.primitives import _DEGENERATE, Cylinder, Plane, Sphere
from ortho_gym.type_aliases import Array

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}

#: The surface kinds of a description (row :data:`SHAPE`, column 0).
PLANE, SPHERE, CYLINDER, PANEL = 1.0, 2.0, 3.0, 4.0
#: Rows of a description (float64, shape (6, 3)): 0–2 the rotation R (local → world) of the
#: surface's pose, 3 its origin o (m), 4 (kind, proxy depth (m), radius R or amplitude a (m)),
#: 5 the panel's wavenumbers (kₓ, k_y) (rad/m) and 0.
ORIGIN, SHAPE, WAVENUMBERS = 3, 4, 5
#: 2²⁷ + 1, the Veltkamp–Dekker splitting constant of CPython's ``math.hypot``.
_T27 = 134217729.0
#: ``math.hypot`` is the algorithm of :func:`python_hypot` on CPython 3.10 and 3.11 only.
HYPOT_MATCHES = sys.version_info[:2] in ((3, 10), (3, 11))


def proxy_description(surface: Surface, depth: float) -> Array | None:
    """The (6, 3) description of ``surface`` for :func:`tangent_plane_pose` (see
    :data:`ORIGIN` for the rows) with the proxy box's half depth ``depth`` (m), or None
    when the kernel does not compute this surface's methods (another class, a subclass
    that may override them, or a Python whose ``math.hypot`` it does not reproduce)."""
    kind = type(surface)
    if kind not in (Plane, Sphere, Cylinder, Panel):
        return None
    if kind in (Cylinder, Panel) and not HYPOT_MATCHES:
        return None
    out = np.zeros((6, 3))
    out[:3] = surface._rotation  # type: ignore[attr-defined]  # the matrix its methods use
    out[ORIGIN] = surface._origin  # type: ignore[attr-defined]
    out[SHAPE, 1] = depth
    if kind is Plane:
        out[SHAPE, 0] = PLANE
    elif kind is Sphere:
        out[SHAPE, 0], out[SHAPE, 2] = SPHERE, surface.radius  # type: ignore[attr-defined]
    elif kind is Cylinder:
        out[SHAPE, 0], out[SHAPE, 2] = CYLINDER, surface.radius  # type: ignore[attr-defined]
    else:
        out[SHAPE, 0], out[SHAPE, 2] = PANEL, surface.amplitude  # type: ignore[attr-defined]
        out[WAVENUMBERS, :2] = surface.wavenumbers  # type: ignore[attr-defined]
    return out


@njit(**_JIT)
def python_hypot(a: float, b: float) -> float:
    """``math.hypot(a, b)`` of CPython 3.10/3.11 (``vector_norm`` of ``mathmodule.c``): the
    squares summed in doubled precision after a Veltkamp–Dekker split, a square root with a
    differential correction; the same operations, so the same bits."""
    x0, x1 = abs(a), abs(b)
    if math.isnan(x0) or math.isnan(x1):
        return math.inf if (math.isinf(x0) or math.isinf(x1)) else math.nan
    big = max(x0, x1)
    if math.isinf(big):
        return big
    if big == 0.0:
        return big
    _, max_e = math.frexp(big)
    csum, frac1, frac2, frac3 = 1.0, 0.0, 0.0, 0.0
    if max_e < -1023:  # (subnormal) CPython divides by the largest instead
        for value in (x0, x1):
            x = value / big
            x = x * x
            old = csum
            csum += x
            frac1 += (old - csum) + x
        return big * math.sqrt(csum - 1.0 + frac1)
    scale = math.ldexp(1.0, -max_e)
    for value in (x0, x1):
        x = value * scale
        t = x * _T27
        hi = t - (t - x)
        lo = x - hi
        x = hi * hi
        old = csum
        csum += x
        frac1 += (old - csum) + x
        x = 2.0 * hi * lo
        old = csum
        csum += x
        frac2 += (old - csum) + x
        frac3 += lo * lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2 + frac3))
    x = h
    t = x * _T27
    hi = t - (t - x)
    lo = x - hi
    x = -hi * hi
    old = csum
    csum += x
    frac1 += (old - csum) + x
    x = -2.0 * hi * lo
    old = csum
    csum += x
    frac2 += (old - csum) + x
    x = -lo * lo
    old = csum
    csum += x
    frac3 += (old - csum) + x
    x = csum - 1.0 + (frac1 + frac2 + frac3)
    return (h + x / (2.0 * h)) / scale


@njit(**_JIT)
def _panel_foot_xy(amplitude: float, kx: float, ky: float, local: Array) -> tuple:
    """``Panel._closest_xy_scalar`` at the local point: (converged, x, y)."""
    qx, qy, qz = local[0], local[1], local[2]
    a = amplitude
    x, y = qx, qy
    step = math.inf
    for _ in range(NEWTON_MAX_ITER):
        sx, cx, sy, cy = math.sin(kx * x), math.cos(kx * x), math.sin(ky * y), math.cos(ky * y)
        h = a * sx * cy
        hx, hy = a * kx * cx * cy, -a * ky * sx * sy
        hxx, hxy, hyy = -kx * kx * h, -a * kx * ky * cx * sy, -ky * ky * h
        e = h - qz
        g1, g2 = x - qx + e * hx, y - qy + e * hy
        a11, a12, a22 = 1.0 + hx * hx + e * hxx, hx * hy + e * hxy, 1.0 + hy * hy + e * hyy
        lam_min = 0.5 * (a11 + a22) - math.sqrt(0.25 * (a11 - a22) ** 2 + a12 * a12)
        shift = max(0.0, 0.1 - lam_min)
        a11, a22 = a11 + shift, a22 + shift
        det = a11 * a22 - a12 * a12
        dx, dy = -(a22 * g1 - a12 * g2) / det, -(a11 * g2 - a12 * g1) / det
        previous, step = step, python_hypot(dx, dy)
        if step <= NEWTON_TOL or NEWTON_STALL >= step >= previous:
            return True, x + dx, y + dy
        f0 = 0.5 * ((x - qx) ** 2 + (y - qy) ** 2 + e * e)
        t = 1.0
        for _ in range(40):
            xn, yn = x + t * dx, y + t * dy
            en = a * math.sin(kx * xn) * math.cos(ky * yn) - qz
            if 0.5 * ((xn - qx) ** 2 + (yn - qy) ** 2 + en * en) <= f0 * (1.0 + 1e-12) + 1e-300:
                break
            t *= 0.5
        x, y = x + t * dx, y + t * dy
    return False, 0.0, 0.0


@njit(**_JIT)
def closest_point_and_gradient(description: Array, x: Array, point: Array, grad: Array) -> bool:
    """``surface.project(x)`` into ``point`` and ``surface.grad(x)`` into ``grad`` (world
    frame), or False where those raise (``x`` not finite, the panel's Newton not
    converging): the surface's methods, operation for operation."""
    if not (math.isfinite(x[0]) and math.isfinite(x[1]) and math.isfinite(x[2])):
        return False  # as_point's ValueError
    rotation, origin = description[:3], description[ORIGIN]
    kind, size = description[SHAPE, 0], description[SHAPE, 2]
    local = np.dot(rotation.T, x - origin)
    foot, normal = np.empty(3), np.empty(3)
    if kind == PLANE:
        foot[0], foot[1], foot[2] = local[0], local[1], 0.0
        normal[0], normal[1], normal[2] = 0.0, 0.0, 1.0
    elif kind == SPHERE:
        rho = math.sqrt(np.dot(local, local))
        if rho < _DEGENERATE:
            normal[0], normal[1], normal[2] = 0.0, 0.0, 1.0
        else:
            normal[:] = local / rho
        foot[:] = size * normal
    elif kind == CYLINDER:
        rho = python_hypot(local[0], local[1])
        if rho < _DEGENERATE:
            normal[0], normal[1], normal[2] = 1.0, 0.0, 0.0
        else:
            normal[0], normal[1], normal[2] = local[0] / rho, local[1] / rho, 0.0
        foot[0], foot[1], foot[2] = size * normal[0], size * normal[1], local[2]
    else:  # PANEL: Panel._foot
        kx, ky = description[WAVENUMBERS, 0], description[WAVENUMBERS, 1]
        converged, fx, fy = _panel_foot_xy(size, kx, ky, local)
        if not converged:
            return False
        sx, cx = math.sin(kx * fx), math.cos(kx * fx)
        sy, cy = math.sin(ky * fy), math.cos(ky * fy)
        foot[0], foot[1], foot[2] = fx, fy, size * sx * cy
        normal[0], normal[1], normal[2] = -(size * kx * cx * cy), -(-size * ky * sx * sy), 1.0
        normal[:] = normal / math.sqrt(np.dot(normal, normal))
    point[:] = np.dot(rotation, foot) + origin
    grad[:] = np.dot(rotation, normal)
    return True


@njit(**_JIT)
def tangent_plane_pose(description: Array, x: Array, position: Array, quaternion: Array) -> bool:
    """The proxy box's pose for the tool tip at ``x`` (m, world): its centre into
    ``position`` and its orientation (x, y, z, w) into ``quaternion``; False when there is
    no tangent plane (the world then puts the box far away)."""
    point, grad = np.empty(3), np.empty(3)
    if not closest_point_and_gradient(description, x, point, grad):
        return False
    norm = math.sqrt(np.dot(grad, grad))
    if not (norm > 0.0 and np.isfinite(point).all()):
        return False
    n = grad / norm
    position[:] = point - description[SHAPE, 1] * n
    nx, ny, nz = n[0], n[1], n[2]
    if nz < -1.0 + 1e-12:
        quaternion[0], quaternion[1], quaternion[2], quaternion[3] = 1.0, 0.0, 0.0, 0.0
        return True
    w = 1.0 + nz
    length = math.sqrt(ny * ny + nx * nx + w * w)
    quaternion[0], quaternion[1] = -ny / length, nx / length
    quaternion[2], quaternion[3] = 0.0, w / length
    return True

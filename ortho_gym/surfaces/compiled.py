"""The surfaces in compiled code: the tangent-plane proxy's pose and a control law's ∇φ, ∇²φ.

Compiled loops need two things of a surface at a world point x, each tick:

* the pose of the tangent-plane contact proxy (:func:`tangent_plane_pose`). A world with
  ``contact_geometry="tangent_plane"`` puts, before every physics tick, a box whose top face is
  the tangent plane of the true surface at the point closest to the tool tip x:
  p = project(x), n = ∇φ(x)/‖∇φ(x)‖, centre = p − depth·n, orientation the shortest arc
  turning the local z axis onto n, (−n_y, n_x, 0, 1 + n_z)/‖·‖ (x, y, z, w); or far away when
  there is no closest point (a non-finite x, a foot-point Newton that does not converge,
  ∇φ = 0);
* (∇φ(x), ∇²φ(x)) of the controller's tip surface (:func:`surface_grad_hess`), what
  :func:`~ortho_gym.surfaces.base.grad_hess` gives the Python laws.

Both are computed for the four surfaces of :mod:`ortho_gym.surfaces` (plane, sphere, cylinder,
panel) in the operations and the order of their Python methods — the local frame
x_l = Rᵀ(x − o) and the world R p_l + o as BLAS ``np.dot`` calls (numpy's ``@`` makes the same
calls), norms as √(v·v) (``np.linalg.norm``'s), ``math.hypot`` as CPython 3.11 computes it
(:func:`python_hypot`, not the C library's, which differs in the last bit for about one
argument pair in 150), the panel's foot-point Newton (:func:`panel_foot_xy`, which the
panel itself calls) and its Hessian kernel — so the values are the Python ones bit for bit
(tested on random points of posed surfaces). The world places the proxy with them
(:func:`ortho_gym.sim.proxy.place_proxy`, inside the tick kernels too), and the hybrid,
adaptive and learning laws run compiled on a cylinder or a panel as on a sphere.

:func:`~ortho_gym.surfaces.description.proxy_description` packs a surface for the kernels,
or returns ``None`` for a surface they do not know (any other
:class:`~ortho_gym.surfaces.base.Surface`: its Python methods are called then).
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit

from ortho_gym.type_aliases import Array

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}

#: Below this distance (m) from a sphere's centre or a cylinder's axis the normal is undefined.
DEGENERATE = 1e-12
#: The panel's closest-point Newton stops once the step is below this (m); the error left is
#: then O(step²·κ).
NEWTON_TOL = 1e-13
#: A Newton step that stops shrinking while below this (m) is rounding noise: near some points
#: the iterate cycles in its last bits with steps of ~1e-13 m that never reach NEWTON_TOL
#: (seen on an AMD EPYC at the chart corner (0.2, 0.2) m, 8.6 mm off the panel: 1.28e-13 m
#: for ever), and the solve stops there as converged.
NEWTON_STALL = 1e-10
#: Iteration cap of the closest-point Newton solve.
NEWTON_MAX_ITER = 60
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


@njit(**_JIT)
def sphere_grad_hess(rotation: Array, origin: Array, x: Array) -> tuple:
    """(∇φ, ∇²φ, ρ) of the sphere at world point x: x_l = Rᵀ(x − p), ρ = ‖x_l‖, n = x_l/ρ,
    ∇φ = R n, ∇²φ = R (I − nnᵀ)/ρ Rᵀ — the operations of
    :class:`~ortho_gym.surfaces.primitives.Sphere` in its order (bit-identical). The caller
    checks ρ (the centre is degenerate)."""
    local = np.dot(rotation.T, x - origin)
    rho = math.sqrt(np.dot(local, local))
    normal = local / rho
    hess = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            hess[i, j] = ((1.0 if i == j else 0.0) - normal[i] * normal[j]) / rho
    return np.dot(rotation, normal), np.dot(np.dot(rotation, hess), rotation.T), rho


@njit(**_JIT)
def cylinder_grad_hess(rotation: Array, local: Array, rho: float) -> tuple:
    """(∇φ, ∇²φ) of the cylinder about local z at local point x_l with ρ = hypot(x_l, y_l)
    (> 0, computed by the caller with Python's ``math.hypot``, which rounds differently
    from the C library's): n = (x_l, y_l, 0)/ρ, ∇²φ = R (diag(1, 1, 0) − nnᵀ)/ρ Rᵀ, as
    :class:`~ortho_gym.surfaces.primitives.Cylinder` computes them (bit-identical)."""
    normal = np.array([local[0] / rho, local[1] / rho, 0.0])
    hess = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            hess[i, j] = ((1.0 if i == j and i < 2 else 0.0) - normal[i] * normal[j]) / rho
    return np.dot(rotation, normal), np.dot(np.dot(rotation, hess), rotation.T)


@njit(**_JIT)
def panel_hess_local(
    hx: float, hy: float, hxx: float, hxy: float, hyy: float, distance: float
) -> Array:
    """∇²φ_l = (I + d W)⁻¹ W of the height-field panel at a local point a distance d above
    its foot, with the Weingarten map W = −T G⁻¹ (∇²h / w) G⁻¹ Tᵀ of the foot's height
    derivatives (T = [e_x + h_x e_z, e_y + h_y e_z], G = I + ∇h∇hᵀ, w = √(1 + |∇h|²)),
    both symmetrised — :class:`~ortho_gym.surfaces.panel.Panel`'s operations in its order
    (its ``np.linalg.inv`` is LAPACK's solve against I, as here: bit-identical)."""
    w = math.sqrt(1.0 + hx * hx + hy * hy)
    t = np.array([[1.0, 0.0], [0.0, 1.0], [hx, hy]])
    g = np.eye(2)
    g[0, 0] += hx * hx
    g[0, 1] += hx * hy
    g[1, 0] += hy * hx
    g[1, 1] += hy * hy
    g_inv = np.linalg.solve(g, np.eye(2))
    hess_h = np.array([[hxx, hxy], [hxy, hyy]]) / w
    weingarten = np.dot(np.dot(np.dot(np.dot(-t, g_inv), hess_h), g_inv), t.T)
    weingarten = 0.5 * (weingarten + weingarten.T)
    hess = np.linalg.solve(np.eye(3) + distance * weingarten, weingarten)
    return 0.5 * (hess + hess.T)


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
def panel_foot_xy(amplitude: float, kx: float, ky: float, local: Array) -> tuple:
    """The panel's closest point to the local point (q_x, q_y, q_z): (converged, x, y) of
    the Newton solve of ``Panel.closest_xy_local`` (its documentation gives the algorithm)
    for one point, on the height h = a sin(kₓx) cos(k_y y); the panel's own
    ``_closest_xy_scalar`` calls it."""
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
def panel_foot(amplitude: float, kx: float, ky: float, local: Array) -> tuple:
    """``Panel._foot`` and the height's derivatives there, for the local point: (converged,
    the foot p_l (3,), its unit normal n_l = (−h_x, −h_y, 1)/w (3,), (h_x, h_y, h_xx, h_xy,
    h_yy)) in the panel's operations (:func:`panel_foot_xy`, then ``Panel._derivatives``);
    the arrays are unspecified when the Newton did not converge."""
    foot, normal = np.zeros(3), np.zeros(3)
    converged, fx, fy = panel_foot_xy(amplitude, kx, ky, local)
    if not converged:
        return False, foot, normal, (0.0, 0.0, 0.0, 0.0, 0.0)
    a = amplitude
    sx, cx = math.sin(kx * fx), math.cos(kx * fx)
    sy, cy = math.sin(ky * fy), math.cos(ky * fy)
    h = a * sx * cy
    hx, hy = a * kx * cx * cy, -a * ky * sx * sy
    hxx, hxy, hyy = -kx * kx * h, -a * kx * ky * cx * sy, -ky * ky * h
    foot[0], foot[1], foot[2] = fx, fy, h
    normal[0], normal[1], normal[2] = -hx, -hy, 1.0
    return True, foot, normal / math.sqrt(np.dot(normal, normal)), (hx, hy, hxx, hxy, hyy)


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
        if rho < DEGENERATE:
            normal[0], normal[1], normal[2] = 0.0, 0.0, 1.0
        else:
            normal[:] = local / rho
        foot[:] = size * normal
    elif kind == CYLINDER:
        rho = python_hypot(local[0], local[1])
        if rho < DEGENERATE:
            normal[0], normal[1], normal[2] = 1.0, 0.0, 0.0
        else:
            normal[0], normal[1], normal[2] = local[0] / rho, local[1] / rho, 0.0
        foot[0], foot[1], foot[2] = size * normal[0], size * normal[1], local[2]
    else:  # PANEL: Panel._foot
        kx, ky = description[WAVENUMBERS, 0], description[WAVENUMBERS, 1]
        converged, foot, normal, _ = panel_foot(size, kx, ky, local)
        if not converged:
            return False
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


@njit(**_JIT)
def surface_grad_hess(description: Array, x: Array, degenerate: float) -> tuple:
    """(found, ∇φ(x), ∇²φ(x)) of the described surface at the world point x, as its
    ``grad_hess`` computes them (the sphere's and the cylinder's kernels, the panel's foot
    point and Hessian kernel, then R ∇φ_l and R ∇²φ_l Rᵀ); found is False where
    ``grad_hess`` raises — x not finite, the sphere's centre or the cylinder's axis (ρ below
    ``degenerate`` for the sphere, the surfaces' own 1e-12 for the cylinder), the panel's
    Newton not converging — and the values are then unspecified. A plane's are
    R e_z and 0."""
    rotation, origin = description[:3], description[ORIGIN]
    kind, size = description[SHAPE, 0], description[SHAPE, 2]
    zero = np.zeros(3)
    if not (math.isfinite(x[0]) and math.isfinite(x[1]) and math.isfinite(x[2])):
        return False, zero, np.zeros((3, 3))  # as_point's ValueError
    if kind == SPHERE:
        grad, hess, rho = sphere_grad_hess(rotation, origin, x)
        return not rho < degenerate, grad, hess
    local = np.dot(rotation.T, x - origin)
    if kind == CYLINDER:
        rho = python_hypot(local[0], local[1])
        if rho < DEGENERATE:
            return False, zero, np.zeros((3, 3))
        grad, hess = cylinder_grad_hess(rotation, local, rho)
        return True, grad, hess
    if kind == PLANE:
        normal = np.zeros(3)
        normal[2] = 1.0
        hess_local = np.zeros((3, 3))
    else:  # PANEL: Panel._grad_hess_local
        kx, ky = description[WAVENUMBERS, 0], description[WAVENUMBERS, 1]
        converged, foot, normal, (hx, hy, hxx, hxy, hyy) = panel_foot(size, kx, ky, local)
        if not converged:
            return False, zero, np.zeros((3, 3))
        distance = np.dot(local - foot, normal)
        hess_local = panel_hess_local(hx, hy, hxx, hxy, hyy, distance)
    return True, np.dot(rotation, normal), np.dot(np.dot(rotation, hess_local), rotation.T)

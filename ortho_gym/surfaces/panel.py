"""A freeform panel: the height field z = h(x, y) = a·sin(kₓx)·cos(k_y y) in its local frame.

Geometry (local frame, lengths in m): with k = 2π/λ,

* h_x = a kₓ cos(kₓx) cos(k_y y),  h_y = −a k_y sin(kₓx) sin(k_y y),
  h_xx = −a kₓ² sin cos,  h_yy = −a k_y² sin cos,  h_xy = −a kₓ k_y cos(kₓx) sin(k_y y);
* unit upward normal n = (−h_x, −h_y, 1)/w with w = √(1 + h_x² + h_y²);
* Weingarten map W = ∂n/∂p (3×3, symmetric, W n = 0). With the tangents r_x = (1, 0, h_x),
  r_y = (0, 1, h_y), T = [r_x r_y] (3×2), first fundamental form G = TᵀT = I + ∇h∇hᵀ and
  ∂n/∂x = (I − nnᵀ)(−h_xx, −h_xy, 0)/w etc., one gets W = −T G⁻¹ (∇²h / w) G⁻¹ Tᵀ, positive
  (like a sphere's (I − nnᵀ)/R) on a dome.

φ is the true signed distance to the (unbounded) height field: the closest point p is found by
Newton's method on ½‖(x, y, h(x, y)) − q‖² over (x, y), started from the vertical projection;
then φ = (q − p)·n(p), ∇φ = n(p) and ∇²φ = W (I + φW)⁻¹. This is smooth while |φ| < 1/κ_max
(:attr:`Panel.max_curvature`); the rectangle ``half_size`` only bounds the collision mesh.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from ortho_gym.surfaces.base import (
    CollisionSpec,
    LocalFrameSurface,
    Pose,
    check_finite,
    check_pair,
    check_pose,
    check_positive,
)
from ortho_gym.surfaces.compiled import (
    NEWTON_MAX_ITER,
    NEWTON_STALL,
    NEWTON_TOL,
    panel_foot_xy,
    panel_hess_local,
)
from ortho_gym.surfaces.offset import OffsetSurface
from ortho_gym.type_aliases import Array, Mat3, Vec3

#: Largest collision mesh accepted (vertices).
MAX_MESH_VERTICES = 4_000_000


@dataclass(frozen=True)
class Panel(LocalFrameSurface):
    """A sinusoidal freeform panel z_l = a·sin(2πx_l/λₓ)·cos(2πy_l/λ_y), tool above.

    Parameters
    ----------
    pose
        Local frame: the panel's mid-plane, local z up (free space at z_l > h).
    amplitude
        a (m), finite (0 gives a flat panel).
    wavelength
        (λₓ, λ_y) in m, > 0.
    half_size
        Half extents (m) of the rectangle covered by the collision mesh, > 0.
    resolution
        Largest grid spacing (m) of the collision mesh. The default 2 mm keeps the angle
        between every triangle's face normal and the analytic normal at its centroid below
        0.474° for the default shape (0.95° at 4 mm); within a triangle the analytic normal
        still turns by about κ·spacing, so at the vertices the angle reaches 1.0°.

    Notes
    -----
    Chart: (u, v) = local (x, y), the point (u, v, h(u, v)). Unlike the primitives this chart is
    not an isometry: ‖∂chart/∂u‖ = √(1 + h_x²) (1.084 at the origin for the defaults), so a
    path's surface speed is its (u, v) speed times √(dᵀ G d) for the unit direction d.
    """

    pose: Pose
    amplitude: float = 0.02
    wavelength: tuple[float, float] = (0.3, 0.3)
    half_size: tuple[float, float] = (0.25, 0.25)
    resolution: float = 0.002

    def __post_init__(self) -> None:
        check_pose(self.pose)
        object.__setattr__(self, "amplitude", check_finite("amplitude", self.amplitude))
        object.__setattr__(self, "wavelength", check_pair("wavelength", self.wavelength))
        half = check_pair("half_size", self.half_size)
        object.__setattr__(self, "half_size", half)
        res = check_positive("resolution", self.resolution)
        if res > min(half):
            raise ValueError(f"resolution {res!r} m must not exceed min(half_size) = {min(half)}")
        nx, ny = _cells(half[0], res), _cells(half[1], res)
        if (nx + 1) * (ny + 1) > MAX_MESH_VERTICES:
            raise ValueError(
                f"resolution {res!r} m gives a {nx + 1}×{ny + 1} mesh, more than "
                f"{MAX_MESH_VERTICES} vertices; use a coarser resolution"
            )
        object.__setattr__(self, "resolution", res)

    @property
    def name(self) -> str:
        """``"panel"``."""
        return "panel"

    @property
    def wavenumbers(self) -> tuple[float, float]:
        """(kₓ, k_y) = (2π/λₓ, 2π/λ_y) in rad/m."""
        return 2.0 * math.pi / self.wavelength[0], 2.0 * math.pi / self.wavelength[1]

    @property
    def max_curvature(self) -> float:
        """κ_max = |a|·max(kₓ, k_y)² (1/m), the largest principal curvature of the height field.

        The principal curvatures solve ∇²h v = κ w G v, so |κ| ≤ ‖∇²h‖₂ (G ⪰ I, w ≥ 1), and
        ∇²h = −a D M D with D = diag(kₓ, k_y), M = [[s c, c′s′], [c′s′, s c]] whose eigenvalues
        sin(kₓx ± k_y y) lie in [−1, 1]; the bound is attained at the peaks (∇h = 0, h = ±a).
        For the defaults κ_max = 8.77 1/m (radius 0.114 m).
        """
        kx, ky = self.wavenumbers
        return abs(self.amplitude) * max(kx, ky) ** 2

    @property
    def offset_range(self) -> tuple[float, float]:
        """(−1/κ_max, 1/κ_max): offsets beyond the focal distance develop cusps."""
        kappa = self.max_curvature
        reach = math.inf if kappa == 0.0 else 1.0 / kappa
        return -reach, reach

    @property
    def mesh_shape(self) -> tuple[int, int]:
        """Number of vertices (along x, along y) of the collision mesh grid."""
        return (
            _cells(self.half_size[0], self.resolution) + 1,
            _cells(self.half_size[1], self.resolution) + 1,
        )

    # Height field ---------------------------------------------------------------------------
    def _derivatives(self, x: Array, y: Array) -> tuple[Array, ...]:
        """h, h_x, h_y, h_xx, h_xy, h_yy at (x, y) (arrays of one shape)."""
        kx, ky = self.wavenumbers
        a = self.amplitude
        sx, cx = np.sin(kx * x), np.cos(kx * x)
        sy, cy = np.sin(ky * y), np.cos(ky * y)
        h = a * sx * cy
        return (
            h,
            a * kx * cx * cy,
            -a * ky * sx * sy,
            -kx * kx * h,
            -a * kx * ky * cx * sy,
            -ky * ky * h,
        )

    def height(self, x: float, y: float) -> float:
        """h(x, y) (m) in the local frame."""
        return float(self._derivatives(np.asarray(x, dtype=float), np.asarray(y, dtype=float))[0])

    def normals_local(self, x: Array, y: Array) -> Array:
        """Unit upward normals n = (−h_x, −h_y, 1)/w at local (x, y), shape (..., 3)."""
        _, hx, hy, *_ = self._derivatives(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        m = np.stack([-hx, -hy, np.ones_like(hx)], axis=-1)
        return m / np.linalg.norm(m, axis=-1, keepdims=True)

    def weingarten_local(self, x: float, y: float) -> Mat3:
        """Weingarten map W = ∂n/∂p (3×3, 1/m) at the surface point above local (x, y)."""
        _, hx, hy, hxx, hxy, hyy = self._derivatives(
            np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        )
        hx, hy = float(hx), float(hy)
        w = math.sqrt(1.0 + hx * hx + hy * hy)
        t = np.array([[1.0, 0.0], [0.0, 1.0], [hx, hy]])
        g_inv = np.linalg.inv(np.eye(2) + np.outer([hx, hy], [hx, hy]))
        hess_h = np.array([[float(hxx), float(hxy)], [float(hxy), float(hyy)]])
        weingarten = -t @ g_inv @ (hess_h / w) @ g_inv @ t.T
        return 0.5 * (weingarten + weingarten.T)

    # Closest point ----------------------------------------------------------------------------
    def closest_xy_local(self, points: Array) -> Array:
        """Local (x, y) of the closest height-field point to each local point, shape (N, 2).

        Vectorised Newton on f(x, y) = ½‖(x, y, h) − q‖²: ∇f = (x − q_x + e h_x, y − q_y + e h_y),
        ∇²f = I + ∇h∇hᵀ + e ∇²h with e = h − q_z, from (q_x, q_y); the Hessian is shifted to
        stay positive definite and the step is halved until f decreases. Stops when every step
        is below :data:`NEWTON_TOL` (or, below :data:`NEWTON_STALL`, no longer shrinks);
        raises ``RuntimeError`` otherwise.
        """
        q = np.atleast_2d(np.asarray(points, dtype=float))
        if q.ndim != 2 or q.shape[1] != 3 or not np.all(np.isfinite(q)):
            raise ValueError(f"points must be finite with shape (N, 3), got shape {q.shape}")
        qx, qy, qz = q[:, 0], q[:, 1], q[:, 2]
        x, y = qx.copy(), qy.copy()
        previous = np.full(qx.shape, np.inf)

        def cost(xx: Array, yy: Array) -> Array:
            hh = self._derivatives(xx, yy)[0]
            return 0.5 * ((xx - qx) ** 2 + (yy - qy) ** 2 + (hh - qz) ** 2)

        for _ in range(NEWTON_MAX_ITER):
            h, hx, hy, hxx, hxy, hyy = self._derivatives(x, y)
            e = h - qz
            g1 = x - qx + e * hx
            g2 = y - qy + e * hy
            a11 = 1.0 + hx * hx + e * hxx
            a12 = hx * hy + e * hxy
            a22 = 1.0 + hy * hy + e * hyy
            lam_min = 0.5 * (a11 + a22) - np.sqrt(0.25 * (a11 - a22) ** 2 + a12 * a12)
            shift = np.maximum(0.0, 0.1 - lam_min)
            a11, a22 = a11 + shift, a22 + shift
            det = a11 * a22 - a12 * a12
            dx = -(a22 * g1 - a12 * g2) / det
            dy = -(a11 * g2 - a12 * g1) / det
            step = np.hypot(dx, dy)
            if np.all((step <= NEWTON_TOL) | ((step <= NEWTON_STALL) & (step >= previous))):
                return np.stack([x + dx, y + dy], axis=-1)
            previous = step
            f0 = 0.5 * ((x - qx) ** 2 + (y - qy) ** 2 + e * e)
            t = np.ones_like(x)
            for _ in range(40):
                bad = cost(x + t * dx, y + t * dy) > f0 * (1.0 + 1e-12) + 1e-300
                if not np.any(bad):
                    break
                t = np.where(bad, 0.5 * t, t)
            x, y = x + t * dx, y + t * dy
        raise RuntimeError(
            f"Panel closest-point Newton did not converge in {NEWTON_MAX_ITER} iterations "
            f"(largest step {float(np.max(step)):.3g} m); points too far from the panel?"
        )

    def _closest_xy_scalar(self, qx: float, qy: float, qz: float) -> tuple[float, float]:
        """The algorithm of :meth:`closest_xy_local` for one point, compiled
        (:func:`~ortho_gym.surfaces.compiled.panel_foot_xy`, which the tick kernels call too)."""
        kx, ky = self.wavenumbers
        converged, x, y = panel_foot_xy(self.amplitude, kx, ky, np.array([qx, qy, qz]))
        if not converged:
            raise RuntimeError(
                f"Panel closest-point Newton did not converge in {NEWTON_MAX_ITER} iterations "
                f"for local point {(qx, qy, qz)}; too far from the panel?"
            )
        return x, y

    def _foot(self, xl: Vec3) -> tuple[Vec3, Vec3]:
        """Closest point p (3,) and unit normal n(p) (3,) for one local point.

        The last result is cached (keyed on the exact coordinates), so ``phi``, ``grad`` and
        ``hess`` at one point cost a single Newton solve.
        """
        key = xl.tobytes()
        cached = self.__dict__.get("_foot_cache")
        if cached is not None and cached[0] == key:
            return cached[1], cached[2]
        x, y = self._closest_xy_scalar(float(xl[0]), float(xl[1]), float(xl[2]))
        _, hx, hy, *_ = self._derivatives(np.asarray(x), np.asarray(y))
        p = np.array([x, y, self.height(x, y)])
        n = np.array([-float(hx), -float(hy), 1.0])
        n /= np.linalg.norm(n)
        p.setflags(write=False)
        n.setflags(write=False)
        self.__dict__["_foot_cache"] = (key, p, n)
        return p, n

    # LocalFrameSurface hooks ------------------------------------------------------------------
    def _phi_local(self, xl: Vec3) -> float:
        p, n = self._foot(xl)
        return float((xl - p) @ n)

    def _grad_local(self, xl: Vec3) -> Vec3:
        return self._foot(xl)[1].copy()

    def _hess_local(self, xl: Vec3) -> Mat3:
        p, n = self._foot(xl)
        d = float((xl - p) @ n)
        weingarten = self.weingarten_local(p[0], p[1])
        hess = np.linalg.solve(np.eye(3) + d * weingarten, weingarten)
        return 0.5 * (hess + hess.T)

    def _grad_hess_local(self, xl: Vec3) -> tuple[Vec3, Mat3]:
        """One foot-point solve, and the Hessian of :meth:`_hess_local` in a compiled kernel
        (the same operations in the same order: bit-identical)."""
        p, n = self._foot(xl)
        d = float((xl - p) @ n)
        _, hx, hy, hxx, hxy, hyy = self._derivatives(
            np.asarray(p[0], dtype=float), np.asarray(p[1], dtype=float)
        )
        hess = panel_hess_local(float(hx), float(hy), float(hxx), float(hxy), float(hyy), d)
        return n.copy(), hess

    def _project_local(self, xl: Vec3) -> Vec3:
        return self._foot(xl)[0].copy()

    def _chart_local(self, u: float, v: float) -> Vec3:
        return np.array([u, v, self.height(u, v)])

    def _tangent_hint_local(self, xl: Vec3, normal: Vec3) -> Vec3:
        # r_x = (1, 0, h_x) with h_x = −n_x/n_z: the chart's ∂/∂u (n_z > 0 on a height field).
        return np.array([normal[2], 0.0, -normal[0]])

    # Offsets and collision --------------------------------------------------------------------
    def offset(self, distance: float) -> OffsetSurface:
        """The exact offset φ − distance; |distance| < 1/κ_max."""
        return OffsetSurface(self, distance)

    def mesh(self, distance: float = 0.0) -> tuple[Array, Array]:
        """Grid mesh of the rectangle: vertices (N, 3) in the local frame and triangles (M, 3).

        Vertex (i, j) at index i·n_y + j is (x_i, y_j, h) + distance·n on a uniform grid of
        spacing ≤ ``resolution``; each cell gives triangles (v₀₀, v₁₀, v₁₁) and
        (v₀₀, v₁₁, v₀₁), counter-clockwise seen from above, so face normals point up.
        """
        d = check_finite("distance", distance)
        nx, ny = self.mesh_shape
        xs = np.linspace(-self.half_size[0], self.half_size[0], nx)
        ys = np.linspace(-self.half_size[1], self.half_size[1], ny)
        gx, gy = np.meshgrid(xs, ys, indexing="ij")
        vertices = np.stack([gx, gy, self._derivatives(gx, gy)[0]], axis=-1)
        if d != 0.0:
            vertices = vertices + d * self.normals_local(gx, gy)
        idx = np.arange(nx * ny).reshape(nx, ny)
        v00, v10 = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
        v11, v01 = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
        triangles = np.concatenate(
            [np.stack([v00, v10, v11], axis=-1), np.stack([v00, v11, v01], axis=-1)]
        )
        return vertices.reshape(-1, 3), triangles

    def offset_collision(self, distance: float) -> CollisionSpec:
        """Static concave triangle mesh of the panel offset by ``distance`` (m) along n.

        The mesh is in the local frame, so it is made once per panel shape and distance
        (:func:`_local_mesh`, 20 ms for the default panel) and shared by every world."""
        shape = replace(self, pose=Pose())
        vertices, indices = _local_mesh(shape, check_finite("distance", distance))
        return CollisionSpec("mesh", self.pose, vertices=vertices, indices=indices)

    def collision(self) -> CollisionSpec:
        """The top surface over the rectangle as a static concave triangle mesh (local frame)."""
        return self.offset_collision(0.0)


def _cells(half: float, resolution: float) -> int:
    """Number of grid cells across 2·half with spacing ≤ resolution."""
    return max(1, math.ceil(2.0 * half / resolution - 1e-9))


@functools.lru_cache(maxsize=16)
def _local_mesh(panel: Panel, distance: float) -> tuple[Array, tuple[int, ...]]:
    """(read-only vertices (N, 3), flat triangle indices) of ``panel.mesh(distance)``: the
    same objects for the same shape, so that :mod:`ortho_gym.sim.collision` recognises them."""
    vertices, triangles = panel.mesh(distance)
    vertices.setflags(write=False)
    return vertices, tuple(triangles.ravel().tolist())

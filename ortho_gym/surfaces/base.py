"""The ``Surface`` protocol: a smooth constraint surface φ(x) = 0 in the world frame.

Conventions (see ``docs/notation.md``):

* φ is the **signed distance** to the surface in metres, φ > 0 in free space (on the side the
  tool works from), φ < 0 inside the object. Hence ‖∇φ‖ = 1 on and near the surface and the
  surface offset by a tool-tip radius r is simply φ_r(x) = φ(x) − r (see :class:`OffsetSurface`).
* ``grad`` is ∂φ/∂x (3,), ``hess`` is ∂²φ/∂x² (3×3, symmetric). For a signed-distance function
  the Hessian at x is W (I + d W)⁻¹ restricted to the tangent plane, where W is the Weingarten
  map (derivative of the unit normal) at the closest surface point and d = φ(x).
* ``project(x)`` returns the closest point on φ = 0.
* ``chart(u, v)`` maps 2-D surface coordinates (metres of arc length near the chart origin) to
  a point on the surface; paths are defined in these coordinates.
* ``collision()`` describes the PyBullet collision body that matches φ = 0, as plain data
  (the simulator, the only module that imports pybullet, builds it).
* Every surface has a :class:`Pose` in the world; ``with_pose`` returns a copy at another pose
  (used for surface pose error: the true surface against the one the controllers know).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Literal, Protocol, Self, runtime_checkable

import numpy as np

from ortho_gym.type_aliases import Array, Mat3, Vec3


def _rotation_from_quaternion(quat_xyzw: tuple[float, float, float, float]) -> Mat3:
    x, y, z, w = quat_xyzw
    n = np.sqrt(x * x + y * y + z * z + w * w)
    if not np.isfinite(n) or n == 0.0:
        raise ValueError(f"orientation quaternion {quat_xyzw!r} must be finite and non-zero")
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def quaternion_from_rotation(rotation: Mat3) -> tuple[float, float, float, float]:
    """Unit quaternion (x, y, z, w), w ≥ 0, of a rotation matrix (Shepperd's method).

    Parameters
    ----------
    rotation
        Proper orthogonal 3×3 matrix R (det R = +1, RᵀR = I within 1e-6).

    Returns
    -------
    tuple
        (x, y, z, w) with x² + y² + z² + w² = 1, the inverse of :attr:`Pose.rotation`.
    """
    r = np.asarray(rotation, dtype=float)
    if r.shape != (3, 3) or not np.all(np.isfinite(r)):
        raise ValueError(f"rotation must be a finite 3×3 matrix, got shape {r.shape}")
    if not np.allclose(r.T @ r, np.eye(3), atol=1e-6) or np.linalg.det(r) <= 0.0:
        raise ValueError(f"rotation must be proper orthogonal (RᵀR = I, det R = +1), got {r!r}")
    trace = float(np.trace(r))
    if trace > 0.0:
        s = 2.0 * math.sqrt(1.0 + trace)
        q = ((r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s, s / 4)
    elif r[0, 0] >= r[1, 1] and r[0, 0] >= r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = (s / 4, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s, (r[2, 1] - r[1, 2]) / s)
    elif r[1, 1] >= r[2, 2]:
        s = 2.0 * math.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = ((r[0, 1] + r[1, 0]) / s, s / 4, (r[1, 2] + r[2, 1]) / s, (r[0, 2] - r[2, 0]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = ((r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, s / 4, (r[1, 0] - r[0, 1]) / s)
    arr = np.asarray(q, dtype=float)
    arr /= np.linalg.norm(arr)
    if arr[3] < 0.0:
        arr = -arr
    return (float(arr[0]), float(arr[1]), float(arr[2]), float(arr[3]))


@dataclass(frozen=True)
class Pose:
    """A rigid placement in the world: position (m) and orientation quaternion (x, y, z, w).

    The quaternion need not be normalised (:attr:`rotation` normalises it) but must be finite
    and non-zero; both fields are stored as tuples of floats (arrays are accepted).
    """

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

    def __post_init__(self) -> None:
        position = tuple(float(c) for c in np.asarray(self.position, dtype=float).ravel())
        if len(position) != 3 or not all(math.isfinite(c) for c in position):
            raise ValueError(f"Pose.position must be 3 finite numbers (m), got {self.position!r}")
        orientation = tuple(float(c) for c in np.asarray(self.orientation, dtype=float).ravel())
        if len(orientation) != 4:
            raise ValueError(
                f"Pose.orientation must be a quaternion (x, y, z, w), got {self.orientation!r}"
            )
        _rotation_from_quaternion(orientation)  # type: ignore[arg-type]  # raises if invalid
        object.__setattr__(self, "position", position)
        object.__setattr__(self, "orientation", orientation)

    @classmethod
    def from_rotation(cls, rotation: Mat3, position: Vec3 | None = None) -> Pose:
        """The pose with rotation matrix ``rotation`` (local → world) and ``position`` (m)."""
        p = np.zeros(3) if position is None else np.asarray(position, dtype=float)
        if p.shape != (3,):
            raise ValueError(f"position must have shape (3,), got {p.shape}")
        return cls((float(p[0]), float(p[1]), float(p[2])), quaternion_from_rotation(rotation))

    def compose(self, other: Pose) -> Pose:
        """The pose ``self ∘ other``: ``other`` is given in this pose's local frame.

        Position R₁p₂ + p₁ and rotation R₁R₂, so that
        ``self.compose(other).to_world(x) == self.to_world(other.to_world(x))``.
        """
        rotation = self.rotation @ other.rotation
        return Pose.from_rotation(rotation, self.to_world(np.asarray(other.position)))

    def inverse(self) -> Pose:
        """The inverse placement: rotation Rᵀ, position −Rᵀp (``p.compose(p.inverse())`` = I)."""
        rotation = self.rotation.T
        return Pose.from_rotation(rotation, -rotation @ np.asarray(self.position))

    @property
    def rotation(self) -> Mat3:
        """Rotation matrix R (3×3) from the local frame to the world frame."""
        return _rotation_from_quaternion(self.orientation)

    def to_local(self, x: Vec3) -> Vec3:
        """World point → local coordinates: Rᵀ(x − p)."""
        return self.rotation.T @ (np.asarray(x, dtype=float) - np.asarray(self.position))

    def to_world(self, x_local: Vec3) -> Vec3:
        """Local point → world coordinates: R x + p."""
        return self.rotation @ np.asarray(x_local, dtype=float) + np.asarray(self.position)


@dataclass(frozen=True)
class CollisionSpec:
    """Plain-data description of the PyBullet collision body matching a surface.

    ``kind`` selects the PyBullet geometry; the fields that kind needs are set, the rest are
    left at their defaults. Dimensions are in metres, in the body's local frame, and the body
    is placed at ``pose``.

    * ``"box"``: ``half_extents`` (a thin slab whose top face is the surface).
    * ``"sphere"``: ``radius``.
    * ``"cylinder"``: ``radius``, ``height`` (axis along local z).
    * ``"mesh"``: ``vertices`` (N×3) and ``indices`` (flat, 3 per triangle), a static concave
      triangle mesh.
    """

    kind: Literal["box", "sphere", "cylinder", "mesh"]
    pose: Pose
    half_extents: tuple[float, float, float] = (0.0, 0.0, 0.0)
    radius: float = 0.0
    height: float = 0.0
    vertices: Array | None = field(default=None, compare=False, repr=False)
    indices: tuple[int, ...] = field(default=(), compare=False, repr=False)
    rgba: tuple[float, float, float, float] = (0.75, 0.75, 0.8, 1.0)


@runtime_checkable
class Surface(Protocol):
    """A smooth constraint surface; any object with these members works everywhere."""

    @property
    def name(self) -> str:
        """A short identifier, e.g. ``"sphere"``."""
        ...

    @property
    def pose(self) -> Pose:
        """Placement of the surface's local frame in the world."""
        ...

    def phi(self, x: Vec3) -> float:
        """Signed distance φ(x) in metres, positive in free space."""
        ...

    def grad(self, x: Vec3) -> Vec3:
        """Gradient ∂φ/∂x (3,) in the world frame; unit length near the surface."""
        ...

    def hess(self, x: Vec3) -> Mat3:
        """Hessian ∂²φ/∂x² (3×3) in the world frame."""
        ...

    def project(self, x: Vec3) -> Vec3:
        """Closest point on φ = 0 to ``x`` (world frame)."""
        ...

    def chart(self, u: float, v: float) -> Vec3:
        """Surface point (world frame) at surface coordinates (u, v) in metres."""
        ...

    def offset(self, distance: float) -> Surface:
        """The surface φ(x) − distance = 0 (e.g. the locus of a tool-tip centre)."""
        ...

    def with_pose(self, pose: Pose) -> Surface:
        """The same surface placed at another pose."""
        ...

    def collision(self) -> CollisionSpec:
        """The PyBullet collision body whose boundary is φ = 0."""
        ...


# --------------------------------------------------------------------------------------------
# Helpers for implementations (additions to the protocol module; none is part of `Surface`).
# --------------------------------------------------------------------------------------------


def check_finite(name: str, value: float) -> float:
    """``float(value)`` or a ``ValueError`` naming ``name`` if it is not a finite number."""
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a finite number, got {value!r}") from None
    if not math.isfinite(out):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    return out


def check_positive(name: str, value: float) -> float:
    """``float(value)`` or a ``ValueError`` naming ``name`` unless it is finite and > 0."""
    out = check_finite(name, value)
    if out <= 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return out


def check_pair(name: str, value: tuple[float, float]) -> tuple[float, float]:
    """A pair of finite positive floats, or a ``ValueError`` naming ``name``."""
    try:
        items = tuple(value)
    except TypeError:
        raise ValueError(f"{name} must be a pair of positive numbers, got {value!r}") from None
    if len(items) != 2:
        raise ValueError(f"{name} must be a pair of positive numbers, got {value!r}")
    return (check_positive(f"{name}[0]", items[0]), check_positive(f"{name}[1]", items[1]))


def check_pose(pose: object) -> Pose:
    """``pose`` itself, or a ``ValueError`` if it is not a :class:`Pose`."""
    if not isinstance(pose, Pose):
        raise ValueError(f"pose must be an ortho_gym.surfaces.Pose, got {pose!r}")
    return pose


def as_point(x: Vec3) -> Vec3:
    """``x`` as a float (3,) array, or a ``ValueError`` for another shape or non-finite entries."""
    arr = np.asarray(x, dtype=float)
    # three math.isfinite calls cost a fifth of np.all(np.isfinite(arr)) on a (3,) array
    if arr.shape != (3,) or not (
        math.isfinite(arr[0]) and math.isfinite(arr[1]) and math.isfinite(arr[2])
    ):
        raise ValueError(f"point must be 3 finite coordinates (m), got {x!r}")
    return arr


def _orthonormal_tangents(normal: Vec3, hint: Vec3) -> tuple[Vec3, Vec3]:
    """(t1, t2) with t1 ∝ hint − (hint·n)n and t2 = n × t1, so (t1, t2, n) is right-handed.

    Falls back to another axis when ``hint`` is within ~25° of the normal.
    """
    n = normal / np.linalg.norm(normal)
    t = hint - (hint @ n) * n
    if np.linalg.norm(t) < 0.4 * np.linalg.norm(hint):
        axis = np.eye(3)[int(np.argmin(np.abs(n)))]
        t = axis - (axis @ n) * n
    t1 = t / np.linalg.norm(t)
    return t1, np.cross(n, t1)


class LocalFrameSurface:
    """Mixin for surfaces defined in a local frame: world ↔ local transforms done once here.

    A subclass is a frozen dataclass with a ``pose: Pose`` field and implements, in its local
    frame (x_l = Rᵀ(x − p)), ``_phi_local``, ``_grad_local``, ``_hess_local``,
    ``_project_local``, ``_chart_local`` and optionally ``_tangent_hint_local(x_l, n_l)`` (a
    local direction whose tangential part is the first tangent t1; default the local x axis).
    The world quantities follow by rigid motion:
    φ(x) = φ_l(x_l), ∇φ = R ∇φ_l, ∇²φ = R ∇²φ_l Rᵀ, project(x) = R p_l(x_l) + p.
    """

    pose: Pose

    @cached_property
    def _rotation(self) -> Mat3:
        r = self.pose.rotation
        r.setflags(write=False)
        return r

    @cached_property
    def _origin(self) -> Vec3:
        o = np.asarray(self.pose.position, dtype=float)
        o.setflags(write=False)
        return o

    def _local(self, x: Vec3) -> Vec3:
        return self._rotation.T @ (as_point(x) - self._origin)

    def _world(self, x_local: Vec3) -> Vec3:
        return self._rotation @ x_local + self._origin

    # Subclass hooks (local frame) ---------------------------------------------------------
    def _phi_local(self, xl: Vec3) -> float:
        raise NotImplementedError

    def _grad_local(self, xl: Vec3) -> Vec3:
        raise NotImplementedError

    def _hess_local(self, xl: Vec3) -> Mat3:
        raise NotImplementedError

    def _grad_hess_local(self, xl: Vec3) -> tuple[Vec3, Mat3]:
        """(∇φ_l, ∇²φ_l) at x_l; override to share work between the two (e.g. the normal)."""
        return self._grad_local(xl), self._hess_local(xl)

    def _project_local(self, xl: Vec3) -> Vec3:
        raise NotImplementedError

    def _chart_local(self, u: float, v: float) -> Vec3:
        raise NotImplementedError

    def _tangent_hint_local(self, xl: Vec3, normal: Vec3) -> Vec3:
        return np.array([1.0, 0.0, 0.0])

    # Surface members (world frame) --------------------------------------------------------
    def phi(self, x: Vec3) -> float:
        """Signed distance φ(x) in metres, positive in free space."""
        return float(self._phi_local(self._local(x)))

    def grad(self, x: Vec3) -> Vec3:
        """Gradient ∂φ/∂x (3,) in the world frame: R ∇φ_l(x_l), unit length."""
        return self._rotation @ self._grad_local(self._local(x))

    def hess(self, x: Vec3) -> Mat3:
        """Hessian ∂²φ/∂x² (3×3, 1/m) in the world frame: R ∇²φ_l(x_l) Rᵀ."""
        r = self._rotation
        return r @ self._hess_local(self._local(x)) @ r.T

    def grad_hess(self, x: Vec3) -> tuple[Vec3, Mat3]:
        """(∇φ, ∇²φ) at ``x``, equal to (``grad(x)``, ``hess(x)``) from one local conversion."""
        r = self._rotation
        grad, hess = self._grad_hess_local(self._local(x))
        return r @ grad, r @ hess @ r.T

    def project(self, x: Vec3) -> Vec3:
        """Closest point on φ = 0 to ``x`` (world frame, m)."""
        return self._world(self._project_local(self._local(x)))

    def chart(self, u: float, v: float) -> Vec3:
        """Surface point (world frame, m) at surface coordinates (u, v) in metres."""
        return self._world(self._chart_local(check_finite("u", u), check_finite("v", v)))

    def tangent_basis(self, x: Vec3) -> tuple[Vec3, Vec3]:
        """Orthonormal tangents (t1, t2) at the closest point, (t1, t2, ∇φ) right-handed."""
        xl = self._local(x)
        n = self._grad_local(xl)
        t1, t2 = _orthonormal_tangents(n, self._tangent_hint_local(xl, n))
        return self._rotation @ t1, self._rotation @ t2

    def with_pose(self, pose: Pose) -> Self:
        """The same surface placed at another pose."""
        return replace(self, pose=check_pose(pose))  # type: ignore[type-var]


def grad_hess(surface: Surface, x: Vec3) -> tuple[Vec3, Mat3]:
    """(∇φ(x), ∇²φ(x)) of any :class:`Surface`: its ``grad_hess`` if it has one, which does
    the world-to-local conversion once (all of ortho-gym's surfaces), else ``grad`` and
    ``hess``. What a controller asks of the surface each tick."""
    own = getattr(surface, "grad_hess", None)
    if callable(own):
        return own(x)
    return surface.grad(x), surface.hess(x)


def grad_hess_function(surface: Surface) -> Callable[[Vec3], tuple[Vec3, Mat3]]:
    """The function x ↦ :func:`grad_hess` (surface, x), resolved once for a per-tick caller.

    A surface whose (∇φ, ∇²φ) are another's names it as ``grad_hess_base`` (an offset surface:
    its base's), and such layers are unwrapped; the result is the surface's own bound
    ``grad_hess`` (or ``grad`` and ``hess`` together), with the dispatch of :func:`grad_hess`
    done here instead of at every tick.
    """
    while (inner := getattr(surface, "grad_hess_base", None)) is not None:
        surface = inner
    own = getattr(surface, "grad_hess", None)
    if callable(own):
        return own
    return lambda x: (surface.grad(x), surface.hess(x))


def tangent_basis(surface: Surface, x: Vec3) -> tuple[Vec3, Vec3]:
    """Orthonormal basis (t1, t2) of the tangent plane at the point of ``surface`` closest to x.

    (t1, t2, n) is right-handed with n = ∇φ(x) (= the unit normal at the closest point, since φ
    is a signed distance). Use it to split an error e into tangential (t1·e, t2·e) and normal
    (n·e) parts; the tangential norm does not depend on the choice of t1.

    Surfaces with a ``tangent_basis(x)`` method (all of ortho-gym's) choose t1 along their
    chart's u direction where that is smooth (plane, cylinder, panel) or along the tangential
    part of the local x axis (sphere). For any other ``Surface``, t1 is the tangential part of
    the surface's local x axis (another axis when that is within ~25° of the normal).
    """
    own = getattr(surface, "tangent_basis", None)
    if callable(own):
        t1, t2 = own(x)
        return np.asarray(t1, dtype=float), np.asarray(t2, dtype=float)
    point = as_point(x)
    normal = surface.grad(surface.project(point))
    return _orthonormal_tangents(normal, surface.pose.rotation[:, 0])

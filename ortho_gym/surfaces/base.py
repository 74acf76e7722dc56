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

from dataclasses import dataclass, field
from typing import Literal, Protocol, runtime_checkable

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


@dataclass(frozen=True)
class Pose:
    """A rigid placement in the world: position (m) and orientation quaternion (x, y, z, w)."""

    position: tuple[float, float, float] = (0.0, 0.0, 0.0)
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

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

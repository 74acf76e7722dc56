"""Primitive constraint surfaces with closed-form signed distances: plane, sphere, cylinder.

Each is a frozen dataclass with a ``pose`` (its local frame in the world); all formulas below
are in the local frame (x_l = Rᵀ(x − p)) and the world values follow by rigid motion (see
:class:`~ortho_gym.surfaces.base.LocalFrameSurface`). Lengths in metres, curvatures in 1/m.

``offset(d)`` returns an :class:`~ortho_gym.surfaces.offset.OffsetSurface`, which is exact for
these signed distances and keeps the base's chart (the same (u, v) names the point d above
``chart(u, v)``); a re-parametrised primitive (a sphere of radius R + d) would be exact too
but would measure u, v as arc length on the offset sphere instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ortho_gym.surfaces.base import (
    CollisionSpec,
    LocalFrameSurface,
    Pose,
    as_point,
    check_pair,
    check_pose,
    check_positive,
)
from ortho_gym.surfaces.compiled import DEGENERATE as _DEGENERATE
from ortho_gym.surfaces.compiled import cylinder_grad_hess, sphere_grad_hess
from ortho_gym.surfaces.offset import OffsetSurface
from ortho_gym.type_aliases import Mat3, Vec3


@dataclass(frozen=True)
class Plane(LocalFrameSurface):
    """The plane z_l = 0 with free space on the local +z side.

    φ(x) = z_l, ∇φ = R e_z, ∇²φ = 0, project = (x_l, y_l, 0), chart(u, v) = (u, v, 0) (an
    isometry). φ is defined on the whole (unbounded) plane; ``half_size`` only sizes the
    collision slab.

    Parameters
    ----------
    pose
        Local frame: origin on the plane, local z the outward normal.
    half_size
        Half extents (m) of the collision slab along local x and y.
    thickness
        Thickness (m) of the collision slab; its top face is z_l = 0.
    """

    pose: Pose
    half_size: tuple[float, float] = (0.3, 0.3)
    thickness: float = 0.02

    def __post_init__(self) -> None:
        check_pose(self.pose)
        object.__setattr__(self, "half_size", check_pair("half_size", self.half_size))
        object.__setattr__(self, "thickness", check_positive("thickness", self.thickness))

    @property
    def name(self) -> str:
        """``"plane"``."""
        return "plane"

    @property
    def offset_range(self) -> tuple[float, float]:
        """Every finite offset of a plane is exact."""
        return -math.inf, math.inf

    def _phi_local(self, xl: Vec3) -> float:
        return float(xl[2])

    def _grad_local(self, xl: Vec3) -> Vec3:
        return np.array([0.0, 0.0, 1.0])

    def _hess_local(self, xl: Vec3) -> Mat3:
        return np.zeros((3, 3))

    def _project_local(self, xl: Vec3) -> Vec3:
        return np.array([xl[0], xl[1], 0.0])

    def _chart_local(self, u: float, v: float) -> Vec3:
        return np.array([u, v, 0.0])

    def offset(self, distance: float) -> OffsetSurface:
        """The exact offset φ − distance (the plane moved by ``distance`` along its normal)."""
        return OffsetSurface(self, distance)

    def offset_collision(self, distance: float) -> CollisionSpec:
        """Box of half extents (hx, hy, t/2) centred at z_l = distance − t/2 (top face z_l = d)."""
        hx, hy = self.half_size
        t = self.thickness
        centre = Pose((0.0, 0.0, float(distance) - 0.5 * t))
        return CollisionSpec("box", self.pose.compose(centre), half_extents=(hx, hy, 0.5 * t))

    def collision(self) -> CollisionSpec:
        """A slab whose top face is the plane: ``offset_collision(0)``."""
        return self.offset_collision(0.0)


@dataclass(frozen=True)
class Sphere(LocalFrameSurface):
    """A sphere (dome) of radius R centred at the pose origin, tool outside.

    φ(x) = ‖x_l‖ − R, ∇φ = n = x_l/‖x_l‖, ∇²φ = (I − nnᵀ)/‖x_l‖, project = R n.

    Chart: azimuthal-equidistant coordinates around the local +z pole: ρ = hypot(u, v) is the
    geodesic distance from the pole and atan2(v, u) the azimuth, so with θ = ρ/R

        chart(u, v) = (R sin θ · u/ρ, R sin θ · v/ρ, R cos θ)

    and R sin θ/ρ = sinc(θ) is smooth at ρ = 0 (an isometry there). Valid for ρ < πR.

    Parameters
    ----------
    pose
        Local frame: origin at the centre; +z is the chart's pole.
    radius
        R (m), > 0.

    Notes
    -----
    At the centre the normal is undefined: ``grad``/``project`` use the +z pole and ``hess``
    raises ``ValueError``.
    """

    pose: Pose
    radius: float

    def __post_init__(self) -> None:
        check_pose(self.pose)
        object.__setattr__(self, "radius", check_positive("radius", self.radius))

    @property
    def name(self) -> str:
        """``"sphere"``."""
        return "sphere"

    @property
    def offset_range(self) -> tuple[float, float]:
        """Offsets d > −R are exact (the sphere of radius R + d)."""
        return -self.radius, math.inf

    def _normal(self, xl: Vec3) -> tuple[Vec3, float]:
        rho = float(np.linalg.norm(xl))
        if rho < _DEGENERATE:
            return np.array([0.0, 0.0, 1.0]), rho
        return xl / rho, rho

    def _phi_local(self, xl: Vec3) -> float:
        return float(np.linalg.norm(xl)) - self.radius

    def _grad_local(self, xl: Vec3) -> Vec3:
        return self._normal(xl)[0]

    def _hess_local(self, xl: Vec3) -> Mat3:
        return self._grad_hess_local(xl)[1]

    def _grad_hess_local(self, xl: Vec3) -> tuple[Vec3, Mat3]:
        n, rho = self._normal(xl)
        if rho < _DEGENERATE:
            raise ValueError(f"hess is undefined at the sphere's centre (point {xl!r} local)")
        return n, (np.eye(3) - np.outer(n, n)) / rho

    def grad_hess(self, x: Vec3) -> tuple[Vec3, Mat3]:
        """(∇φ, ∇²φ) at ``x`` in one compiled kernel, equal to (``grad(x)``, ``hess(x)``)."""
        grad, hess, rho = sphere_grad_hess(self._rotation, self._origin, as_point(x))
        if rho < _DEGENERATE:
            return super().grad_hess(x)  # raises the error of hess at the centre
        return grad, hess

    def _project_local(self, xl: Vec3) -> Vec3:
        return self.radius * self._normal(xl)[0]

    def _chart_local(self, u: float, v: float) -> Vec3:
        r = self.radius
        theta = math.hypot(u, v) / r
        s = float(np.sinc(theta / math.pi))  # R sin(θ)/ρ = sin(θ)/θ, smooth at ρ = 0
        return np.array([s * u, s * v, r * math.cos(theta)])

    def offset(self, distance: float) -> OffsetSurface:
        """The exact offset φ − distance (a sphere of radius R + distance), distance > −R."""
        return OffsetSurface(self, distance)

    def offset_collision(self, distance: float) -> CollisionSpec:
        """Sphere of radius R + distance at the pose."""
        return CollisionSpec(
            "sphere",
            self.pose,
            radius=check_positive("radius + offset distance", self.radius + distance),
        )

    def collision(self) -> CollisionSpec:
        """Sphere of radius R at the pose."""
        return self.offset_collision(0.0)


@dataclass(frozen=True)
class Cylinder(LocalFrameSurface):
    """A cylinder (pipe) of radius R about the local z axis, tool outside.

    With x_⊥ = (x_l, y_l, 0) and ρ = ‖x_⊥‖: φ(x) = ρ − R, ∇φ = n = x_⊥/ρ,
    ∇²φ = (I − nnᵀ − e_z e_zᵀ)/ρ, project = (R n_x, R n_y, z_l). φ treats the cylinder as
    infinitely long; ``length`` sizes the collision body.

    Chart: u is arc length around the circumference from the local +x direction
    (angle u/R, counter-clockwise about +z), v the position along the axis:
    chart(u, v) = (R cos(u/R), R sin(u/R), v), an isometry.

    Parameters
    ----------
    pose
        Local frame: origin at the midpoint of the axis, local z along the axis.
    radius
        R (m), > 0.
    length
        Length (m) of the collision cylinder, centred on the origin, > 0.

    Notes
    -----
    On the axis the normal is undefined: ``grad``/``project`` use the +x direction and
    ``hess`` raises ``ValueError``.
    """

    pose: Pose
    radius: float
    length: float

    def __post_init__(self) -> None:
        check_pose(self.pose)
        object.__setattr__(self, "radius", check_positive("radius", self.radius))
        object.__setattr__(self, "length", check_positive("length", self.length))

    @property
    def name(self) -> str:
        """``"cylinder"``."""
        return "cylinder"

    @property
    def offset_range(self) -> tuple[float, float]:
        """Offsets d > −R are exact (the cylinder of radius R + d)."""
        return -self.radius, math.inf

    def _normal(self, xl: Vec3) -> tuple[Vec3, float]:
        rho = math.hypot(float(xl[0]), float(xl[1]))
        if rho < _DEGENERATE:
            return np.array([1.0, 0.0, 0.0]), rho
        return np.array([xl[0] / rho, xl[1] / rho, 0.0]), rho

    def _phi_local(self, xl: Vec3) -> float:
        return math.hypot(float(xl[0]), float(xl[1])) - self.radius

    def _grad_local(self, xl: Vec3) -> Vec3:
        return self._normal(xl)[0]

    def _hess_local(self, xl: Vec3) -> Mat3:
        return self._grad_hess_local(xl)[1]

    def _grad_hess_local(self, xl: Vec3) -> tuple[Vec3, Mat3]:
        n, rho = self._normal(xl)
        if rho < _DEGENERATE:
            raise ValueError(f"hess is undefined on the cylinder's axis (point {xl!r} local)")
        return n, (np.diag([1.0, 1.0, 0.0]) - np.outer(n, n)) / rho

    def grad_hess(self, x: Vec3) -> tuple[Vec3, Mat3]:
        """(∇φ, ∇²φ) at ``x`` (one conversion, a compiled kernel), equal to ``grad``, ``hess``."""
        xl = self._local(x)
        rho = math.hypot(float(xl[0]), float(xl[1]))
        if rho < _DEGENERATE:
            return super().grad_hess(x)  # raises the error of hess on the axis
        return cylinder_grad_hess(self._rotation, xl, rho)

    def _project_local(self, xl: Vec3) -> Vec3:
        n, _ = self._normal(xl)
        return np.array([self.radius * n[0], self.radius * n[1], xl[2]])

    def _chart_local(self, u: float, v: float) -> Vec3:
        r = self.radius
        return np.array([r * math.cos(u / r), r * math.sin(u / r), v])

    def _tangent_hint_local(self, xl: Vec3, normal: Vec3) -> Vec3:
        # Circumferential direction e_θ = e_z × n (the chart's ∂/∂u); t2 is then the axis.
        return np.array([-normal[1], normal[0], 0.0])

    def offset(self, distance: float) -> OffsetSurface:
        """The exact offset φ − distance (a cylinder of radius R + distance), distance > −R."""
        return OffsetSurface(self, distance)

    def offset_collision(self, distance: float) -> CollisionSpec:
        """Cylinder of radius R + distance and height ``length`` at the pose."""
        radius = check_positive("radius + offset distance", self.radius + distance)
        return CollisionSpec("cylinder", self.pose, radius=radius, height=self.length)

    def collision(self) -> CollisionSpec:
        """Cylinder of radius R and height ``length`` at the pose (axis along local z)."""
        return self.offset_collision(0.0)


def sphere_of(surface: object) -> tuple[np.ndarray, Vec3] | None:
    """(R, p) of the sphere whose (offset) surface ``surface`` is, else None.

    ∇φ of an offset surface is its base's: a compiled law computes a sphere's ∇φ, ∇²φ with
    :func:`ortho_gym.surfaces.compiled.sphere_grad_hess` (the sphere's own arithmetic) from these.
    """
    base = surface
    while type(base) is OffsetSurface:
        base = base.base
    if type(base) is not Sphere:
        return None
    return (
        np.ascontiguousarray(base.pose.rotation, dtype=float),
        np.ascontiguousarray(base.pose.position, dtype=float),
    )


def constant_grad_hess(surface: object) -> tuple[Vec3, Mat3] | None:
    """(∇φ, ∇²φ) of a surface where they do not depend on x (a plane, or its offset), as its
    ``grad_hess`` gives them at every finite x (bit for bit: R e_z and R 0 Rᵀ), else None."""
    base = surface
    while type(base) is OffsetSurface:
        base = base.base
    if type(base) is not Plane:
        return None
    grad, hess = base.grad_hess(np.asarray(base.pose.position, dtype=float))
    return np.array(grad, dtype=float), np.array(hess, dtype=float)

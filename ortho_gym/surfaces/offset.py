"""Exact offset of a signed-distance surface: φ_d(x) = φ(x) − d.

Because φ is a signed distance (‖∇φ‖ = 1), the level set φ = d is the surface moved by d along
its unit normal n: the locus of the centre of a tool tip of radius d rolling on the surface.
Gradient and Hessian are those of the base; the closest point and the chart move along n:

* ``project(x) = p + d·n(p)`` with p = base.project(x);
* ``chart(u, v) = c + d·n(c)`` with c = base.chart(u, v), so the same (u, v) names the tool-centre
  point above the contact point ``base.chart(u, v)`` (u, v keep the base's arc-length units).

Offsets are exact only while |d| stays below the base's reach (e.g. d > −R for a sphere of
radius R, |d| < 1/κ_max for the panel); surfaces that know their range expose
``offset_range`` and the constructor checks it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ortho_gym.surfaces.base import (
    CollisionSpec,
    Pose,
    Surface,
    check_finite,
    check_pose,
    grad_hess,
    tangent_basis,
)
from ortho_gym.type_aliases import Mat3, Vec3


@dataclass(frozen=True)
class OffsetSurface:
    """The surface ``base`` offset by ``distance`` (m) along its normal: φ(x) − distance = 0.

    Parameters
    ----------
    base
        Any :class:`~ortho_gym.surfaces.base.Surface` whose φ is a signed distance.
    distance
        Offset d in metres (> 0: into free space, e.g. the tool-tip radius r). Must lie in the
        open interval ``base.offset_range`` when the base defines one.

    Notes
    -----
    ``pose`` is the base's pose (there is no separate field); ``with_pose`` moves the base.
    ``collision()`` returns the collision body of the *offset* geometry (boundary φ = d), built
    by the base's ``offset_collision(d)`` (sphere/cylinder radius R + d, plane slab moved by d,
    panel mesh vertices moved by d·n); it raises ``NotImplementedError`` for a base without
    that method. The physical body in a scene is normally ``base.collision()``.
    """

    base: Surface
    distance: float

    def __post_init__(self) -> None:
        if not isinstance(self.base, Surface):
            raise ValueError(f"base must implement the Surface protocol, got {self.base!r}")
        d = check_finite("distance", self.distance)
        lo, hi = offset_range(self.base)
        if not lo < d < hi:
            raise ValueError(
                f"offset distance {d!r} m is outside the valid open interval ({lo}, {hi}) "
                f"of surface {self.base.name!r}"
            )
        object.__setattr__(self, "distance", d)

    @property
    def name(self) -> str:
        """``f"{base.name}+offset"``."""
        return f"{self.base.name}+offset"

    @property
    def pose(self) -> Pose:
        """The base's pose."""
        return self.base.pose

    @property
    def offset_range(self) -> tuple[float, float]:
        """Open interval of further offsets that stay exact: the base's, shifted by −d."""
        lo, hi = offset_range(self.base)
        return lo - self.distance, hi - self.distance

    def phi(self, x: Vec3) -> float:
        """φ_d(x) = φ(x) − d (m)."""
        return self.base.phi(x) - self.distance

    def grad(self, x: Vec3) -> Vec3:
        """∇φ_d = ∇φ (unit)."""
        return self.base.grad(x)

    def hess(self, x: Vec3) -> Mat3:
        """∇²φ_d = ∇²φ (1/m)."""
        return self.base.hess(x)

    @property
    def grad_hess_base(self) -> Surface:
        """The surface whose (∇φ, ∇²φ) this one's equal (its base; see ``grad_hess_function``)."""
        return self.base

    def grad_hess(self, x: Vec3) -> tuple[Vec3, Mat3]:
        """(∇φ_d, ∇²φ_d) = the base's, from one conversion when the base has ``grad_hess``."""
        return grad_hess(self.base, x)

    def project(self, x: Vec3) -> Vec3:
        """Closest point on φ = d: p + d·n(p), p = base.project(x)."""
        p = self.base.project(x)
        return p + self.distance * self.base.grad(p)

    def chart(self, u: float, v: float) -> Vec3:
        """c + d·n(c) with c = base.chart(u, v): the point at height d above the base's."""
        c = self.base.chart(u, v)
        return c + self.distance * self.base.grad(c)

    def offset(self, distance: float) -> OffsetSurface:
        """The base offset by ``self.distance + distance`` (offsets compose additively)."""
        return OffsetSurface(self.base, self.distance + check_finite("distance", distance))

    def with_pose(self, pose: Pose) -> OffsetSurface:
        """The same offset of the base placed at ``pose``."""
        return OffsetSurface(self.base.with_pose(check_pose(pose)), self.distance)

    def tangent_basis(self, x: Vec3) -> tuple[Vec3, Vec3]:
        """The base's tangent basis (the offset has the same normal field)."""
        return tangent_basis(self.base, x)

    def offset_collision(self, distance: float) -> CollisionSpec:
        """Collision body of this surface offset by a further ``distance`` (m)."""
        return _base_offset_collision(self.base, self.distance + distance)

    def collision(self) -> CollisionSpec:
        """Collision body whose boundary is φ = d (see the class notes)."""
        return _base_offset_collision(self.base, self.distance)


def offset_range(surface: Surface) -> tuple[float, float]:
    """The open interval of offsets d for which φ − d is exact; (−∞, ∞) if unknown."""
    rng = getattr(surface, "offset_range", None)
    if rng is None:
        return -math.inf, math.inf
    lo, hi = rng
    return float(lo), float(hi)


def _base_offset_collision(base: Surface, distance: float) -> CollisionSpec:
    build = getattr(base, "offset_collision", None)
    if not callable(build):
        raise NotImplementedError(
            f"surface {base.name!r} has no offset_collision(distance); cannot build the "
            "collision body of its offset (use base.collision() for the physical body)"
        )
    spec = build(distance)
    if not isinstance(spec, CollisionSpec):
        raise TypeError(f"{base.name!r}.offset_collision returned {spec!r}, not a CollisionSpec")
    return spec

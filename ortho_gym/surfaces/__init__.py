"""Constraint surfaces φ(x) = 0 with exact signed distances, charts and collision bodies.

See :mod:`ortho_gym.surfaces.base` for the conventions (φ > 0 in free space, ‖∇φ‖ = 1).
"""

from ortho_gym.surfaces.base import (
    CollisionSpec,
    LocalFrameSurface,
    Pose,
    Surface,
    grad_hess,
    quaternion_from_rotation,
    tangent_basis,
)
from ortho_gym.surfaces.offset import OffsetSurface, offset_range
from ortho_gym.surfaces.panel import Panel
from ortho_gym.surfaces.primitives import Cylinder, Plane, Sphere
from ortho_gym.surfaces.registry import SURFACE_NAMES, make_surface

__all__ = [
    "SURFACE_NAMES",
    "CollisionSpec",
    "Cylinder",
    "LocalFrameSurface",
    "OffsetSurface",
    "Panel",
    "Plane",
    "Pose",
    "Sphere",
    "Surface",
    "grad_hess",
    "make_surface",
    "offset_range",
    "quaternion_from_rotation",
    "tangent_basis",
]

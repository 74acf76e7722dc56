"""Surfaces packed for the compiled kernels of :mod:`ortho_gym.surfaces.compiled`.

:func:`proxy_description` gives the (6, 3) array that :func:`~.compiled.tangent_plane_pose`
and :func:`~.compiled.surface_grad_hess` read (rows: the pose's rotation R, its origin, the
kind with the proxy depth and the radius or amplitude, the panel's wavenumbers);
:func:`law_surface` what a compiled control law takes for its tip surface.
"""

from __future__ import annotations

import numpy as np

from ortho_gym.surfaces.base import Surface
from ortho_gym.surfaces.compiled import (
    CYLINDER,
    HYPOT_MATCHES,
    ORIGIN,
    PANEL,
    PLANE,
    SHAPE,
    SPHERE,
    WAVENUMBERS,
)
from ortho_gym.surfaces.offset import OffsetSurface
from ortho_gym.surfaces.panel import Panel
from ortho_gym.surfaces.primitives import Cylinder, Plane, Sphere, constant_grad_hess
from ortho_gym.type_aliases import Array, Mat3, Vec3


def proxy_description(surface: Surface, depth: float) -> Array | None:
    """The (6, 3) description of ``surface`` for the kernels of :mod:`.compiled` (see
    :data:`~.compiled.ORIGIN` for the rows) with the proxy box's half depth ``depth`` (m),
    or None when the kernels do not compute this surface's methods (another class, a
    subclass that may override them, or a Python whose ``math.hypot`` they do not
    reproduce)."""
    kind = type(surface)
    if kind not in (Plane, Sphere, Cylinder, Panel):
        return None
    if kind is Cylinder and not HYPOT_MATCHES:  # (the panel's Newton is the kernel's own)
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


def law_surface(surface: object) -> tuple[Array, Vec3, Mat3] | None:
    """(description, ∇φ, ∇²φ) of a controller's tip surface for a compiled control law: a
    plane's (or its offset's) constant ∇φ, ∇²φ with an empty (0, 3) description
    (:func:`~.primitives.constant_grad_hess`); for a sphere, a cylinder or a panel (or its
    offset, whose ∇φ, ∇²φ are its base's) the base's description, the law computing ∇φ, ∇²φ
    at every x (:func:`~.compiled.surface_grad_hess`; placeholders here); None for any other
    surface (its ∇φ, ∇²φ come from its Python methods every tick)."""
    constant = constant_grad_hess(surface)
    if constant is not None:
        return (np.zeros((0, 3)), *constant)
    base = surface
    while type(base) is OffsetSurface:
        base = base.base
    description = proxy_description(base, 0.0)  # type: ignore[arg-type]
    if description is None:
        return None
    return description, np.zeros(3), np.zeros((3, 3))

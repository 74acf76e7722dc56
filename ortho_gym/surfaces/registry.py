"""Named default surfaces: :func:`make_surface` and :data:`SURFACE_NAMES`.

The defaults are sized for a table-top arm (plane 0.6 × 0.6 m, sphere R = 0.25 m, cylinder
R = 0.08 m × 0.6 m, the default :class:`~ortho_gym.surfaces.panel.Panel`). Their placement
relative to each robot is chosen by the tasks; here the default pose is the identity.
"""

from __future__ import annotations

from ortho_gym.surfaces.base import Pose, Surface, check_pose
from ortho_gym.surfaces.panel import Panel
from ortho_gym.surfaces.primitives import Cylinder, Plane, Sphere

#: Names accepted by :func:`make_surface`.
SURFACE_NAMES: tuple[str, ...] = ("plane", "sphere", "cylinder", "panel")


def make_surface(name: str, pose: Pose | None = None) -> Surface:
    """The default surface called ``name``, placed at ``pose`` (identity if ``None``).

    Parameters
    ----------
    name
        One of :data:`SURFACE_NAMES`.
    pose
        Placement of the surface's local frame in the world.

    Raises
    ------
    ValueError
        For an unknown ``name`` (the message lists :data:`SURFACE_NAMES`) or a bad ``pose``.
    """
    placed = Pose() if pose is None else check_pose(pose)
    if name == "plane":
        return Plane(placed, half_size=(0.3, 0.3), thickness=0.02)
    if name == "sphere":
        return Sphere(placed, radius=0.25)
    if name == "cylinder":
        return Cylinder(placed, radius=0.08, length=0.6)
    if name == "panel":
        return Panel(placed)
    raise ValueError(f"unknown surface name {name!r}; valid names are {SURFACE_NAMES}")

"""The simulation layer: the only part of ortho-gym that imports pybullet.

:class:`World` owns one PyBullet client with one robot and one surface; configuration and
plant perturbations are the frozen dataclasses :class:`WorldConfig` and
:class:`Perturbations`; :func:`create_body` builds a PyBullet body from a surface's
:class:`~ortho_gym.surfaces.base.CollisionSpec`.

Importing this package imports pybullet without its build-time banner (:mod:`._quiet_import`).
"""

from ortho_gym.sim import _quiet_import  # noqa: F401  (first: pybullet without its banner)
from ortho_gym.sim.collision import BODY_KINDS, create_body
from ortho_gym.sim.config import CONTACT_GEOMETRIES, RENDER_MODES, Perturbations, WorldConfig
from ortho_gym.sim.world import ContactReading, World

__all__ = [
    "BODY_KINDS",
    "CONTACT_GEOMETRIES",
    "RENDER_MODES",
    "ContactReading",
    "Perturbations",
    "World",
    "WorldConfig",
    "create_body",
]

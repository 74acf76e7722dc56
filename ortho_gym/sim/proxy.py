"""The tangent-plane contact proxy placed from compiled code (one tick's commands).

Before a physics tick the world puts the proxy box on the tangent plane of the true surface at
the point closest to the tool tip (:class:`~ortho_gym.sim.world.World`, ``contact_geometry=
"tangent_plane"``): it reads the tip's position (``getLinkState`` with the forward
kinematics), computes the box's pose from the surface and moves the box
(``resetBasePositionAndOrientation``). :func:`place_proxy` sends the same two commands
through PyBullet's C API (:mod:`.bullet_capi`) with the pose of
:func:`~ortho_gym.surfaces.compiled.tangent_plane_pose`, which is the surfaces' Python
arithmetic bit for bit, so the server receives the same values as from the Python placement.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ortho_gym.sim.bullet_capi import read_link_frame_position, reset_base_pose
from ortho_gym.surfaces.linked import linked_tangent_plane_pose
from ortho_gym.type_aliases import Array

_JIT = {"cache": True, "error_model": "numpy", "nogil": True}

#: Where the box goes when there is no tangent plane (m below the world origin).
FAR_AWAY = 1.0e3


@njit(**_JIT)
def place_proxy(
    handle: int, robot: int, tool: int, box: int, description: Array, scratch: Array
) -> bool:
    """Put the proxy ``box`` on the tangent plane (the surface ``description`` of
    :func:`~ortho_gym.surfaces.description.proxy_description`) at the point closest to the
    frame of link ``tool`` of ``robot``, or :data:`FAR_AWAY` when there is none; ``scratch``
    holds one ``b3LinkState``. False if the server did not answer."""
    tip, position, quaternion = np.empty(3), np.empty(3), np.empty(4)
    if not read_link_frame_position(handle, robot, tool, scratch, tip):
        return False
    if not linked_tangent_plane_pose(description, tip, position, quaternion):
        position[0], position[1], position[2] = 0.0, 0.0, -FAR_AWAY
        quaternion[0], quaternion[1], quaternion[2], quaternion[3] = 0.0, 0.0, 0.0, 1.0
    return reset_base_pose(handle, box, position, quaternion)

"""The registered suite under the ``OrthoGym/`` namespace.

Each id is :class:`~ortho_gym.envs.contact_env.ContactEnv` with task defaults; every argument of
``ContactEnv`` can still be overridden through ``gymnasium.make(id, ...)``. No
``max_episode_steps`` is registered: the episode is truncated by the environment itself when
the task's time is over, so a ``duration`` override changes the episode length consistently.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym

from ortho_gym.reference.force import ConstantForce, PenForce
from ortho_gym.reference.paths import LissajousPath, PolylinePath, RasterPath, SpiralPath
from ortho_gym.reference.text import TextPath

from .placement import Placement

ENTRY_POINT = "ortho_gym.envs.contact_env:ContactEnv"

#: The version every id carries (``OrthoGym/<Name>-v<ENV_VERSION>``): all ids move together,
#: with a line in :class:`~ortho_gym.envs.contact_env.ContactEnv`'s version history.
ENV_VERSION = 2


def env_id(name: str) -> str:
    """The registered id of the task ``name``, e.g. ``OrthoGym/PolishSphere-v2``."""
    return f"OrthoGym/{name}-v{ENV_VERSION}"


_TILT = math.radians(20.0)

#: Default arguments of every registered id.
SUITE: dict[str, dict[str, Any]] = {
    env_id("PlanarCircle"): {
        "robot": "planar2",
        "surface": "cylinder",
        "path": PolylinePath(points=((-0.06, 0.0), (0.06, 0.0))),
        "force": ConstantForce(value=10.0),
        "duration": 4.0,
        "placement": Placement(normal=(0.0, 0.0, 1.0), u_direction=(1.0, 0.0, 0.0)),
    },
    env_id("PolishPlane"): {
        "robot": "iiwa7",
        "surface": "plane",
        "path": RasterPath(width=0.12, height=0.08, spacing=0.02),
        "force": ConstantForce(value=10.0),
        "duration": 10.0,
    },
    env_id("PolishSphere"): {
        "robot": "iiwa7",
        "surface": "sphere",
        "path": SpiralPath(r_start=0.01, r_end=0.05, turns=2.0),
        "force": ConstantForce(value=10.0),
        "duration": 8.0,
    },
    env_id("GrindCylinder"): {
        "robot": "iiwa7",
        "surface": "cylinder",
        "path": PolylinePath(points=((-0.04, -0.08), (0.04, 0.08))),
        "force": ConstantForce(value=10.0),
        "duration": 5.0,
        "placement": Placement(normal=(0.0, 0.0, 1.0), u_direction=(1.0, 0.0, 0.0)),
    },
    env_id("PolishPanel"): {
        "robot": "iiwa7",
        "surface": "panel",
        "path": LissajousPath(amplitude=(0.06, 0.04), frequency=(1, 2)),
        "force": ConstantForce(value=10.0),
        "duration": 8.0,
    },
    env_id("WriteBoard"): {
        "robot": "panda",
        "surface": "plane",
        "path": TextPath(text="ortho", height=0.04),
        "force": PenForce(pressure=8.0, connect=2.0),
        "duration": 10.0,
        "placement": Placement(
            normal=(-math.sin(_TILT), 0.0, math.cos(_TILT)), u_direction=(0.0, 1.0, 0.0)
        ),
    },
    env_id("Contact"): {},
}

#: The registered ids.
ENV_IDS: tuple[str, ...] = tuple(SUITE)


def register_envs() -> None:
    """Register every id of :data:`SUITE` (idempotent)."""
    for env_id, kwargs in SUITE.items():
        if env_id in gym.registry:
            continue
        gym.register(id=env_id, entry_point=ENTRY_POINT, kwargs=dict(kwargs))

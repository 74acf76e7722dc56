"""The registered suite under the ``OrthoGym/`` namespace.

Each id is :class:`~ortho_gym.envs.contact_env.ContactEnv` with task defaults; every argument of
``ContactEnv`` can still be overridden through ``gymnasium.make(id, ...)``.

No ``max_episode_steps`` is registered (``gymnasium.spec(id).max_episode_steps`` is ``None``):
the environment truncates itself when the task's time is over, after ⌈duration·policy_rate⌉
steps. A registered value would be wrapped by ``gymnasium.make`` as ``TimeLimit`` whatever
the keyword arguments: ``PolishSphere`` registered at 400 steps (8 s at 50 Hz) and made with
``duration=16`` or ``policy_rate=100`` would be cut at 400 steps, half the episode, with no
``info["metrics"]``. The instance's ``env.spec.max_episode_steps`` is its own length instead
(``ContactEnv.spec``), which is what ``TimeAwareObservation`` and sb3-contrib's
``TimeFeatureWrapper`` read; ``gymnasium.make(id, max_episode_steps=n)`` still adds a
``TimeLimit`` of ``n`` steps, and the episode ends at whichever comes first.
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

#: What each registered id's task is, in the words of its documentation page (Markdown; the
#: surface, the path, the force profile, the length; every other argument is ContactEnv's).
DESCRIPTIONS: dict[str, str] = {
    env_id("PlanarCircle"): (
        "The two-joint planar arm of the paper presses its tool on a circular wall (a cylinder "
        "of radius 0.08 m, its axis normal to the arm's vertical plane) and slides it 12 cm "
        "along an arc of the wall, a straight segment of the wall's chart, with a constant 10 N "
        "normal force "
        "(reached by a 0.3 s smooth rise from 0), in 4 s. The path turns the contact normal by "
        "±43°, so the force's direction in joint space changes all along it."
    ),
    env_id("PolishPlane"): (
        "A KUKA iiwa 7 polishes a flat plate: a raster path (back-and-forth lines 2 cm apart "
        "over a 12 cm × 8 cm patch) pressed with a constant 10 N normal force (0.3 s smooth "
        "rise), in 10 s. The corners of the raster are the hard part of the tracking."
    ),
    env_id("PolishSphere"): (
        "A KUKA iiwa 7 polishes a dome (a sphere of radius 0.25 m): a two-turn spiral from 1 cm "
        "to 5 cm around the pole, pressed with a constant 10 N normal force (0.3 s smooth "
        "rise), in 8 s. The surface curves in every direction, so the normal turns along the "
        "whole path."
    ),
    env_id("GrindCylinder"): (
        "A KUKA iiwa 7 grinds the top of a pipe (a cylinder of radius 0.08 m lying "
        "horizontally): a *helical* segment, straight in the pipe's unrolled chart, 8 cm around "
        "the circumference while it advances 16 cm along the axis, pressed with a constant "
        "10 N normal force (0.3 s smooth rise), in 5 s."
    ),
    env_id("PolishPanel"): (
        "A KUKA iiwa 7 polishes a freeform panel z = a sin(kx) cos(ky) (a = 2 cm, wavelength "
        "30 cm, tilted): a Lissajous path "
        "(amplitudes 6 cm and 4 cm, frequencies 1 and 2) pressed with a constant 10 N normal "
        "force (0.3 s smooth rise), in 8 s. Both curvatures of the surface change sign along "
        "the path."
    ),
    env_id("WriteBoard"): (
        "A Franka Panda writes the word *ortho* (a Hershey script, letters 4 cm high) on a "
        "board tilted 20° from the horizontal, in 10 s. The force follows the pen: 8 N of pen "
        "pressure while a stroke is drawn, 2 N on the connecting moves between strokes (the "
        "pen signal is in the observation), with a 0.3 s smooth rise at the start."
    ),
    env_id("Contact"): (
        "The general env: no task arguments are registered, so `robot`, `surface`, `path` and "
        "`force` are yours to give (names or objects), with every other argument of the "
        "manual. Without arguments: the iiwa 7 on a dome of radius 0.25 m, a three-turn spiral "
        "from 1 cm to 6 cm, a constant 10 N (0.3 s smooth rise), 8 s."
    ),
}

#: The registered ids.
ENV_IDS: tuple[str, ...] = tuple(SUITE)


def register_envs() -> None:
    """Register every id of :data:`SUITE` (idempotent)."""
    for env_id, kwargs in SUITE.items():
        if env_id in gym.registry:
            continue
        gym.register(id=env_id, entry_point=ENTRY_POINT, kwargs=dict(kwargs))

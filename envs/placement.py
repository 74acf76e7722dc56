"""Where a named surface goes relative to the robot's home tool tip (a light module).

It is its own module so that the registered ids' defaults (:mod:`.registration`) can name a
placement without importing the surfaces, the robot models or scipy: ``import ortho_gym``
stays fast enough for ``ortho-gym --help``. :func:`~ortho_gym.envs.tasks.place_surface` applies it.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Placement:
    """Where a named surface goes relative to the robot's home tool-tip position.

    normal: world direction of the surface normal at the chart origin.
    u_direction: world direction of the chart's u axis there (made orthogonal to ``normal``).
    shift: world offset (m) of the chart origin from the contact point under the home tip.
    """

    normal: tuple[float, float, float] = (0.0, 0.0, 1.0)
    u_direction: tuple[float, float, float] = (1.0, 0.0, 0.0)
    shift: tuple[float, float, float] = (0.0, 0.0, 0.0)


__all__ = ["Placement"]

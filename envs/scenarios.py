"""Named perturbation scenarios: situations where the analytic controllers' assumptions break.

A scenario is a set of plant perturbations (the controllers always see the nominal model and
surface). ``gymnasium.make(id, scenario="coulomb_friction")`` selects one; any perturbation
argument given explicitly overrides the scenario's value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from .plants import FAMILIES, FAMILY_NAMES


@dataclass(frozen=True)
class Scenario:
    """Plant perturbations; ``None`` leaves a quantity at its nominal value.

    lateral_friction: Coulomb μ between tip and surface (the paper models viscous friction
        only). payload_mass: unknown mass at the tool (kg). inertia_scale: factor on every
        link's mass and inertia. surface_offset (m, out along the surface normal at the
        task's contact point) and surface_tilt (rad about the surface frame's local x, then y):
        the true surface against the one the controllers know (the env manual defines both:
        :class:`~ortho_gym.envs.contact_env.ContactEnv`, and
        :meth:`~ortho_gym.sim.config.Perturbations.anchored`).
    force_noise_std, force_bias: force-sensor noise and bias (N). actuation_delay: ticks
        between a torque command and its application. torque_limit_fraction: joint torques
        clipped at this fraction of each joint's effort limit.
    """

    name: str
    description: str
    lateral_friction: float | None = None
    payload_mass: float | None = None
    inertia_scale: float | None = None
    surface_offset: float | None = None
    surface_tilt: tuple[float, float] | None = None
    force_noise_std: float | None = None
    force_bias: float | None = None
    actuation_delay: int | None = None
    torque_limit_fraction: float | None = None

    def value(self, name: str) -> object:
        """The scenario's value of perturbation ``name`` (``None`` when it leaves it alone)."""
        return getattr(self, name)


SCENARIOS: dict[str, Scenario] = {
    s.name: s
    for s in (
        Scenario("nominal", "the plant is the model the controllers know"),
        Scenario(
            "coulomb_friction",
            "Coulomb friction μ = 0.3 between tip and surface (not in the paper's model)",
            lateral_friction=0.3,
        ),
        Scenario(
            "surface_pose_error",
            "the true surface 3 mm lower along its normal and tilted 3° about its x axis",
            surface_offset=-0.003,
            surface_tilt=(math.radians(3.0), 0.0),
        ),
        Scenario("payload", "an unknown 1.5 kg payload at the tool", payload_mass=1.5),
        Scenario(
            "sensor_noise",
            "force sensor with 0.5 N white noise and a 1 N bias",
            force_noise_std=0.5,
            force_bias=1.0,
        ),
        Scenario("actuation_delay", "torques applied 5 ticks (5 ms) late", actuation_delay=5),
        Scenario(
            "torque_limits",
            "joint torques clipped at 15% of the effort limits",
            torque_limit_fraction=0.15,
        ),
    )
}

#: Names of the fixed scenarios.
FIXED_SCENARIO_NAMES: tuple[str, ...] = tuple(SCENARIOS)
#: Names accepted by the ``scenario`` argument: the fixed scenarios, then the randomized
#: plant families of :mod:`ortho_gym.envs.plants`.
SCENARIO_NAMES: tuple[str, ...] = (*FIXED_SCENARIO_NAMES, *FAMILY_NAMES)

#: The perturbation fields a scenario may set.
PERTURBATION_FIELDS: tuple[str, ...] = tuple(
    f.name for f in fields(Scenario) if f.name not in ("name", "description")
)


def get_scenario(name: str) -> Scenario:
    """The scenario ``name``; ``ValueError`` listing :data:`SCENARIO_NAMES` otherwise.

    A randomized family gives a scenario that fixes nothing (its draws are made per reset).
    """
    if isinstance(name, str) and name in FAMILIES:
        return Scenario(name, FAMILIES[name].description)
    if not isinstance(name, str) or name not in SCENARIOS:
        raise ValueError(f"unknown scenario {name!r}; valid scenarios: {', '.join(SCENARIO_NAMES)}")
    return SCENARIOS[name]

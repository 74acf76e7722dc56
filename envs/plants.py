"""Randomized plants: scenario families whose perturbation is drawn anew at every reset.

A family declares a range [low, high] per perturbation; ``gymnasium.make(id,
scenario="payload_random")`` draws each from the env's ``np_random`` at every ``reset()``
(uniformly; the actuation delay as a whole number of ticks from a range of two integers,
both ends included, its top shorter than the episode), so the
plant of episode ``reset(seed=s)`` is reproducible from ``s``. ``plant_ranges={"payload_mass":
(0.5, 3.0)}`` overrides a family's ranges (only for quantities the family draws); an explicit
perturbation argument (``payload_mass=1.0``) fixes that quantity instead. The sample is in
``info["plant"]`` and in every episode row of ``ortho-gym evaluate``. The controllers always
get the nominal model and surface.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .arguments import is_real

#: Quantities a family may draw, in the order they are drawn, and their units.
RANDOM_QUANTITIES: dict[str, str] = {
    "payload_mass": "kg",
    "inertia_scale": "factor",
    "lateral_friction": "Coulomb μ",
    "surface_offset": "m",
    "surface_tilt_x": "rad",
    "surface_tilt_y": "rad",
    "force_noise_std": "N",
    "force_bias": "N",
    "actuation_delay": "ticks",
    "torque_limit_fraction": "of the effort limits",
}


#: Quantities drawn as whole numbers (their ranges are two integers, both ends included).
INTEGER_QUANTITIES: frozenset[str] = frozenset({"actuation_delay"})


@dataclass(frozen=True)
class PlantFamily:
    """A named family: what it draws and from which ranges (``RANDOM_QUANTITIES`` units)."""

    name: str
    description: str
    ranges: Mapping[str, tuple[float, float]] = field(default_factory=dict)


FAMILIES: dict[str, PlantFamily] = {
    f.name: f
    for f in (
        PlantFamily(
            "payload_random", "an unknown payload of 0.5–2.5 kg", {"payload_mass": (0.5, 2.5)}
        ),
        PlantFamily(
            "inertia_random",
            "every link's mass and inertia scaled by 0.8–1.3",
            {"inertia_scale": (0.8, 1.3)},
        ),
        PlantFamily(
            "friction_random",
            "Coulomb friction μ of 0.1–0.5 between tip and surface",
            {"lateral_friction": (0.1, 0.5)},
        ),
        PlantFamily(
            "surface_pose_random",
            "the true surface shifted ±3 mm along its normal and tilted ±3° about x and y",
            {
                "surface_offset": (-0.003, 0.003),
                "surface_tilt_x": (-math.radians(3.0), math.radians(3.0)),
                "surface_tilt_y": (-math.radians(3.0), math.radians(3.0)),
            },
        ),
        PlantFamily(
            "sensor_random",
            "force-sensor noise 0.1–1 N and bias −1–1 N",
            {"force_noise_std": (0.1, 1.0), "force_bias": (-1.0, 1.0)},
        ),
        PlantFamily("delay_random", "torques applied 0–5 ticks late", {"actuation_delay": (0, 5)}),
        PlantFamily(
            "torque_limits_random",
            "joint torques clipped at 10–30% of the effort limits",
            {"torque_limit_fraction": (0.1, 0.3)},
        ),
    )
}

#: Names of the randomized families (accepted by the ``scenario`` argument).
FAMILY_NAMES: tuple[str, ...] = tuple(FAMILIES)


def family_ranges(
    family: PlantFamily, overrides: Mapping[str, object] | None, fixed: set[str]
) -> dict[str, tuple[float, float]]:
    """The ranges a family draws: its own, ``overrides`` applied, ``fixed`` quantities left out.

    ``ValueError`` naming the entry for a quantity the family does not draw, a range that is
    not two finite numbers, or one with low > high.
    """
    ranges = dict(family.ranges)
    for name, value in dict(overrides or {}).items():
        if name not in ranges:
            raise ValueError(
                f"plant_ranges[{name!r}]: family {family.name!r} draws "
                f"{sorted(ranges)}, not {name!r}"
            )
        ranges[name] = _range(name, value)
    prefix = {"surface_tilt": ("surface_tilt_x", "surface_tilt_y")}
    for name in fixed:
        for drawn in prefix.get(name, (name,)):
            ranges.pop(drawn, None)
    return ranges


def _range(name: str, value: Any) -> tuple[float, float]:
    """(low, high) of ``plant_ranges[name]``: two real numbers (not strings, not bools; two
    integers for the actuation delay), finite, low ≤ high; ``ValueError`` naming the entry."""
    items = None if isinstance(value, str | bytes) else _pair(value)
    if items is None or not all(is_real(v) for v in items):
        raise ValueError(
            f"plant_ranges[{name!r}] must be (low, high): two numbers in "
            f"{RANDOM_QUANTITIES[name]}, got {value!r}"
        )
    if name in INTEGER_QUANTITIES and not all(isinstance(v, numbers.Integral) for v in items):
        raise ValueError(
            f"plant_ranges[{name!r}] must be two integers ({RANDOM_QUANTITIES[name]}) low ≤ "
            f"high, got {value!r}"
        )
    low, high = (float(v) for v in items)
    if not (math.isfinite(low) and math.isfinite(high)):
        raise ValueError(f"plant_ranges[{name!r}] must be finite, got {value!r}")
    if low > high:
        raise ValueError(f"plant_ranges[{name!r}]: low {low!r} > high {high!r}")
    return (low, high)


def _pair(value: Any) -> tuple[Any, Any] | None:
    """The two items of ``value``, or None when it is not a sequence of two."""
    try:
        items = tuple(value)
    except TypeError:
        return None
    return (items[0], items[1]) if len(items) == 2 else None


def sample_plant(
    ranges: Mapping[str, tuple[float, float]], rng: np.random.Generator
) -> dict[str, float]:
    """One draw of every quantity of ``ranges``, in the order of :data:`RANDOM_QUANTITIES`."""
    sample: dict[str, float] = {}
    for name in RANDOM_QUANTITIES:
        if name not in ranges:
            continue
        low, high = ranges[name]
        if name == "actuation_delay":
            sample[name] = float(rng.integers(math.ceil(low), math.floor(high) + 1))
        else:
            sample[name] = float(rng.uniform(low, high))
    return sample

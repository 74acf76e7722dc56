"""Type and range checks of the flat keyword arguments of ``gymnasium.make`` (ContactEnv).

Every argument is checked before any work, with a ``TypeError`` for a value of the wrong kind
(a string where a number belongs, ``randomize="no"``) and a ``ValueError`` for a value out of
range (``actuation_delay=2.7``, ``policy_rate`` above the physics rate); both name the
argument, the value and what is allowed. Nothing is coerced silently: a number given as a
string is refused, not parsed.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

#: Longest task (s). An episode's memory grows with its length (the reference holds every
#: tick): measured on PolishSphere-v2 (iiwa7, 1 kHz), a 60 s episode adds 70 MB to the
#: process (its reference arrays are 19 MB of it), about 1.2 MB per simulated second, so the
#: longest task stays under 1 GB. Longer work is several episodes.
MAX_DURATION = 600.0


@dataclass(frozen=True)
class Real:
    """A real number (not a bool, not a string) in [low, high] (or open at either end)."""

    unit: str
    low: float = -math.inf
    high: float = math.inf
    low_open: bool = False
    optional: bool = False

    def allowed(self) -> str:
        parts = []
        if self.low > -math.inf:
            parts.append(f"{'>' if self.low_open else '≥'} {self.low:g}")
        if self.high < math.inf:
            parts.append(f"≤ {self.high:g}")
        what = f"a number {' and '.join(parts)}" if parts else "a finite number"
        none = " or None" if self.optional else ""
        return f"{what}{f' ({self.unit})' if self.unit else ''}{none}"


#: The numeric arguments and what each allows.
REALS: dict[str, Real] = {
    "duration": Real("s", 0.2, MAX_DURATION, optional=True),
    "time_step": Real("s", 0.0, 0.01, low_open=True),
    "policy_rate": Real("Hz", 0.0, low_open=True),
    "settle_time": Real("s", 0.0),
    "initial_joint_noise": Real("rad", 0.0),
    "cost_cap": Real("", 0.0, low_open=True),
    "max_force": Real("N", 0.0, low_open=True, optional=True),
    "contact_loss_time": Real("s", 0.0),
    "max_tracking_error": Real("m", 0.0, low_open=True),
    "contact_stiffness": Real("N/m", 0.0, low_open=True),
    "contact_damping": Real("N·s/m", 0.0, optional=True),
    "tip_friction": Real("N·s/m", 0.0),
    "lateral_friction": Real("", 0.0, 10.0, optional=True),
    "payload_mass": Real("kg", 0.0, optional=True),
    "inertia_scale": Real("", 0.0, low_open=True, optional=True),
    "surface_offset": Real("m", optional=True),
    "force_noise_std": Real("N", 0.0, optional=True),
    "force_bias": Real("N", optional=True),
    "sensor_cutoff": Real("Hz", 0.0, low_open=True, optional=True),
    "sensor_rate": Real("Hz", 0.0, low_open=True, optional=True),
}
#: Arguments that must be a bool (``None`` allowed where marked).
BOOLS: dict[str, bool] = {"randomize": True, "use_cache": False, "observe_wrench": False}


def is_real(value: object) -> bool:
    """A real number that is not a bool (``numbers.Real``: Python and NumPy numbers)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def check_real(name: str, value: object, rule: Real) -> None:
    """``TypeError``/``ValueError`` unless ``value`` satisfies ``rule``."""
    if value is None and rule.optional:
        return
    if not is_real(value):
        raise TypeError(
            f"{name} must be {rule.allowed()}, got the {type(value).__name__} {value!r}"
        )
    x = float(value)  # type: ignore[arg-type]
    low_ok = x > rule.low if rule.low_open else x >= rule.low
    if not (math.isfinite(x) and low_ok and x <= rule.high):
        raise ValueError(f"{name} must be {rule.allowed()}, got {value!r}")


def check_bool(name: str, value: object, optional: bool) -> None:
    """``TypeError`` unless ``value`` is a bool (NumPy's included) or, if allowed, None."""
    if value is None and optional:
        return
    import numpy as np

    if not isinstance(value, bool | np.bool_):
        allowed = "True, False or None" if optional else "True or False"
        raise TypeError(f"{name} must be {allowed}, got the {type(value).__name__} {value!r}")


def check_reals(name: str, value: object, count: int | None, what: str) -> None:
    """``TypeError`` unless ``value`` is a sequence of ``count`` real numbers (not a string)."""
    if isinstance(value, str | bytes) or not isinstance(value, Sequence | _ndarray_type()):
        raise TypeError(f"{name} must be {what}, got the {type(value).__name__} {value!r}")
    items = list(value)  # type: ignore[call-overload]
    if (count is not None and len(items) != count) or not all(is_real(v) for v in items):
        raise TypeError(f"{name} must be {what}, got {value!r}")


def _ndarray_type() -> type:
    import numpy as np

    return np.ndarray


def check_tick_rate(name: str, rate: float, time_step: float) -> int:
    """Physics ticks per period of ``rate`` (Hz); ``ValueError`` naming ``name`` unless
    1/(rate·Δt) is an integer ≥ 1 (the rate divides the physics rate 1/Δt)."""
    ticks = 1.0 / (float(rate) * float(time_step))
    whole = round(ticks)
    if whole < 1 or abs(ticks - whole) > 1e-6 * ticks:
        physics = 1.0 / float(time_step)
        examples = ", ".join(f"{physics / k:g}" for k in (1, 2, 10, 20))
        raise ValueError(
            f"{name} must divide the physics rate 1/time_step = {physics:g} Hz (a period is a "
            f"whole number of ticks: {examples}, ... Hz), got {rate!r}"
        )
    return whole


def check_policy_rate(policy_rate: float, time_step: float) -> int:
    """Physics ticks per policy step; ``ValueError`` unless 1/(rate·Δt) is an integer ≥ 1."""
    return check_tick_rate("policy_rate", policy_rate, time_step)


def check_actuation_delay(name: str, delay: int, episode_ticks: int, time_step: float) -> None:
    """``ValueError`` unless the delay ``delay`` (ticks) is shorter than the episode's
    ``episode_ticks``: a torque commanded at tick k acts at tick k + delay, so a longer delay
    applies none of them (and the delay line would hold one entry per tick)."""
    if delay >= episode_ticks:
        episode = _episode(episode_ticks, time_step)
        raise ValueError(
            f"{name}={delay} ticks is not shorter than the episode ({episode}): no commanded "
            f"torque would be applied; valid: 0 … {episode_ticks - 1} ticks"
        )


def check_sensor_timing(
    delay: int, rate: float | None, episode_ticks: int, time_step: float
) -> None:
    """``ValueError`` unless the sensor's first sample after the start reaches its output
    within the episode: its sampling period (ticks, 1 without ``rate``) plus ``delay`` (ticks)
    at most ``episode_ticks``. Else the reading never changes (0 N: the contact force at the
    start), whatever happens in the episode."""
    period = 1 if rate is None else max(1, round(1.0 / (float(rate) * float(time_step))))
    if period + delay <= episode_ticks:
        return
    episode = _episode(episode_ticks, time_step)
    if rate is None:
        raise ValueError(
            f"sensor_delay={delay} ticks is not shorter than the episode ({episode}): the "
            f"sensor reads 0 for the whole episode; valid: 0 … {episode_ticks - 1} ticks"
        )
    if delay == 0:
        raise ValueError(
            f"sensor_rate={rate!r} Hz samples every {period} ticks, longer than the episode "
            f"({episode}): the sensor reads 0 for the whole episode; valid: a rate of at "
            f"least {1.0 / (episode_ticks * float(time_step)):g} Hz dividing the physics rate"
        )
    raise ValueError(
        f"sensor_rate={rate!r} Hz (a sample every {period} ticks) with sensor_delay {delay} "
        f"ticks: the first sample after the start would arrive after {period + delay} ticks, "
        f"beyond the episode ({episode}), so the sensor reads 0 for the whole episode; "
        f"valid: period + delay ≤ {episode_ticks} ticks"
    )


def _episode(ticks: int, time_step: float) -> str:
    return f"{ticks} ticks = {ticks * float(time_step):g} s at time_step {float(time_step):g} s"


def check_arguments(arguments: Mapping[str, object]) -> None:
    """Check the kind and range of every ContactEnv argument (see the module docstring)."""
    for name, rule in REALS.items():
        if name in arguments:
            check_real(name, arguments[name], rule)
    for name, optional in BOOLS.items():
        if name in arguments:
            check_bool(name, arguments[name], optional)
    for name in ("actuation_delay", "sensor_delay"):
        delay = arguments.get(name)
        if delay is None:
            continue
        if not isinstance(delay, numbers.Integral) or isinstance(delay, bool):
            kind = type(delay).__name__
            error = ValueError if is_real(delay) else TypeError
            raise error(f"{name} must be an integer ≥ 0 (ticks) or None, got the {kind} {delay!r}")
        if int(delay) < 0:
            raise ValueError(f"{name} must be an integer ≥ 0 (ticks), got {delay!r}")
    weights = arguments.get("reward_weights")
    if weights is not None:
        check_reals("reward_weights", weights, 3, "three numbers ≥ 0 (tangential, force, action)")
    tilt = arguments.get("surface_tilt")
    if tilt is not None:
        check_reals("surface_tilt", tilt, 2, "two angles (rad about local x, then y) or None")
    for name in ("action_scale", "torque_limit"):
        value = arguments.get(name)
        if value is not None and not is_real(value):
            check_reals(name, value, None, "a number or one number per joint")
    for name in ("controller", "scenario"):
        if name in arguments and not isinstance(arguments[name], str):
            value = arguments[name]
            raise TypeError(
                f"{name} must be a name (str), got the {type(value).__name__} {value!r}"
            )
    params = arguments.get("controller_params")
    if params is not None and not isinstance(params, Mapping):
        raise TypeError(
            f"controller_params must be a mapping of config fields to values or None, got the "
            f"{type(params).__name__} {params!r}"
        )
    ranges = arguments.get("plant_ranges")
    if ranges is not None and not isinstance(ranges, Mapping):
        raise TypeError(
            f"plant_ranges must be a mapping of quantities to (low, high) or None, got the "
            f"{type(ranges).__name__} {ranges!r}"
        )
    if "time_step" in arguments:
        time_step = arguments["time_step"]
        for name in ("policy_rate", "sensor_rate"):
            if arguments.get(name) is not None:
                check_tick_rate(name, arguments[name], time_step)  # type: ignore[arg-type]

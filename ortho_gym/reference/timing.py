"""Time scalings s(t): the progress along a path as a function of time.

A time scaling maps t ∈ [0, T] (seconds) onto the path parameter s ∈ [0, 1] (dimensionless)
with zero velocity and acceleration at both ends, so that a tool at rest starts and ends at
rest. Paths are parameterised (close to) proportionally to arc length, so the tip speed is
``path.length · ds/dt`` (m/s). ``evaluate(t)`` returns ``(s, ds/dt, d²s/dt²)`` with units
(1, 1/s, 1/s²); outside [0, T] the scaling is held at its end values (0 before, 1 after) with
zero derivatives.

Every scaling here is C² in t (s, ṡ and s̈ are continuous), which the joint reference needs
(q̈_d is built from s̈).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from ortho_gym.reference.checks import (
    check_non_negative,
    check_positive,
    coerce_floats,
)
from ortho_gym.type_aliases import Array


def smoothstep(x: ArrayLike) -> tuple[Array, Array, Array]:
    """Quintic smoothstep and its first two derivatives.

    S(x) = 10x³ − 15x⁴ + 6x⁵ for x ∈ [0, 1], S = 0 for x < 0 and S = 1 for x > 1. S′ and S″
    vanish at x = 0 and x = 1, so S is C² on the real line (the minimum-jerk profile).

    Parameters
    ----------
    x : array_like
        Normalised argument (any shape).

    Returns
    -------
    (S, dS/dx, d²S/dx²) : tuple of ndarray
        Arrays of the same shape as ``x``.
    """
    x = np.clip(np.asarray(x, dtype=float), 0.0, 1.0)
    x2 = x * x
    value = x2 * x * (10.0 + x * (-15.0 + 6.0 * x))
    d1 = 30.0 * x2 * (1.0 - x) ** 2
    d2 = 60.0 * x * (1.0 - x) * (1.0 - 2.0 * x)
    return value, d1, d2


@runtime_checkable
class TimeScaling(Protocol):
    """A C² map t ↦ s(t) from [0, duration] (s) onto [0, 1] with ṡ = s̈ = 0 at both ends."""

    @property
    def duration(self) -> float:
        """Total time T (s)."""
        ...

    def evaluate(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """Return (s, ds/dt, d²s/dt²) at times ``t`` (s), arrays shaped like ``t``."""
        ...


@dataclass(frozen=True)
class MinimumJerk:
    """Minimum-jerk (quintic) time scaling.

    s(t) = S(t/T) with S(τ) = 10τ³ − 15τ⁴ + 6τ⁵, hence ṡ = S′(τ)/T and s̈ = S″(τ)/T². The
    peak speed is ṡ(T/2) = 15/(8T) and the peak acceleration |s̈| = 10/(√3 T²).

    Parameters
    ----------
    duration : float
        T (s), > 0.
    """

    duration: float = 10.0

    def __post_init__(self) -> None:
        coerce_floats(self)
        check_positive("duration", self.duration)

    @property
    def peak_speed(self) -> float:
        """Maximum ds/dt = 15/(8T) (1/s)."""
        return 15.0 / (8.0 * self.duration)

    def evaluate(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """Return (s, ds/dt, d²s/dt²) at times ``t`` (s); held constant outside [0, T]."""
        T = self.duration
        value, d1, d2 = smoothstep(np.asarray(t, dtype=float) / T)
        return value, d1 / T, d2 / (T * T)


@dataclass(frozen=True)
class SmoothTrapezoid:
    """Constant speed in the middle, C² speed ramps of length ``ramp_time`` at both ends.

    The speed is ṡ(t) = v·S(t/r) on [0, r], v on [r, T − r] and v·S((T − t)/r) on
    [T − r, T], where S is the quintic smoothstep and r = ``ramp_time``. Since
    ∫₀¹ S = 1/2, s(T) = v (T − r) = 1, so the cruise speed is v = 1/(T − r) (1/s). The
    acceleration s̈ = v S′/r is continuous (zero at the ramp ends), as is the jerk.

    Parameters
    ----------
    duration : float
        T (s), > 0.
    ramp_time : float
        r (s), 0 < r ≤ T/2 (r = T/2 has no cruise phase).
    """

    duration: float = 10.0
    ramp_time: float = 1.0

    def __post_init__(self) -> None:
        coerce_floats(self)
        T = check_positive("duration", self.duration)
        r = check_positive("ramp_time", self.ramp_time)
        if r > 0.5 * T:
            raise ValueError(
                f"ramp_time={r!r} must be in (0, duration/2] = (0, {0.5 * T!r}] "
                "(an acceleration and a deceleration ramp must fit in the duration)"
            )

    @classmethod
    def for_speed(cls, length: float, speed: float, ramp_time: float) -> SmoothTrapezoid:
        """The scaling that moves a tip along ``length`` (m) at cruise ``speed`` (m/s).

        T = length/speed + ramp_time, so that v·length = speed with v = 1/(T − r).
        """
        length = check_positive("length", length)
        speed = check_positive("speed", speed)
        ramp_time = check_positive("ramp_time", ramp_time)
        travel = length / speed
        if ramp_time > travel:
            raise ValueError(
                f"ramp_time={ramp_time!r} must be <= length/speed = {travel!r} s "
                "for the cruise speed to be reached"
            )
        return cls(duration=travel + ramp_time, ramp_time=ramp_time)

    @property
    def peak_speed(self) -> float:
        """Cruise ds/dt = 1/(T − r) (1/s)."""
        return 1.0 / (self.duration - self.ramp_time)

    def evaluate(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """Return (s, ds/dt, d²s/dt²) at times ``t`` (s); held constant outside [0, T]."""
        t = np.clip(np.asarray(t, dtype=float), 0.0, self.duration)
        T, r, v = self.duration, self.ramp_time, self.peak_speed

        def ramp(tau: Array) -> tuple[Array, Array, Array]:
            # Position, speed and acceleration of the start ramp, tau ∈ [0, r]:
            # s = v r (5/2 x⁴ − 3 x⁵ + x⁶), x = tau / r (the integral of v S).
            x = np.clip(tau / r, 0.0, 1.0)
            pos = v * r * x**4 * (2.5 + x * (-3.0 + x))
            value, d1, _ = smoothstep(x)
            return pos, v * value, v * d1 / r

        p0, v0, a0 = ramp(t)
        p1, v1, a1 = ramp(T - t)
        # Start ramp, then linear cruise; the end ramp mirrors the start ramp about (T/2, 1/2).
        cruise = 0.5 * v * r + v * (t - r)
        s = np.where(t <= r, p0, np.where(t >= T - r, 1.0 - p1, cruise))
        ds = np.where(t <= r, v0, np.where(t >= T - r, v1, v))
        d2s = np.where(t <= r, a0, np.where(t >= T - r, -a1, 0.0))
        return s, ds, d2s


@dataclass(frozen=True)
class Hold:
    """Wait ``before`` seconds at s = 0, run ``scaling``, then wait ``after`` seconds at s = 1.

    s(t) = inner(t − before) (the inner scaling is held at its end values outside its own
    duration), so the result stays C². A dwell at the start lets the contact force ramp up
    before the tool moves.

    Parameters
    ----------
    scaling : TimeScaling
        The inner scaling (a frozen dataclass, so that ``Hold`` stays hashable).
    before : float
        Dwell at the start (s), >= 0.
    after : float
        Dwell at the end (s), >= 0.
    """

    scaling: TimeScaling
    before: float = 0.5
    after: float = 0.0

    def __post_init__(self) -> None:
        coerce_floats(self)
        if not isinstance(self.scaling, TimeScaling):
            raise ValueError(
                f"scaling={self.scaling!r} must be a TimeScaling "
                "(MinimumJerk, SmoothTrapezoid or Hold)"
            )
        check_non_negative("before", self.before)
        check_non_negative("after", self.after)

    @property
    def duration(self) -> float:
        """before + inner duration + after (s)."""
        return self.before + self.scaling.duration + self.after

    def evaluate(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """Return (s, ds/dt, d²s/dt²) at times ``t`` (s)."""
        return self.scaling.evaluate(np.asarray(t, dtype=float) - self.before)

"""Desired normal-force profiles f_d(t) ≥ 0 (N).

Every profile is a frozen dataclass with ``evaluate(t, pen=None, pen_rate=None) ->
(f, df/dt)`` (N, N/s), vectorised over ``t`` (s). The arm starts touching the surface with no
force, so every profile is multiplied by a start-up rise

    ρ(t) = S(t / t_r),   S(x) = 10x³ − 15x⁴ + 6x⁵ (quintic smoothstep, 0 for t < 0),

where t_r is the profile's ``ramp_time``: f_d(0) = 0 and ḟ_d(0) = 0 when t_r > 0, and the
profile is C² in t wherever its shape is (t_r = 0 gives a step at t = 0). Before t = 0 the
force is 0.

``pen`` (the path's pen signal p ∈ [0, 1] at the same times) and ``pen_rate`` (dp/dt, 1/s,
= dpen/ds · ds/dt) are used only by :class:`PenForce`; the others ignore them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from ortho_gym.reference.checks import (
    check_finite,
    check_non_negative,
    check_positive,
    coerce_floats,
)
from ortho_gym.reference.timing import SmoothTrapezoid, smoothstep
from ortho_gym.type_aliases import Array


def _rise(t: Array, ramp_time: float) -> tuple[Array, Array]:
    """Start-up factor ρ(t) = S(t/t_r) and dρ/dt; a unit step at t = 0 when t_r = 0."""
    if ramp_time == 0.0:
        return (t >= 0.0).astype(float), np.zeros_like(t)
    value, d1, _ = smoothstep(t / ramp_time)
    return value, d1 / ramp_time


def _times(t: ArrayLike) -> Array:
    return np.asarray(t, dtype=float)


@runtime_checkable
class ForceProfile(Protocol):
    """A desired normal force f_d(t) ≥ 0 (N), C¹ in t for t > 0."""

    def evaluate(
        self, t: ArrayLike, pen: ArrayLike | None = None, pen_rate: ArrayLike | None = None
    ) -> tuple[Array, Array]:
        """Return (f_d, df_d/dt) in (N, N/s) at times ``t`` (s), arrays shaped like ``t``."""
        ...


@dataclass(frozen=True)
class ConstantForce:
    """f_d(t) = ρ(t)·F: a smooth rise from 0 to F over ``ramp_time``, then constant.

    Parameters
    ----------
    value : float
        F (N), >= 0.
    ramp_time : float
        t_r (s), >= 0.
    """

    value: float = 10.0
    ramp_time: float = 0.3

    def __post_init__(self) -> None:
        coerce_floats(self)
        check_non_negative("value", self.value)
        check_non_negative("ramp_time", self.ramp_time)

    def evaluate(
        self, t: ArrayLike, pen: ArrayLike | None = None, pen_rate: ArrayLike | None = None
    ) -> tuple[Array, Array]:
        """Return (f_d, df_d/dt) (N, N/s) at times ``t`` (s); ``pen`` is ignored."""
        rho, drho = _rise(_times(t), self.ramp_time)
        return self.value * rho, self.value * drho


@dataclass(frozen=True)
class RampForce:
    """A force ramp from ``start`` to ``end`` over ``duration``, then held at ``end``.

    f_d(t) = ρ(t)·(F₀ + (F₁ − F₀)·σ(t)), where σ is the C² "linear with smooth ends" profile
    of :class:`~ortho_gym.reference.timing.SmoothTrapezoid` over [0, duration] with blends of
    min(ramp_time, duration/2) (a plain clipped linear ramp when ramp_time = 0). The slope in
    the middle is (F₁ − F₀)/(duration − blend).

    Parameters
    ----------
    start, end : float
        F₀, F₁ (N), >= 0.
    duration : float
        Ramp duration (s), > 0.
    ramp_time : float
        t_r (s), >= 0: length of the start-up rise and of the ramp's corner blends.
    """

    start: float = 5.0
    end: float = 15.0
    duration: float = 5.0
    ramp_time: float = 0.3

    def __post_init__(self) -> None:
        coerce_floats(self)
        check_non_negative("start", self.start)
        check_non_negative("end", self.end)
        check_positive("duration", self.duration)
        check_non_negative("ramp_time", self.ramp_time)

    def evaluate(
        self, t: ArrayLike, pen: ArrayLike | None = None, pen_rate: ArrayLike | None = None
    ) -> tuple[Array, Array]:
        """Return (f_d, df_d/dt) (N, N/s) at times ``t`` (s); ``pen`` is ignored."""
        t = _times(t)
        rho, drho = _rise(t, self.ramp_time)
        blend = min(self.ramp_time, 0.5 * self.duration)
        if blend > 0.0:
            sigma, dsigma, _ = SmoothTrapezoid(self.duration, blend).evaluate(t)
        else:
            sigma = np.clip(t / self.duration, 0.0, 1.0)
            dsigma = np.where((t > 0.0) & (t < self.duration), 1.0 / self.duration, 0.0)
        delta = self.end - self.start
        shape = self.start + delta * sigma
        return rho * shape, drho * shape + rho * delta * dsigma


@dataclass(frozen=True)
class SinusoidForce:
    """f_d(t) = ρ(t)·(F̄ + A sin(2π t / P)).

    Parameters
    ----------
    mean : float
        F̄ (N), >= 0.
    amplitude : float
        A (N), 0 <= A <= F̄ (so that f_d >= 0).
    period : float
        P (s), > 0.
    ramp_time : float
        t_r (s), >= 0.
    """

    mean: float = 10.0
    amplitude: float = 4.0
    period: float = 2.0
    ramp_time: float = 0.3

    def __post_init__(self) -> None:
        coerce_floats(self)
        mean = check_non_negative("mean", self.mean)
        amplitude = check_non_negative("amplitude", self.amplitude)
        if amplitude > mean:
            raise ValueError(
                f"amplitude={amplitude!r} must be <= mean={mean!r} so that the force stays >= 0"
            )
        check_positive("period", self.period)
        check_non_negative("ramp_time", self.ramp_time)

    def evaluate(
        self, t: ArrayLike, pen: ArrayLike | None = None, pen_rate: ArrayLike | None = None
    ) -> tuple[Array, Array]:
        """Return (f_d, df_d/dt) (N, N/s) at times ``t`` (s); ``pen`` is ignored."""
        t = _times(t)
        rho, drho = _rise(t, self.ramp_time)
        omega = 2.0 * np.pi / self.period
        shape = self.mean + self.amplitude * np.sin(omega * t)
        dshape = self.amplitude * omega * np.cos(omega * t)
        return rho * shape, drho * shape + rho * dshape


@dataclass(frozen=True)
class PenForce:
    """Pressure while drawing, a lighter force on connecting moves, from the path's pen p.

    f_d(t) = ρ(t)·(F_c + (F_p − F_c)·p(t)),
    ḟ_d = ρ̇·(F_c + (F_p − F_c) p) + ρ·(F_p − F_c)·ṗ,

    with p = ``pen`` (1 when drawing, 0 on connecting moves; ``None`` means 1 throughout) and
    ṗ = ``pen_rate`` (1/s, ``None`` means 0; pass dpen/ds · ds/dt for the exact derivative).

    Parameters
    ----------
    pressure : float
        F_p (N), >= 0.
    connect : float
        F_c (N), >= 0.
    ramp_time : float
        t_r (s), >= 0.
    """

    pressure: float = 8.0
    connect: float = 2.0
    ramp_time: float = 0.3

    def __post_init__(self) -> None:
        coerce_floats(self)
        check_non_negative("pressure", self.pressure)
        check_non_negative("connect", self.connect)
        check_non_negative("ramp_time", self.ramp_time)

    def evaluate(
        self, t: ArrayLike, pen: ArrayLike | None = None, pen_rate: ArrayLike | None = None
    ) -> tuple[Array, Array]:
        """Return (f_d, df_d/dt) (N, N/s) at times ``t`` (s) given the pen signal there."""
        t = _times(t)
        p = np.ones_like(t) if pen is None else np.broadcast_to(_times(pen), t.shape)
        if np.any((p < 0.0) | (p > 1.0)):
            raise ValueError(f"pen values must be in [0, 1], got range [{p.min()}, {p.max()}]")
        dp = np.zeros_like(t) if pen_rate is None else np.broadcast_to(_times(pen_rate), t.shape)
        rho, drho = _rise(t, self.ramp_time)
        delta = self.pressure - self.connect
        shape = self.connect + delta * p
        return rho * shape, drho * shape + rho * delta * dp


@dataclass(frozen=True)
class PiecewiseForce:
    """Piecewise-constant force levels with smooth (quintic smoothstep) transitions.

    Level F_i holds from t_i + t_r until t_{i+1}; the transition into level i runs over
    [t_i, t_i + t_r]:

        f_d(t) = Σ_i (F_i − F_{i−1})·S((t − t_i)/t_r),   F_{−1} = 0,

    so with t_0 = 0 the force rises from 0. Transitions do not overlap
    (t_{i+1} − t_i >= t_r), hence f_d lies between neighbouring levels and stays >= 0.

    Parameters
    ----------
    times : tuple of float
        t_i (s), t_0 >= 0, strictly increasing, gaps >= ramp_time.
    values : tuple of float
        F_i (N), >= 0, one per time.
    ramp_time : float
        t_r (s), >= 0 (0 gives steps).
    """

    times: tuple[float, ...] = (0.0, 2.0, 4.0)
    values: tuple[float, ...] = (5.0, 12.0, 8.0)
    ramp_time: float = 0.3

    def __post_init__(self) -> None:
        coerce_floats(self)
        times = tuple(check_finite(f"times[{i}]", x) for i, x in enumerate(self.times))
        values = tuple(check_non_negative(f"values[{i}]", x) for i, x in enumerate(self.values))
        object.__setattr__(self, "times", times)
        object.__setattr__(self, "values", values)
        ramp = check_non_negative("ramp_time", self.ramp_time)
        if len(times) == 0 or len(times) != len(values):
            raise ValueError(
                f"times (length {len(times)}) and values (length {len(values)}) must be "
                "non-empty and of equal length"
            )
        if times[0] < 0.0:
            raise ValueError(f"times[0]={times[0]!r} must be >= 0")
        gaps = np.diff(times)
        if np.any(gaps <= 0.0) or np.any(gaps < ramp):
            raise ValueError(
                f"times={times!r} must be strictly increasing with gaps >= ramp_time={ramp!r}"
            )

    def evaluate(
        self, t: ArrayLike, pen: ArrayLike | None = None, pen_rate: ArrayLike | None = None
    ) -> tuple[Array, Array]:
        """Return (f_d, df_d/dt) (N, N/s) at times ``t`` (s); ``pen`` is ignored."""
        t = _times(t)
        f = np.zeros_like(t)
        df = np.zeros_like(t)
        previous = 0.0
        for t_i, value in zip(self.times, self.values, strict=True):
            rho, drho = _rise(t - t_i, self.ramp_time)
            f += (value - previous) * rho
            df += (value - previous) * drho
            previous = value
        # Guard against round-off below zero in the sum of steps.
        return np.maximum(f, 0.0), df


#: Names accepted by :func:`make_force`.
FORCE_NAMES: tuple[str, ...] = ("constant", "ramp", "sinusoid", "pen", "piecewise")


def make_force(name: str) -> ForceProfile:
    """The default profile called ``name`` (one of :data:`FORCE_NAMES`)."""
    factories: dict[str, type] = {
        "constant": ConstantForce,
        "ramp": RampForce,
        "sinusoid": SinusoidForce,
        "pen": PenForce,
        "piecewise": PiecewiseForce,
    }
    if name not in factories:
        raise ValueError(f"unknown force profile {name!r}; valid names: {', '.join(FORCE_NAMES)}")
    return factories[name]()

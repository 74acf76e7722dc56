"""Planar tool paths in a surface's 2-D chart coordinates (u, v), in metres.

A :class:`Path2D` is a C² curve uv(s), s ∈ [0, 1], parameterised proportionally to arc length
to well within 1 % (so ‖duv/ds‖ ≈ L, the path length, and a time scaling s(t) sets the tip
speed L·ṡ), together with a *pen* signal p(s) ∈ [0, 1]: 1 while working (drawing, polishing),
lower on connecting moves, blended with a quintic smoothstep over a short arc length so that
p is C² too.

Construction
------------
* :class:`CirclePath` is evaluated analytically (it is exactly arc-length parameterised).
* :class:`SpiralPath` and :class:`LissajousPath` are analytic curves c(τ); their arc length
  σ(τ) = ∫‖c′‖dτ is tabulated densely (Simpson's rule) and the points c(τ_i) are interpolated
  against σ_i by a quintic B-spline (periodic for closed curves), so uv(σ) is C⁴ and has
  ‖duv/dσ‖ = 1 up to the interpolation error (~1e-6 with the default spacing).
* :class:`RasterPath`, :class:`PolylinePath` (and the text path) are first made C^∞ and then
  interpolated the same way: the corner geometry is sampled densely at uniform arc-length
  spacing h, convolved with a Gaussian of standard deviation g (the ``smoothing`` length) along
  the arc length (``scipy.ndimage.gaussian_filter1d``; open ends are padded by point
  reflection, so straight end segments and end points are kept), and the smoothed points are
  interpolated against their cumulative chord length (h = g/10, so ‖duv/dσ‖ = 1 within a
  few 1e-4). A corner turning by θ becomes a bend of peak curvature
  ≈ 2 tan(θ/2)/(cos(θ/2)·g√(2π)) (≈ 1.1/g for a right angle), which grows without bound as
  θ → π, so wherever the smoothed curve turns by more than ``max_turn`` within the smoothing
  window a small loop of radius 2g is inserted (the tool runs around it, like a cursive
  loop) and the smoothing is redone; see :func:`_smooth_polyline`.

Derivatives come from the spline (exact derivatives of the interpolant), never from finite
differences: duv/ds = L·duv/dσ, d²uv/ds² = L²·d²uv/dσ².
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike
from scipy.integrate import cumulative_simpson
from scipy.interpolate import BSpline, make_interp_spline
from scipy.ndimage import gaussian_filter1d

from ortho_gym.reference.timing import _coerce_floats, smoothstep
from ortho_gym.type_aliases import Array

#: Spacing (m) of the arc-length table used to build spline-backed analytic paths.
_TABLE_SPACING = 5e-4
#: Bounds on the number of table points of a spline-backed path.
_MIN_SAMPLES, _MAX_SAMPLES = 256, 200_000
#: Tolerance on s outside [0, 1] that is silently clipped (round-off from time scalings).
_S_TOLERANCE = 1e-9


@dataclass(frozen=True, eq=False)
class PathSample:
    """A path evaluated at N parameters s.

    Attributes
    ----------
    uv : ndarray, shape (N, 2)
        Chart coordinates (m).
    duv_ds : ndarray, shape (N, 2)
        First derivative duv/ds (m); its norm is ≈ the path length L.
    d2uv_ds2 : ndarray, shape (N, 2)
        Second derivative d²uv/ds² (m); ≈ L²·κ·n for curvature κ and unit normal n.
    pen : ndarray, shape (N,)
        Pen signal p(s) ∈ [0, 1] (1 working, lower on connecting moves).
    dpen_ds : ndarray, shape (N,)
        dp/ds, so that ṗ = dp/ds · ṡ (used for the derivative of a pen-dependent force).
    """

    uv: Array
    duv_ds: Array
    d2uv_ds2: Array
    pen: Array
    dpen_ds: Array


@runtime_checkable
class Path2D(Protocol):
    """A C² curve uv(s), s ∈ [0, 1], in chart coordinates (m), close to arc-length uniform."""

    @property
    def length(self) -> float:
        """Arc length L (m)."""
        ...

    def evaluate(self, s: ArrayLike) -> PathSample:
        """Evaluate at parameters ``s`` ∈ [0, 1] (any shape, flattened to N values)."""
        ...


# --------------------------------------------------------------------------------------------
# Validation helpers
# --------------------------------------------------------------------------------------------


def _finite(name: str, value: float) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise ValueError(f"{name}={value!r} must be a finite number")
    return float(value)


def _positive(name: str, value: float) -> float:
    value = _finite(name, value)
    if value <= 0.0:
        raise ValueError(f"{name}={value!r} must be > 0")
    return value


def _point(name: str, value: Sequence[float]) -> tuple[float, float]:
    try:
        u, v = value
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r} must be a pair (u, v) of finite numbers") from None
    return (_finite(f"{name}[0]", float(u)), _finite(f"{name}[1]", float(v)))


def _parameters(s: ArrayLike) -> Array:
    s = np.asarray(s, dtype=float).reshape(-1)
    if s.size and (
        not np.all(np.isfinite(s)) or s.min() < -_S_TOLERANCE or s.max() > 1.0 + _S_TOLERANCE
    ):
        raise ValueError(
            f"path parameter s must lie in [0, 1], got values in [{s.min()!r}, {s.max()!r}]"
        )
    return np.clip(s, 0.0, 1.0)


# --------------------------------------------------------------------------------------------
# Pen signal
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class _Pen:
    """p(σ) = p₀ + Σ_b (p_b − p_{b−1})·S((σ − σ_b)/w_b + 1/2): steps blended over w_b (m)."""

    first: float = 1.0
    breaks: Array = field(default_factory=lambda: np.zeros(0))
    jumps: Array = field(default_factory=lambda: np.zeros(0))
    widths: Array = field(default_factory=lambda: np.ones(0))

    def evaluate(self, sigma: Array) -> tuple[Array, Array]:
        """Return (p, dp/dσ) at arc lengths σ (m)."""
        p = np.full(sigma.shape, self.first)
        dp = np.zeros(sigma.shape)
        for sigma_b, jump, width in zip(self.breaks, self.jumps, self.widths, strict=True):
            value, d1, _ = smoothstep((sigma - sigma_b) / width + 0.5)
            p += jump * value
            dp += jump * d1 / width
        return np.clip(p, 0.0, 1.0), dp

    @classmethod
    def from_runs(cls, starts: Array, levels: Array, total: float, blend: float) -> _Pen:
        """Pen from runs of constant level ``levels[i]`` starting at arc length ``starts[i]``.

        Each blend is centred on its run boundary and narrowed to the shorter neighbouring run
        so that consecutive blends never overlap (p stays within [0, 1]).
        """
        ends = np.append(starts[1:], total)
        run = ends - starts
        breaks = starts[1:]
        widths = np.minimum(blend, np.minimum(run[:-1], run[1:]))
        widths = np.maximum(widths, 1e-9)
        return cls(
            first=float(levels[0]),
            breaks=np.asarray(breaks, dtype=float),
            jumps=np.diff(levels).astype(float),
            widths=np.asarray(widths, dtype=float),
        )


_FULL_PEN = _Pen()


# --------------------------------------------------------------------------------------------
# Spline-backed curves
# --------------------------------------------------------------------------------------------


class _ArcSpline:
    """uv(σ) as a quintic B-spline in arc length σ ∈ [0, L], with a pen signal."""

    def __init__(self, points: Array, sigma: Array, closed: bool, pen: _Pen = _FULL_PEN) -> None:
        points = np.array(points, dtype=float)
        if closed:
            points[-1] = points[0]
        keep = np.concatenate([[True], np.diff(sigma) > 1e-12])
        self.spline: BSpline = make_interp_spline(
            sigma[keep], points[keep], k=5, bc_type="periodic" if closed else None
        )
        self.length = float(sigma[-1])
        self.pen = pen

    def transformed(self, scale: float, offset: Array) -> _ArcSpline:
        """The curve scale·uv(σ/scale) + offset (a similarity keeps arc-length uniformity).

        B-splines are affine invariant: scaling the knots and mapping the coefficients
        c ↦ scale·c + offset gives the transformed curve exactly.
        """
        out = object.__new__(_ArcSpline)
        out.spline = BSpline(self.spline.t * scale, self.spline.c * scale + offset, self.spline.k)
        out.length = self.length * scale
        pen = self.pen
        out.pen = _Pen(pen.first, pen.breaks * scale, pen.jumps, pen.widths * scale)
        return out

    def evaluate(self, s: ArrayLike) -> PathSample:
        s = _parameters(s)
        L = self.length
        sigma = s * L
        p, dp = self.pen.evaluate(sigma)
        return PathSample(
            uv=self.spline(sigma),
            duv_ds=self.spline(sigma, 1) * L,
            d2uv_ds2=self.spline(sigma, 2) * (L * L),
            pen=p,
            dpen_ds=dp * L,
        )


def _analytic_spline(
    position: Callable[[Array], Array],
    velocity: Callable[[Array], Array],
    tau_end: float,
    closed: bool,
) -> _ArcSpline:
    """Arc-length quintic spline of an analytic regular curve c(τ), τ ∈ [0, τ_end].

    σ_i = ∫₀^{τ_i} ‖c′(τ)‖ dτ by cumulative Simpson on a fine grid, then c(τ_i) is
    interpolated against σ_i.
    """
    coarse = np.linspace(0.0, tau_end, 8193)
    speed = np.linalg.norm(velocity(coarse), axis=1)
    if speed.min() <= 1e-2 * speed.mean():
        raise ValueError(
            "the curve has a point of (nearly) zero speed, a cusp (min/mean speed "
            f"{speed.min() / speed.mean():.2g} <= 0.01); change its parameters "
            "(e.g. the Lissajous phase) so that it is regular"
        )
    estimate = float(np.sum(0.5 * (speed[1:] + speed[:-1]) * np.diff(coarse)))
    n = int(np.clip(math.ceil(estimate / _TABLE_SPACING), _MIN_SAMPLES, _MAX_SAMPLES))
    tau = np.linspace(0.0, tau_end, 2 * (n // 2) + 1)
    speed = np.linalg.norm(velocity(tau), axis=1)
    sigma = cumulative_simpson(speed, x=tau, initial=0.0)
    return _ArcSpline(position(tau), sigma, closed)


def _resample(points: Array, spacing: float) -> tuple[Array, Array, Array]:
    """Uniform arc-length resampling of a polyline.

    Returns the samples (n+1, 2), the cumulative chord length of the input vertices and the
    uniform spacing actually used (≤ ``spacing``).
    """
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    total = chord[-1]
    n = math.ceil(total / spacing)
    if n > _MAX_SAMPLES:
        raise ValueError(
            f"path too long for its smoothing length ({total:.3g} m at a spacing of "
            f"{spacing:.3g} m needs {n} samples, at most {_MAX_SAMPLES}); increase smoothing"
        )
    n = max(n, 16)
    grid = np.linspace(0.0, total, n + 1)
    samples = np.column_stack([np.interp(grid, chord, points[:, k]) for k in range(2)])
    return samples, chord, total / n


def _gaussian_smooth(samples: Array, width: float, closed: bool) -> Array:
    """Convolve uniformly spaced samples with a Gaussian of std ``width`` samples.

    Closed curves (the last sample repeats the first) wrap around; open curves are padded by
    point reflection about their end points (2·p₀ − p_k), which keeps the end points and any
    straight end segment unchanged.
    """
    if closed:
        smooth = gaussian_filter1d(samples[:-1], width, axis=0, mode="wrap")
        return np.vstack([smooth, smooth[:1]])
    pad = min(math.ceil(4.0 * width) + 1, len(samples) - 1)
    head = 2.0 * samples[0] - samples[pad:0:-1]
    tail = 2.0 * samples[-1] - samples[-2 : -pad - 2 : -1]
    padded = np.vstack([head, samples, tail])
    smooth = gaussian_filter1d(padded, width, axis=0, mode="nearest")
    return smooth[pad : pad + len(samples)]


def _resample_levels(points: Array, levels: Array, spacing: float) -> tuple[Array, Array]:
    """Uniform arc-length resampling of a polyline, with the level of the segment each
    sample lies on (a sample on a vertex takes the level of the segment that starts there)."""
    samples, chord, h = _resample(points, spacing)
    position = np.arange(len(samples)) * h
    segment = np.clip(np.searchsorted(chord, position, side="right") - 1, 0, len(levels) - 1)
    return samples, np.asarray(levels, dtype=float)[segment]


def _sharp_corners(speed: Array, min_speed: float) -> list[int]:
    """Indices of the slowest interval in each run of intervals with ``speed < min_speed``."""
    slow = np.concatenate([[False], speed < min_speed, [False]])
    edges = np.flatnonzero(np.diff(slow.astype(int)))
    return [int(a + np.argmin(speed[a:b])) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def _insert_loops(
    samples: Array, levels: Array, corners: list[int], radius: float, window: int, closed: bool
) -> tuple[Array, Array]:
    """Insert a loop of ``radius`` at each corner sample of a dense polyline.

    At corner P = x_j the directions before and after are d₁ = unit(x_j − x_{j−w}) and
    d₂ = unit(x_{j+w} − x_j) (w = ``window`` samples). The loop is the circle of centre
    C = P + r·m, m = unit(d₁ − d₂) (beyond the tip of the corner), run once from P in the
    tangent direction k ⊥ m with k·d₁ ≥ 0: the tool turns by θ/2 ≤ π/2 into the loop and by
    θ/2 out of it, instead of turning by θ at once. Loop samples are spaced like the input
    and take the corner's level.
    """
    n = len(samples)
    h = float(np.median(np.linalg.norm(np.diff(samples, axis=0), axis=1)))
    n_loop = max(math.ceil(2.0 * math.pi * radius / h), 8)
    phi = np.linspace(0.0, 2.0 * math.pi, n_loop + 1)[1:]
    out_points: list[Array] = []
    out_levels: list[Array] = []
    last = 0
    for j in sorted(corners):
        if closed:
            before, after = samples[(j - window) % (n - 1)], samples[(j + window) % (n - 1)]
        else:
            before, after = samples[max(j - window, 0)], samples[min(j + window, n - 1)]
        p = samples[j]
        d1, d2 = p - before, after - p
        if min(np.linalg.norm(d1), np.linalg.norm(d2)) == 0.0:
            continue
        d1, d2 = d1 / np.linalg.norm(d1), d2 / np.linalg.norm(d2)
        m = d1 - d2
        if np.linalg.norm(m) < 1e-6:
            continue
        m = m / np.linalg.norm(m)
        k = np.array([-m[1], m[0]])
        if k @ d1 < 0.0:
            k = -k
        loop = p + radius * (
            (1.0 - np.cos(phi))[:, None] * m[None, :] + np.sin(phi)[:, None] * k[None, :]
        )
        out_points += [samples[last : j + 1], loop[:-1]]
        out_levels += [levels[last : j + 1], np.full(n_loop - 1, levels[j])]
        last = j
    out_points.append(samples[last:])
    out_levels.append(levels[last:])
    return np.vstack(out_points), np.concatenate(out_levels)


def _smooth_polyline(
    points: Array,
    closed: bool,
    smoothing: float,
    segment_pen: Array,
    pen_blend: float,
    max_turn: float,
) -> _ArcSpline:
    """C² arc-length spline through a Gaussian-smoothed polyline (see the module docstring).

    ``segment_pen[i]`` is the pen level on the segment from vertex i to vertex i + 1 (and, for
    a closed polyline, on the closing segment from the last vertex back to the first).

    Sharp corners are found at the scale of the smoothing, not per vertex: smoothing the
    positions of a unit-speed curve gives a speed equal to the mean resultant length of the
    unit tangent over the Gaussian window, cos(θ/2) at an isolated corner of turn θ. Wherever
    the smoothed speed drops below cos(max_turn/2) (a sharp corner, or several corners or a
    tight wiggle adding up within a window), a loop of radius 2g is inserted into the dense
    polyline and the smoothing is redone (a few rounds at most).
    """
    g = smoothing
    if closed:
        points = np.vstack([points, points[:1]])
    samples, levels = _resample_levels(points, segment_pen, g / 10.0)
    h = float(np.linalg.norm(samples[1] - samples[0]))
    min_speed = math.cos(0.5 * max_turn)
    for _ in range(4):
        smooth = _gaussian_smooth(samples, g / h, closed)
        speed = np.linalg.norm(np.diff(smooth, axis=0), axis=1) / np.maximum(
            np.linalg.norm(np.diff(samples, axis=0), axis=1), 1e-300
        )
        corners = _sharp_corners(speed, min_speed)
        if not corners:
            break
        samples, levels = _insert_loops(
            samples, levels, corners, 2.0 * g, round(2.0 * g / h), closed
        )
    else:
        smooth = _gaussian_smooth(samples, g / h, closed)
    sigma = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(smooth, axis=0), axis=1))])
    # Pen runs: a level change between samples j−1 and j is placed midway between them.
    change = np.flatnonzero(np.diff(levels) != 0.0) + 1
    starts = np.concatenate([[0.0], 0.5 * (sigma[change - 1] + sigma[change])])
    run_levels = levels[np.concatenate([[0], change])]
    pen = _Pen.from_runs(starts, run_levels, float(sigma[-1]), pen_blend)
    return _ArcSpline(smooth, sigma, closed, pen)


class _SplineBacked:
    """Mixin for frozen-dataclass paths backed by a lazily built :class:`_ArcSpline`."""

    closed: bool

    def _build(self) -> _ArcSpline:
        raise NotImplementedError

    @cached_property
    def _curve(self) -> _ArcSpline:
        return self._build()

    def __getstate__(self) -> dict[str, object]:
        # Pickle the fields only (not the lazily built caches, whose names start with "_"),
        # so pickles are small and identical whether or not the path has been evaluated.
        return {k: v for k, v in self.__dict__.items() if not k.startswith("_")}

    @property
    def length(self) -> float:
        """Arc length L (m)."""
        return self._curve.length

    def evaluate(self, s: ArrayLike) -> PathSample:
        """Evaluate at parameters ``s`` ∈ [0, 1] (flattened to N values); see PathSample."""
        return self._curve.evaluate(s)


# --------------------------------------------------------------------------------------------
# Path types
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class CirclePath:
    """uv(s) = c + r·(cos φ, sin φ), φ = φ₀ + 2π n s (counter-clockwise for n > 0).

    Exactly arc-length parameterised: L = 2π r |n|, ‖duv/ds‖ = L, d²uv/ds² = −(2π n)²(uv − c).
    Closed when n is an integer. The pen is 1 throughout.

    Parameters
    ----------
    center : (float, float)
        c (m).
    radius : float
        r (m), > 0.
    turns : float
        n, non-zero (negative runs clockwise).
    start_angle : float
        φ₀ (rad).
    """

    center: tuple[float, float] = (0.0, 0.0)
    radius: float = 0.05
    turns: float = 1.0
    start_angle: float = 0.0

    def __post_init__(self) -> None:
        _coerce_floats(self)
        object.__setattr__(self, "center", _point("center", self.center))
        _positive("radius", self.radius)
        if _finite("turns", self.turns) == 0.0:
            raise ValueError(f"turns={self.turns!r} must be non-zero")
        _finite("start_angle", self.start_angle)

    @property
    def length(self) -> float:
        """L = 2π r |n| (m)."""
        return 2.0 * math.pi * self.radius * abs(self.turns)

    @property
    def closed(self) -> bool:
        """Whether the path ends where it starts (integer number of turns)."""
        return float(self.turns).is_integer()

    def evaluate(self, s: ArrayLike) -> PathSample:
        """Evaluate at parameters ``s`` ∈ [0, 1] (flattened to N values); see PathSample."""
        s = _parameters(s)
        omega = 2.0 * math.pi * self.turns
        phi = self.start_angle + omega * s
        radial = np.column_stack([np.cos(phi), np.sin(phi)])
        tangent = np.column_stack([-np.sin(phi), np.cos(phi)])
        return PathSample(
            uv=np.asarray(self.center) + self.radius * radial,
            duv_ds=self.radius * omega * tangent,
            d2uv_ds2=-self.radius * omega * omega * radial,
            pen=np.ones(s.size),
            dpen_ds=np.zeros(s.size),
        )


@dataclass(frozen=True)
class SpiralPath(_SplineBacked):
    """Archimedean spiral r(θ) = r₀ + (r₁ − r₀)·θ/(2π n), θ ∈ [0, 2π n], about ``center``.

    c(θ) = center + r(θ)·(cos θ, sin θ), re-parameterised by arc length (see the module
    docstring). The pen is 1 throughout.

    Parameters
    ----------
    r_start, r_end : float
        r₀, r₁ (m), >= 0, not equal (equal radii are a circle: use :class:`CirclePath`).
    turns : float
        n, > 0.
    center : (float, float)
        Centre (m).
    """

    r_start: float = 0.01
    r_end: float = 0.06
    turns: float = 3.0
    center: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        _coerce_floats(self)
        object.__setattr__(self, "center", _point("center", self.center))
        for name in ("r_start", "r_end"):
            if _finite(name, getattr(self, name)) < 0.0:
                raise ValueError(f"{name}={getattr(self, name)!r} must be >= 0")
        if self.r_start == self.r_end:
            raise ValueError(
                f"r_start={self.r_start!r} and r_end={self.r_end!r} must differ "
                "(use CirclePath for a constant radius)"
            )
        _positive("turns", self.turns)

    @property
    def closed(self) -> bool:
        """A spiral is never closed."""
        return False

    def _build(self) -> _ArcSpline:
        theta_end = 2.0 * math.pi * self.turns
        rate = (self.r_end - self.r_start) / theta_end
        c = np.asarray(self.center)

        def position(theta: Array) -> Array:
            r = self.r_start + rate * theta
            return c + r[:, None] * np.column_stack([np.cos(theta), np.sin(theta)])

        def velocity(theta: Array) -> Array:
            r = self.r_start + rate * theta
            return np.column_stack(
                [rate * np.cos(theta) - r * np.sin(theta), rate * np.sin(theta) + r * np.cos(theta)]
            )

        return _analytic_spline(position, velocity, theta_end, closed=False)


@dataclass(frozen=True)
class LissajousPath(_SplineBacked):
    """Closed Lissajous curve c(τ) = center + (A_u sin(a τ + φ), A_v sin(b τ)), τ ∈ [0, 2π].

    Re-parameterised by arc length (periodic quintic spline, so C² across the closure too).
    The defaults (a, b) = (1, 2), φ = π/2 give a figure of eight. Parameters giving a point
    of zero speed (a cusp, e.g. a = b, φ = 0, a straight segment traced back and forth) are
    rejected. The pen is 1 throughout.

    Parameters
    ----------
    amplitude : (float, float)
        (A_u, A_v) (m), > 0.
    frequency : (int, int)
        (a, b), positive integers.
    phase : float
        φ (rad).
    center : (float, float)
        Centre (m).
    """

    amplitude: tuple[float, float] = (0.06, 0.04)
    frequency: tuple[int, int] = (1, 2)
    phase: float = math.pi / 2.0
    center: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        _coerce_floats(self)
        amplitude = _point("amplitude", self.amplitude)
        if min(amplitude) <= 0.0:
            raise ValueError(f"amplitude={self.amplitude!r} must have both entries > 0")
        object.__setattr__(self, "amplitude", amplitude)
        try:
            a, b = self.frequency
        except (TypeError, ValueError):
            raise ValueError(
                f"frequency={self.frequency!r} must be a pair of positive integers"
            ) from None
        if any(isinstance(x, bool) or int(x) != x or x <= 0 for x in (a, b)):
            raise ValueError(f"frequency={self.frequency!r} must be a pair of positive integers")
        object.__setattr__(self, "frequency", (int(a), int(b)))
        _finite("phase", self.phase)
        object.__setattr__(self, "center", _point("center", self.center))
        self._curve  # noqa: B018  (build now: rejects parameters that give a cusp)

    @property
    def closed(self) -> bool:
        """A Lissajous curve with integer frequencies is closed."""
        return True

    def _build(self) -> _ArcSpline:
        (au, av), (a, b), phi = self.amplitude, self.frequency, self.phase
        c = np.asarray(self.center)

        def position(tau: Array) -> Array:
            return c + np.column_stack([au * np.sin(a * tau + phi), av * np.sin(b * tau)])

        def velocity(tau: Array) -> Array:
            return np.column_stack([au * a * np.cos(a * tau + phi), av * b * np.cos(b * tau)])

        return _analytic_spline(position, velocity, 2.0 * math.pi, closed=True)


@dataclass(frozen=True)
class RasterPath(_SplineBacked):
    """Boustrophedon raster inside a ``width`` × ``height`` rectangle, with rounded turns.

    Rows run along u, alternately +u and −u, starting at the bottom-left; there are
    ⌊height/spacing⌋ + 1 rows ``spacing`` apart, centred on ``center`` in v. Consecutive rows
    are joined by semicircles of diameter ``spacing`` that touch u = ±width/2, and the
    line–arc geometry (only C¹: curvature jumps from 0 to 2/spacing) is smoothed along the arc
    length with a Gaussian of std ``spacing``/10, which makes the curvature ramp smoothly (C^∞)
    over about ±spacing/4 around each junction. The pen is 1 throughout.

    Parameters
    ----------
    width : float
        Extent in u (m), > spacing.
    height : float
        Extent in v (m), >= spacing.
    spacing : float
        Distance between rows (m), > 0.
    center : (float, float)
        Centre of the rectangle (m).
    """

    width: float = 0.12
    height: float = 0.08
    spacing: float = 0.02
    center: tuple[float, float] = (0.0, 0.0)

    def __post_init__(self) -> None:
        _coerce_floats(self)
        spacing = _positive("spacing", self.spacing)
        if _positive("width", self.width) <= spacing:
            raise ValueError(f"width={self.width!r} must be > spacing={spacing!r}")
        if _positive("height", self.height) < spacing:
            raise ValueError(f"height={self.height!r} must be >= spacing={spacing!r}")
        object.__setattr__(self, "center", _point("center", self.center))

    @property
    def closed(self) -> bool:
        """A raster is never closed."""
        return False

    @property
    def rows(self) -> int:
        """Number of rows ⌊height/spacing⌋ + 1."""
        return math.floor(self.height / self.spacing + 1e-9) + 1

    def _build(self) -> _ArcSpline:
        d, n = self.spacing, self.rows
        r = 0.5 * d
        u_end = 0.5 * self.width - r
        v0 = -0.5 * (n - 1) * d
        h = d / 200.0
        pieces: list[Array] = []
        n_line = max(math.ceil(2.0 * u_end / h), 2)
        n_arc = max(math.ceil(math.pi * r / h), 2)
        for i in range(n):
            sign = 1.0 if i % 2 == 0 else -1.0
            u = np.linspace(-sign * u_end, sign * u_end, n_line + 1)
            row = np.column_stack([u, np.full_like(u, v0 + i * d)])
            pieces.append(row if i == 0 else row[1:])
            if i < n - 1:
                # Semicircle about (sign·u_end, v_i + r), from its bottom to its top point,
                # counter-clockwise on the right end, clockwise on the left end.
                phi = np.linspace(0.0, math.pi, n_arc + 1)[1:]
                arc = np.column_stack(
                    [sign * (u_end + r * np.sin(phi)), v0 + i * d + r - r * np.cos(phi)]
                )
                pieces.append(arc)
        samples = np.vstack(pieces) + np.asarray(self.center)
        # The pieces have (nearly) uniform spacing h; resample exactly before smoothing.
        samples, _, h = _resample(samples, h)
        smooth = _gaussian_smooth(samples, 0.1 * d / h, closed=False)
        sigma = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(smooth, axis=0), axis=1))])
        return _ArcSpline(smooth, sigma, closed=False)


@dataclass(frozen=True)
class PolylinePath(_SplineBacked):
    """A polyline smoothed into a C² arc-length spline (see the module docstring).

    Parameters
    ----------
    points : sequence of (u, v)
        Vertices (m), at least 2 distinct; consecutive duplicates are dropped. Stored as a
        tuple of float pairs (hashable).
    closed : bool
        Join the last vertex back to the first (a repeated first vertex at the end is dropped).
    smoothing : float
        Gaussian std g (m) along the arc length, > 0: corners are rounded to radii of the
        order of g (≈ 0.9 g for a right angle).
    pen : tuple of float
        Pen level in [0, 1] for each segment (``len(points) − 1`` of them, ``len(points)`` if
        closed; the closing segment last), or ``()`` for 1 throughout. A closed polyline must
        have equal levels on its first and last segments.
    pen_blend : float
        Arc length (m) over which the pen blends between levels, > 0 (narrowed on short runs).
    max_turn : float
        Where the smoothed curve would turn by more than this (rad, in (0, π)) within the
        smoothing window, a loop of radius 2g is inserted (see :func:`_smooth_polyline`).
    """

    points: tuple[tuple[float, float], ...]
    closed: bool = False
    smoothing: float = 0.002
    pen: tuple[float, ...] = ()
    pen_blend: float = 0.005
    max_turn: float = math.radians(110.0)

    def __post_init__(self) -> None:
        _coerce_floats(self)
        try:
            pts = [_point(f"points[{i}]", p) for i, p in enumerate(self.points)]
        except TypeError:
            raise ValueError(f"points={self.points!r} must be a sequence of (u, v) pairs") from None
        if self.closed and len(pts) > 2 and pts[-1] == pts[0]:
            pts.pop()
        pen = tuple(_finite(f"pen[{i}]", x) for i, x in enumerate(self.pen))
        repeated = [i for i in range(1, len(pts)) if pts[i] == pts[i - 1]]
        if pen and repeated:
            raise ValueError(
                f"points has repeated consecutive vertices at indices {repeated}; "
                "remove them when giving pen levels"
            )
        pts = [p for i, p in enumerate(pts) if i not in set(repeated)]
        if len(pts) < 2:
            raise ValueError(f"points={self.points!r} must contain at least 2 distinct vertices")
        n_segments = len(pts) - (0 if self.closed else 1)
        if pen:
            if len(pen) != n_segments:
                raise ValueError(
                    f"pen has {len(pen)} values; expected one per segment ({n_segments}) or ()"
                )
            if any(not 0.0 <= x <= 1.0 for x in pen):
                raise ValueError(f"pen={pen!r} values must be in [0, 1]")
            if self.closed and pen[0] != pen[-1]:
                raise ValueError(
                    f"pen={pen!r}: a closed polyline needs equal first and last levels"
                )
        object.__setattr__(self, "points", tuple(pts))
        object.__setattr__(self, "pen", pen)
        _positive("smoothing", self.smoothing)
        _positive("pen_blend", self.pen_blend)
        turn = _finite("max_turn", self.max_turn)
        if not 0.0 < turn < math.pi:
            raise ValueError(f"max_turn={turn!r} must be in (0, π) rad")

    def _build(self) -> _ArcSpline:
        pts = np.asarray(self.points, dtype=float)
        n_segments = len(pts) - (0 if self.closed else 1)
        pen = np.asarray(self.pen) if self.pen else np.ones(n_segments)
        return _smooth_polyline(
            pts, self.closed, self.smoothing, pen, self.pen_blend, self.max_turn
        )


#: Names accepted by :func:`make_path`.
PATH_NAMES: tuple[str, ...] = ("circle", "raster", "spiral", "lissajous", "text")


def make_path(name: str) -> Path2D:
    """The default path called ``name`` (one of :data:`PATH_NAMES`)."""
    from ortho_gym.reference.text import TextPath

    factories: dict[str, Callable[[], Path2D]] = {
        "circle": CirclePath,
        "raster": RasterPath,
        "spiral": SpiralPath,
        "lissajous": LissajousPath,
        "text": TextPath,
    }
    if name not in factories:
        raise ValueError(f"unknown path {name!r}; valid names: {', '.join(PATH_NAMES)}")
    return factories[name]()

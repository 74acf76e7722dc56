"""Arc-length splines shared by the planar paths (:mod:`.paths`) and the text path (:mod:`.text`).

* :class:`PathSample`: a path evaluated at N parameters (uv and its derivatives, the pen).
* :class:`Pen`: the pen signal p(s), 1 while working, lower on connecting moves, C².
* :class:`ArcSpline`: uv(σ) as an interpolating B-spline against the arc length σ.
* :func:`analytic_spline`: an analytic curve c(τ) re-parameterised by its arc length.
* :func:`smooth_polyline`: a polyline made C^∞ by Gaussian smoothing along its arc length,
  with small loops inserted at corners too sharp to round within the smoothing length.
* :class:`SplineBacked`: the base of paths evaluated from an :class:`ArcSpline`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from ortho_gym.reference.timing import smoothstep
from ortho_gym.type_aliases import Array

if TYPE_CHECKING:
    from scipy.interpolate import BSpline

# scipy is imported where it is used, not at import time: `import ortho_gym` registers the ids
# without it (scipy.interpolate, .integrate and .ndimage together cost about a second).

#: Spacing (m) of the arc-length table used to build spline-backed analytic paths.
TABLE_SPACING = 5e-4
#: Bounds on the number of table points of a spline-backed path.
MIN_SAMPLES, MAX_SAMPLES = 256, 200_000
#: Tolerance on s outside [0, 1] that is silently clipped (round-off from time scalings).
S_TOLERANCE = 1e-9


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


def unit_parameters(s: ArrayLike) -> Array:
    s = np.asarray(s, dtype=float).reshape(-1)
    if s.size and (
        not np.all(np.isfinite(s)) or s.min() < -S_TOLERANCE or s.max() > 1.0 + S_TOLERANCE
    ):
        raise ValueError(
            f"path parameter s must lie in [0, 1], got values in [{s.min()!r}, {s.max()!r}]"
        )
    return np.clip(s, 0.0, 1.0)


# --------------------------------------------------------------------------------------------
# Pen signal
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Pen:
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
    def from_runs(cls, starts: Array, levels: Array, total: float, blend: float) -> Pen:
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


FULL_PEN = Pen()


# --------------------------------------------------------------------------------------------
# Spline-backed curves
# --------------------------------------------------------------------------------------------


class ArcSpline:
    """uv(σ) as a quintic B-spline in arc length σ ∈ [0, L], with a pen signal."""

    def __init__(self, points: Array, sigma: Array, closed: bool, pen: Pen = FULL_PEN) -> None:
        points = np.array(points, dtype=float)
        if closed:
            points[-1] = points[0]
        keep = np.concatenate([[True], np.diff(sigma) > 1e-12])
        from scipy.interpolate import make_interp_spline

        self.spline: BSpline = make_interp_spline(
            sigma[keep], points[keep], k=5, bc_type="periodic" if closed else None
        )
        self.length = float(sigma[-1])
        self.pen = pen

    def transformed(self, scale: float, offset: Array) -> ArcSpline:
        """The curve scale·uv(σ/scale) + offset (a similarity keeps arc-length uniformity).

        B-splines are affine invariant: scaling the knots and mapping the coefficients
        c ↦ scale·c + offset gives the transformed curve exactly.
        """
        out = object.__new__(ArcSpline)
        from scipy.interpolate import BSpline

        out.spline = BSpline(self.spline.t * scale, self.spline.c * scale + offset, self.spline.k)
        out.length = self.length * scale
        pen = self.pen
        out.pen = Pen(pen.first, pen.breaks * scale, pen.jumps, pen.widths * scale)
        return out

    def evaluate(self, s: ArrayLike) -> PathSample:
        s = unit_parameters(s)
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


def check_regular(velocity: Callable[[Array], Array], tau_end: float) -> float:
    """Refuse a curve with a point of (nearly) zero speed; returns its length estimate (m).

    ‖c′(τ)‖ on 8193 points of [0, τ_end]: a minimum ≤ 1 % of the mean is a cusp
    (``ValueError``); the trapezoidal sum of the speeds is the length estimate that sizes
    :func:`analytic_spline`'s table. numpy only, so a path checks itself at construction and
    builds its spline (with scipy) when it is first evaluated.
    """
    coarse = np.linspace(0.0, tau_end, 8193)
    speed = np.linalg.norm(velocity(coarse), axis=1)
    if speed.min() <= 1e-2 * speed.mean():
        raise ValueError(
            "the curve has a point of (nearly) zero speed, a cusp (min/mean speed "
            f"{speed.min() / speed.mean():.2g} <= 0.01); change its parameters "
            "(e.g. the Lissajous phase) so that it is regular"
        )
    return float(np.sum(0.5 * (speed[1:] + speed[:-1]) * np.diff(coarse)))


def analytic_spline(
    position: Callable[[Array], Array],
    velocity: Callable[[Array], Array],
    tau_end: float,
    closed: bool,
) -> ArcSpline:
    """Arc-length quintic spline of an analytic regular curve c(τ), τ ∈ [0, τ_end].

    σ_i = ∫₀^{τ_i} ‖c′(τ)‖ dτ by cumulative Simpson on a fine grid, then c(τ_i) is
    interpolated against σ_i.
    """
    estimate = check_regular(velocity, tau_end)
    n = int(np.clip(math.ceil(estimate / TABLE_SPACING), MIN_SAMPLES, MAX_SAMPLES))
    tau = np.linspace(0.0, tau_end, 2 * (n // 2) + 1)
    speed = np.linalg.norm(velocity(tau), axis=1)
    from scipy.integrate import cumulative_simpson

    sigma = cumulative_simpson(speed, x=tau, initial=0.0)
    return ArcSpline(position(tau), sigma, closed)


def resample(points: Array, spacing: float) -> tuple[Array, Array, Array]:
    """Uniform arc-length resampling of a polyline.

    Returns the samples (n+1, 2), the cumulative chord length of the input vertices and the
    uniform spacing actually used (≤ ``spacing``).
    """
    chord = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(points, axis=0), axis=1))])
    total = chord[-1]
    n = math.ceil(total / spacing)
    if n > MAX_SAMPLES:
        raise ValueError(
            f"path too long for its smoothing length ({total:.3g} m at a spacing of "
            f"{spacing:.3g} m needs {n} samples, at most {MAX_SAMPLES}); increase smoothing"
        )
    n = max(n, 16)
    grid = np.linspace(0.0, total, n + 1)
    samples = np.column_stack([np.interp(grid, chord, points[:, k]) for k in range(2)])
    return samples, chord, total / n


def gaussian_smooth(samples: Array, width: float, closed: bool) -> Array:
    """Convolve uniformly spaced samples with a Gaussian of std ``width`` samples.

    Closed curves (the last sample repeats the first) wrap around; open curves are padded by
    point reflection about their end points (2·p₀ − p_k), which keeps the end points and any
    straight end segment unchanged.
    """
    from scipy.ndimage import gaussian_filter1d

    if closed:
        smooth = gaussian_filter1d(samples[:-1], width, axis=0, mode="wrap")
        return np.vstack([smooth, smooth[:1]])
    pad = min(math.ceil(4.0 * width) + 1, len(samples) - 1)
    head = 2.0 * samples[0] - samples[pad:0:-1]
    tail = 2.0 * samples[-1] - samples[-2 : -pad - 2 : -1]
    padded = np.vstack([head, samples, tail])
    smooth = gaussian_filter1d(padded, width, axis=0, mode="nearest")
    return smooth[pad : pad + len(samples)]


def resample_levels(points: Array, levels: Array, spacing: float) -> tuple[Array, Array]:
    """Uniform arc-length resampling of a polyline, with the level of the segment each
    sample lies on (a sample on a vertex takes the level of the segment that starts there)."""
    samples, chord, h = resample(points, spacing)
    position = np.arange(len(samples)) * h
    segment = np.clip(np.searchsorted(chord, position, side="right") - 1, 0, len(levels) - 1)
    return samples, np.asarray(levels, dtype=float)[segment]


def sharp_corners(speed: Array, min_speed: float) -> list[int]:
    """Indices of the slowest interval in each run of intervals with ``speed < min_speed``."""
    slow = np.concatenate([[False], speed < min_speed, [False]])
    edges = np.flatnonzero(np.diff(slow.astype(int)))
    return [int(a + np.argmin(speed[a:b])) for a, b in zip(edges[::2], edges[1::2], strict=True)]


def insert_loops(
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


def smooth_polyline(
    points: Array,
    closed: bool,
    smoothing: float,
    segment_pen: Array,
    pen_blend: float,
    max_turn: float,
) -> ArcSpline:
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
    samples, levels = resample_levels(points, segment_pen, g / 10.0)
    h = float(np.linalg.norm(samples[1] - samples[0]))
    min_speed = math.cos(0.5 * max_turn)
    for _ in range(4):
        smooth = gaussian_smooth(samples, g / h, closed)
        speed = np.linalg.norm(np.diff(smooth, axis=0), axis=1) / np.maximum(
            np.linalg.norm(np.diff(samples, axis=0), axis=1), 1e-300
        )
        corners = sharp_corners(speed, min_speed)
        if not corners:
            break
        samples, levels = insert_loops(
            samples, levels, corners, 2.0 * g, round(2.0 * g / h), closed
        )
    else:
        smooth = gaussian_smooth(samples, g / h, closed)
    sigma = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(smooth, axis=0), axis=1))])
    # Pen runs: a level change between samples j−1 and j is placed midway between them.
    change = np.flatnonzero(np.diff(levels) != 0.0) + 1
    starts = np.concatenate([[0.0], 0.5 * (sigma[change - 1] + sigma[change])])
    run_levels = levels[np.concatenate([[0], change])]
    pen = Pen.from_runs(starts, run_levels, float(sigma[-1]), pen_blend)
    return ArcSpline(smooth, sigma, closed, pen)


class SplineBacked:
    """Mixin for frozen-dataclass paths backed by a lazily built :class:`ArcSpline`."""

    closed: bool

    def _build(self) -> ArcSpline:
        raise NotImplementedError

    @cached_property
    def _curve(self) -> ArcSpline:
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

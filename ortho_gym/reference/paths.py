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
  loop) and the smoothing is redone; see :func:`smooth_polyline`.

Derivatives come from the spline (exact derivatives of the interpolant), never from finite
differences: duv/ds = L·duv/dσ, d²uv/ds² = L²·d²uv/dσ².
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike

from ortho_gym.reference.checks import check_finite, check_point, check_positive, coerce_floats
from ortho_gym.reference.splines import (
    ArcSpline,
    PathSample,
    SplineBacked,
    analytic_spline,
    check_regular,
    gaussian_smooth,
    resample,
    smooth_polyline,
    unit_parameters,
)
from ortho_gym.reference.text import TextPath
from ortho_gym.type_aliases import Array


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
        coerce_floats(self)
        object.__setattr__(self, "center", check_point("center", self.center))
        check_positive("radius", self.radius)
        if check_finite("turns", self.turns) == 0.0:
            raise ValueError(f"turns={self.turns!r} must be non-zero")
        check_finite("start_angle", self.start_angle)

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
        s = unit_parameters(s)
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
class SpiralPath(SplineBacked):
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
        coerce_floats(self)
        object.__setattr__(self, "center", check_point("center", self.center))
        for name in ("r_start", "r_end"):
            if check_finite(name, getattr(self, name)) < 0.0:
                raise ValueError(f"{name}={getattr(self, name)!r} must be >= 0")
        if self.r_start == self.r_end:
            raise ValueError(
                f"r_start={self.r_start!r} and r_end={self.r_end!r} must differ "
                "(use CirclePath for a constant radius)"
            )
        check_positive("turns", self.turns)

    @property
    def closed(self) -> bool:
        """A spiral is never closed."""
        return False

    def _build(self) -> ArcSpline:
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

        return analytic_spline(position, velocity, theta_end, closed=False)


@dataclass(frozen=True)
class LissajousPath(SplineBacked):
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
        coerce_floats(self)
        amplitude = check_point("amplitude", self.amplitude)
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
        check_finite("phase", self.phase)
        object.__setattr__(self, "center", check_point("center", self.center))
        check_regular(self._velocity, 2.0 * math.pi)  # a cusp is refused now, not at first use

    @property
    def closed(self) -> bool:
        """A Lissajous curve with integer frequencies is closed."""
        return True

    def _position(self, tau: Array) -> Array:
        (au, av), (a, b), phi = self.amplitude, self.frequency, self.phase
        c = np.asarray(self.center)
        return c + np.column_stack([au * np.sin(a * tau + phi), av * np.sin(b * tau)])

    def _velocity(self, tau: Array) -> Array:
        (au, av), (a, b), phi = self.amplitude, self.frequency, self.phase
        return np.column_stack([au * a * np.cos(a * tau + phi), av * b * np.cos(b * tau)])

    def _build(self) -> ArcSpline:
        return analytic_spline(self._position, self._velocity, 2.0 * math.pi, closed=True)


@dataclass(frozen=True)
class RasterPath(SplineBacked):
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
        coerce_floats(self)
        spacing = check_positive("spacing", self.spacing)
        if check_positive("width", self.width) <= spacing:
            raise ValueError(f"width={self.width!r} must be > spacing={spacing!r}")
        if check_positive("height", self.height) < spacing:
            raise ValueError(f"height={self.height!r} must be >= spacing={spacing!r}")
        object.__setattr__(self, "center", check_point("center", self.center))

    @property
    def closed(self) -> bool:
        """A raster is never closed."""
        return False

    @property
    def rows(self) -> int:
        """Number of rows ⌊height/spacing⌋ + 1."""
        return math.floor(self.height / self.spacing + 1e-9) + 1

    def _build(self) -> ArcSpline:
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
        samples, _, h = resample(samples, h)
        smooth = gaussian_smooth(samples, 0.1 * d / h, closed=False)
        sigma = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(smooth, axis=0), axis=1))])
        return ArcSpline(smooth, sigma, closed=False)


@dataclass(frozen=True)
class PolylinePath(SplineBacked):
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
        smoothing window, a loop of radius 2g is inserted (see :func:`smooth_polyline`).
    """

    points: tuple[tuple[float, float], ...]
    closed: bool = False
    smoothing: float = 0.002
    pen: tuple[float, ...] = ()
    pen_blend: float = 0.005
    max_turn: float = math.radians(110.0)

    def __post_init__(self) -> None:
        coerce_floats(self)
        try:
            pts = [check_point(f"points[{i}]", p) for i, p in enumerate(self.points)]
        except TypeError:
            raise ValueError(f"points={self.points!r} must be a sequence of (u, v) pairs") from None
        if self.closed and len(pts) > 2 and pts[-1] == pts[0]:
            pts.pop()
        pen = tuple(check_finite(f"pen[{i}]", x) for i, x in enumerate(self.pen))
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
        check_positive("smoothing", self.smoothing)
        check_positive("pen_blend", self.pen_blend)
        turn = check_finite("max_turn", self.max_turn)
        if not 0.0 < turn < math.pi:
            raise ValueError(f"max_turn={turn!r} must be in (0, π) rad")

    def _build(self) -> ArcSpline:
        pts = np.asarray(self.points, dtype=float)
        n_segments = len(pts) - (0 if self.closed else 1)
        pen = np.asarray(self.pen) if self.pen else np.ones(n_segments)
        return smooth_polyline(pts, self.closed, self.smoothing, pen, self.pen_blend, self.max_turn)


#: Names accepted by :func:`make_path`.
PATH_NAMES: tuple[str, ...] = ("circle", "raster", "spiral", "lissajous", "text")


def make_path(name: str) -> Path2D:
    """The default path called ``name`` (one of :data:`PATH_NAMES`)."""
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

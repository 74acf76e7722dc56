"""Writing a word with a Hershey stroke font as one C² tool path.

The strokes of the word (from the ``Hershey-Fonts`` package, y flipped to point up) are
chained in drawing order into a single polyline. Where a stroke ends where the next begins
(as in the joined-up ``scripts`` font) the pen simply continues; otherwise a *connecting move*
with pen level ``connect_pen`` runs from the end of one stroke to the start of the next, so the
tool never leaves the surface. A connecting move is a cubic Hermite curve that leaves the
stroke along its last direction and enters the next stroke along its first direction (tangent
length min(chord, 0.3·text height)), so it adds no corner of its own.

The polyline is scaled so that its bounding box is ``height`` tall and smoothed into a C²
arc-length spline by :func:`~ortho_gym.reference.paths.smooth_polyline` (Gaussian corner
rounding with std g = ``smoothing``·``height``; small loops of radius 2g wherever the
smoothed curve would turn by more than ``max_turn`` within the smoothing window, e.g. the
reversal at the top of a ``t``). The smoothed curve is then scaled and translated so that its
bounding box is exactly ``height`` tall and centred on ``center``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cache, cached_property

import numpy as np
from HersheyFonts import HersheyFonts

from ortho_gym.reference.checks import check_finite, check_point, check_positive, coerce_floats
from ortho_gym.reference.splines import ArcSpline, SplineBacked, smooth_polyline
from ortho_gym.type_aliases import Array

#: Stroke endpoints closer than this (font units) are treated as joined.
_JOIN_TOLERANCE = 1e-6
#: Interior points sampled on each connecting move.
_CONNECT_POINTS = 24
#: Cap on a connecting move's Hermite tangent length, as a fraction of the text height.
_TANGENT_CAP = 0.3


@cache
def font_names() -> tuple[str, ...]:
    """Names of the built-in Hershey fonts (e.g. ``"scripts"``, ``"cursive"``, ``"futural"``)."""
    return tuple(HersheyFonts().default_font_names)


@cache
def _load_font(font: str) -> HersheyFonts:
    if font not in font_names():
        raise ValueError(f"unknown font {font!r}; valid fonts: {', '.join(font_names())}")
    hershey = HersheyFonts()
    hershey.load_default_font(font)
    return hershey


def text_strokes(text: str, font: str) -> list[Array]:
    """The strokes of ``text`` in ``font``, in font units with y up, each an (n, 2) array.

    Raises
    ------
    ValueError
        If the font is unknown, the text has characters the font lacks, or draws nothing.
    """
    hershey = _load_font(font)
    glyphs = hershey.all_glyphs
    missing = sorted({c for c in text if c not in glyphs})
    if missing:
        raise ValueError(
            f"font {font!r} has no glyph for {''.join(missing)!r} in text {text!r}; it covers "
            f"{''.join(sorted(glyphs))!r}"
        )
    strokes = [np.asarray(s, dtype=float) * [1.0, -1.0] for s in hershey.strokes_for_text(text)]
    strokes = [s for s in strokes if len(s) > 0]
    if not strokes:
        raise ValueError(f"text {text!r} draws nothing in font {font!r}")
    return strokes


def _direction(points: Array, at_end: bool) -> Array | None:
    """Unit direction of a stroke's first (or last) non-degenerate segment; None if a dot."""
    steps = np.diff(points, axis=0)
    steps = steps[np.linalg.norm(steps, axis=1) > _JOIN_TOLERANCE]
    if len(steps) == 0:
        return None
    d = steps[-1] if at_end else steps[0]
    return d / np.linalg.norm(d)


def connecting_move(
    start: Array, d_start: Array | None, end: Array, d_end: Array | None, max_tangent: float
) -> Array:
    """Interior points of a cubic Hermite curve from ``start`` to ``end`` (both excluded).

    P(τ) = h₀₀(τ) P₀ + h₁₀(τ) λ d₀ + h₀₁(τ) P₁ + h₁₁(τ) λ d₁, τ ∈ [0, 1], with
    λ = min(‖P₁ − P₀‖, ``max_tangent``) (the cap keeps long moves from bulging far out):
    it leaves the previous stroke along its last direction d₀ and enters the next stroke along
    its first direction d₁, so the pen-up move adds no corner (a missing direction, for a
    one-point stroke, is replaced by the chord direction).
    """
    chord = end - start
    length = float(np.linalg.norm(chord))
    d0 = chord / length if d_start is None else d_start
    d1 = chord / length if d_end is None else d_end
    tangent = min(length, max_tangent)
    from scipy.interpolate import CubicHermiteSpline  # at use: keeps `import ortho_gym` light

    curve = CubicHermiteSpline([0.0, 1.0], np.vstack([start, end]), tangent * np.vstack([d0, d1]))
    return curve(np.linspace(0.0, 1.0, _CONNECT_POINTS + 2)[1:-1])


def chain_strokes(strokes: list[Array], max_tangent: float = math.inf) -> tuple[Array, Array]:
    """Chain strokes into one polyline with connecting moves.

    ``max_tangent`` caps the Hermite tangent length of the connecting moves (same units as the
    strokes).

    Returns the vertices (M, 2) and a flag per segment (M − 1,): True on stroke segments,
    False on the connecting moves (see :func:`connecting_move`) between a stroke's end and the
    next stroke's start (omitted when they coincide). Repeated consecutive vertices are
    dropped.
    """
    points: list[Array] = []
    drawing: list[bool] = []
    previous: Array | None = None
    for stroke in strokes:
        if previous is not None and np.linalg.norm(stroke[0] - previous[-1]) > _JOIN_TOLERANCE:
            move = connecting_move(
                previous[-1],
                _direction(previous, True),
                stroke[0],
                _direction(stroke, False),
                max_tangent,
            )
            for p in move:
                points.append(p)
                drawing.append(False)
            drawing.append(False)  # the move's last segment, into the stroke's first point
            points.append(stroke[0])
        for p in stroke:
            if points and np.linalg.norm(p - points[-1]) <= _JOIN_TOLERANCE:
                continue
            if points:
                drawing.append(True)
            points.append(p)
        previous = stroke
    if len(points) < 2:
        raise ValueError("the text's strokes must span at least two distinct points")
    return np.array(points), np.array(drawing, dtype=bool)


@dataclass(frozen=True)
class TextPath(SplineBacked):
    """A word written in a Hershey stroke font, as one C² path with pen signal.

    Parameters
    ----------
    text : str
        The word (characters the font has; spaces allowed between words).
    font : str
        A Hershey font name (see :func:`font_names`); the default ``"scripts"`` is joined-up
        script, so letters connect without connecting moves.
    height : float
        Height (m) of the path's bounding box, > 0; the width follows the font's proportions.
    center : (float, float)
        Centre (m) of the bounding box.
    connect_pen : float
        Pen level on connecting moves, in [0, 1] (strokes have pen 1).
    smoothing : float
        Corner-rounding length as a fraction of ``height``, > 0 (Gaussian std g =
        smoothing·height; corners get radii of the order of g).
    pen_blend : float
        Arc length of the pen transitions as a fraction of ``height``, > 0.
    max_turn : float
        Where the smoothed curve would turn by more than this (rad, in (0, π)) within the
        smoothing window, a loop of radius 2g is inserted.
    """

    text: str = "ortho"
    font: str = "scripts"
    height: float = 0.04
    center: tuple[float, float] = (0.0, 0.0)
    connect_pen: float = 0.0
    smoothing: float = 0.025
    pen_blend: float = 0.1
    max_turn: float = math.radians(110.0)

    def __post_init__(self) -> None:
        coerce_floats(self)
        if not isinstance(self.text, str) or not self.text.strip():
            raise ValueError(f"text={self.text!r} must be a non-empty string")
        if not isinstance(self.font, str) or self.font not in font_names():
            raise ValueError(f"unknown font {self.font!r}; valid fonts: {', '.join(font_names())}")
        check_positive("height", self.height)
        object.__setattr__(self, "center", check_point("center", self.center))
        if not 0.0 <= check_finite("connect_pen", self.connect_pen) <= 1.0:
            raise ValueError(f"connect_pen={self.connect_pen!r} must be in [0, 1]")
        check_positive("smoothing", self.smoothing)
        check_positive("pen_blend", self.pen_blend)
        turn = check_finite("max_turn", self.max_turn)
        if not 0.0 < turn < math.pi:
            raise ValueError(f"max_turn={turn!r} must be in (0, π) rad")
        # Validate the characters and the drawing's height now; the strokes are chained (and
        # scipy imported) only when the path is first evaluated.
        if float(np.ptp(np.vstack(text_strokes(self.text, self.font))[:, 1])) <= 0.0:
            raise ValueError(f"text {self.text!r} has zero height in font {self.font!r}")

    @property
    def closed(self) -> bool:
        """A text path is open."""
        return False

    @cached_property
    def _polyline(self) -> tuple[Array, Array]:
        """The chained strokes (M, 2) before smoothing, in metres (bounding box scaled to
        ``height`` and centred; the final curve is rescaled once more), and the per-segment pen
        levels (M − 1,): 1 on strokes, ``connect_pen`` on connecting moves."""
        strokes = text_strokes(self.text, self.font)
        every = np.vstack(strokes)
        extent = float(np.ptp(every[:, 1]))
        if extent <= 0.0:
            raise ValueError(f"text {self.text!r} has zero height in font {self.font!r}")
        points, drawing = chain_strokes(strokes, _TANGENT_CAP * extent)
        lo, hi = points.min(axis=0), points.max(axis=0)
        scale = self.height / (hi[1] - lo[1])
        points = (points - 0.5 * (lo + hi)) * scale + np.asarray(self.center)
        return points, np.where(drawing, 1.0, self.connect_pen)

    def _build(self) -> ArcSpline:
        points, pen = self._polyline
        c = np.asarray(self.center)
        g = self.smoothing * self.height
        curve = smooth_polyline(points, False, g, pen, self.pen_blend * self.height, self.max_turn)
        # Rescale the smoothed curve so its bounding box is exactly `height` tall about
        # `center` (smoothing and loops change the extent slightly). A similarity transform
        # of an arc-length spline is an arc-length spline of the scaled length.
        dense = curve.spline(np.linspace(0.0, curve.length, 20_001))
        lo, hi = dense.min(axis=0), dense.max(axis=0)
        scale = self.height / (hi[1] - lo[1])
        return curve.transformed(scale, c - scale * 0.5 * (lo + hi))

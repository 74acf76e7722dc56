"""Tests of the Hershey-font text path."""

from __future__ import annotations

import numpy as np
import pytest

from ortho_gym.reference.paths import Path2D, make_path
from ortho_gym.reference.text import TextPath, chain_strokes, font_names, text_strokes


def _fine(n: int = 100_001) -> np.ndarray:
    return np.linspace(0.0, 1.0, n)


@pytest.fixture(scope="module")
def default_text() -> TextPath:
    return TextPath()


def test_default_is_make_path_text(default_text: TextPath) -> None:
    assert make_path("text") == default_text
    assert isinstance(default_text, Path2D)
    assert default_text.font == "scripts" and default_text.text == "ortho"


@pytest.mark.parametrize(
    ("text", "font", "height", "center"),
    [
        ("ortho", "scripts", 0.04, (0.0, 0.0)),
        ("polish", "cursive", 0.06, (0.01, -0.02)),
        ("Hi there", "futural", 0.03, (-0.05, 0.03)),
    ],
)
def test_bounding_box_height_and_centre(
    text: str, font: str, height: float, center: tuple[float, float]
) -> None:
    path = TextPath(text=text, font=font, height=height, center=center)
    uv = path.evaluate(_fine()).uv
    lo, hi = uv.min(axis=0), uv.max(axis=0)
    assert hi[1] - lo[1] == pytest.approx(height, rel=1e-4)
    np.testing.assert_allclose(0.5 * (lo + hi), center, atol=1e-5 * height)
    # Within its bounding box (centred, `height` tall), and wider than tall for a word.
    width = hi[0] - lo[0]
    assert width > height
    assert np.all(np.abs(uv[:, 1] - center[1]) <= 0.5 * height * (1 + 1e-4))
    assert np.all(np.abs(uv[:, 0] - center[0]) <= 0.5 * width * (1 + 1e-4))


def test_c2_and_arc_length_uniform(default_text: TextPath) -> None:
    e = default_text.evaluate(_fine())
    L = default_text.length
    speed = np.linalg.norm(e.duv_ds, axis=1)
    assert np.abs(speed / L - 1.0).max() < 2e-3
    assert np.abs(np.diff(e.d2uv_ds2, axis=0)).max() < 0.02 * np.abs(e.d2uv_ds2).max()
    # Corners are rounded: radius of curvature no smaller than ~g/2, g = 0.025·height.
    cross = e.duv_ds[:, 0] * e.d2uv_ds2[:, 1] - e.duv_ds[:, 1] * e.d2uv_ds2[:, 0]
    assert 1.0 / np.max(np.abs(cross) / speed**3) > 0.5 * 0.025 * 0.04 * 0.8


def test_derivatives_match_finite_differences(default_text: TextPath) -> None:
    s = np.linspace(0.01, 0.99, 3001)
    ds = 1e-6
    lo, mid, hi = (default_text.evaluate(x) for x in (s - ds, s, s + ds))
    np.testing.assert_allclose(
        mid.duv_ds, (hi.uv - lo.uv) / (2 * ds), atol=1e-6 * np.abs(mid.duv_ds).max()
    )
    np.testing.assert_allclose(
        mid.d2uv_ds2, (hi.duv_ds - lo.duv_ds) / (2 * ds), atol=1e-4 * np.abs(mid.d2uv_ds2).max()
    )
    np.testing.assert_allclose(
        mid.dpen_ds, (hi.pen - lo.pen) / (2 * ds), atol=1e-4 * np.abs(mid.dpen_ds).max()
    )


def test_pen_marks_connecting_moves(default_text: TextPath) -> None:
    e = default_text.evaluate(_fine())
    assert e.pen.min() >= 0.0 and e.pen.max() <= 1.0
    # "ortho" in the joined-up script: the t's stem and crossbar need connecting moves, but
    # most of the path is drawn.
    assert np.any(e.pen < 1e-9)
    drawn = np.mean(e.pen > 0.5)
    assert 0.6 < drawn < 0.95
    assert e.pen[0] == pytest.approx(1.0) and e.pen[-1] == pytest.approx(1.0)
    # A lighter, non-zero level on connecting moves.
    light = TextPath(connect_pen=0.3).evaluate(_fine(20_001)).pen
    assert light.min() == pytest.approx(0.3)


def test_joined_script_needs_no_connecting_moves_between_letters() -> None:
    points, drawing = chain_strokes(text_strokes("or", "scripts"))
    assert drawing.all()
    assert len(points) == len(drawing) + 1


def test_chain_strokes_connects_separate_strokes() -> None:
    strokes = [np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([[1.0, 1.0], [0.0, 1.0]])]
    points, drawing = chain_strokes(strokes)
    assert drawing[0] and not drawing[1:-1].any() and drawing[-1]
    np.testing.assert_allclose(points[0], (0, 0))
    np.testing.assert_allclose(points[-1], (0, 1))
    # The connecting move leaves along +x and arrives heading −x: it bulges out to x > 1.
    assert points[:, 0].max() > 1.05


def test_text_is_recognisable_shape() -> None:
    """Letters keep their place: 'o' and 'l' in futural sit where the font draws them."""
    path = TextPath(text="ol", font="futural", height=0.05)
    uv = path.evaluate(_fine(20_001)).uv
    raw = np.vstack(text_strokes("ol", "futural"))

    # Normalise both to their bounding boxes and compare nearest distances (the path must pass
    # near every stroke vertex and never wander far from the strokes).
    def normalise(p: np.ndarray) -> np.ndarray:
        return (p - p.min(axis=0)) / np.ptp(p[:, 1])

    a, b = normalise(uv), normalise(raw)
    d = np.linalg.norm(a[:, None, :] - b[None, ::1, :], axis=2)
    assert d.min(axis=0).max() < 0.1  # every stroke vertex is close to the path


def test_hashable() -> None:
    a, b = TextPath(text="ab"), TextPath(text="ab")
    assert a == b and hash(a) == hash(b)
    assert {a: 1}[b] == 1
    assert TextPath(text="ab", height=0.05) != a


def test_fonts_listed() -> None:
    names = font_names()
    assert {"scripts", "cursive", "futural"} <= set(names)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"font": "comic-sans"}, "valid fonts: .*scripts"),
        ({"text": "naïve"}, "ï"),
        ({"text": "a\nb"}, "no glyph"),
        ({"text": ""}, "non-empty"),
        ({"text": "   "}, "non-empty"),
        ({"height": 0.0}, "height"),
        ({"connect_pen": 1.5}, "connect_pen"),
        ({"smoothing": -0.1}, "smoothing"),
        ({"center": (0.0, float("inf"))}, "center"),
    ],
)
def test_bad_input_raises(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        TextPath(**kwargs)

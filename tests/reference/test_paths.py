"""Tests of the 2-D paths: C² continuity, arc-length uniformity, pen signal, validation."""

from __future__ import annotations

import itertools
import math
import pickle

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ortho_gym.reference.paths import (
    PATH_NAMES,
    CirclePath,
    LissajousPath,
    Path2D,
    PolylinePath,
    RasterPath,
    SpiralPath,
    make_path,
)

EXTRA_PATHS: dict[str, Path2D] = {
    "circle_partial": CirclePath(center=(0.01, -0.02), radius=0.03, turns=1.5, start_angle=0.3),
    "circle_cw": CirclePath(turns=-2.0),
    "spiral_from_centre": SpiralPath(r_start=0.0, r_end=0.05, turns=2.0, center=(0.02, 0.0)),
    "spiral_inward": SpiralPath(r_start=0.08, r_end=0.02, turns=2.5),
    "lissajous_3_2": LissajousPath(amplitude=(0.05, 0.05), frequency=(3, 2), phase=math.pi / 2),
    "raster_wide": RasterPath(width=0.2, height=0.1, spacing=0.025, center=(0.01, 0.02)),
    "square": PolylinePath(
        points=((0.0, 0.0), (0.05, 0.0), (0.05, 0.05), (0.0, 0.05)), closed=True, smoothing=0.003
    ),
    "zigzag_pen": PolylinePath(
        points=((0.0, 0.0), (0.05, 0.0), (0.0, 0.01), (0.05, 0.02)), pen=(1.0, 0.0, 1.0)
    ),
}
ALL_PATHS: dict[str, Path2D] = {name: make_path(name) for name in PATH_NAMES} | EXTRA_PATHS


def _fine(n: int = 100_001) -> np.ndarray:
    return np.linspace(0.0, 1.0, n)


def _check_derivatives(path: Path2D) -> None:
    """duv/ds, d²uv/ds² and dpen/ds equal central differences of uv, duv/ds and pen."""
    s = np.linspace(0.01, 0.99, 2001)
    ds = 1e-6
    lo, mid, hi = path.evaluate(s - ds), path.evaluate(s), path.evaluate(s + ds)
    d1_fd = (hi.uv - lo.uv) / (2 * ds)
    d2_fd = (hi.duv_ds - lo.duv_ds) / (2 * ds)
    dp_fd = (hi.pen - lo.pen) / (2 * ds)
    scale1 = np.abs(mid.duv_ds).max()
    scale2 = np.abs(mid.d2uv_ds2).max()
    np.testing.assert_allclose(mid.duv_ds, d1_fd, atol=1e-6 * scale1 + 1e-9 * path.length)
    # the last term is the round-off of differencing duv/ds (spline evaluation carries a
    # relative error up to ~1e-13; differenced over 2·ds it becomes ~1e-13·|duv/ds|/ds)
    roundoff = 1e-12 * scale1 / ds
    np.testing.assert_allclose(
        mid.d2uv_ds2, d2_fd, atol=1e-4 * scale2 + 1e-6 * path.length**2 + roundoff
    )
    np.testing.assert_allclose(mid.dpen_ds, dp_fd, atol=1e-4 * max(np.abs(mid.dpen_ds).max(), 1))


def _check_c2(path: Path2D) -> None:
    """No jumps in d²uv/ds² (or in pen) between neighbours on a fine grid: C² transitions.

    A C¹-only junction (e.g. line into arc) would jump by a sizeable fraction of max|d²uv/ds²|.
    """
    e = path.evaluate(_fine())
    jump2 = np.abs(np.diff(e.d2uv_ds2, axis=0)).max()
    assert jump2 < 0.02 * np.abs(e.d2uv_ds2).max()
    assert np.abs(np.diff(e.duv_ds, axis=0)).max() < 0.02 * np.abs(e.duv_ds).max()
    assert np.abs(np.diff(e.pen)).max() < 0.02


def _check_uniform(path: Path2D, tolerance: float = 2e-3) -> None:
    e = path.evaluate(_fine())
    speed = np.linalg.norm(e.duv_ds, axis=1)
    assert np.abs(speed / path.length - 1.0).max() < tolerance
    # The length is the arc length: ∫‖duv/ds‖ ds = L.
    arc = np.sum(0.5 * (speed[1:] + speed[:-1])) / (len(speed) - 1)
    assert arc == pytest.approx(path.length, rel=1e-4)


@pytest.mark.parametrize("name", sorted(ALL_PATHS))
def test_shapes_and_protocol(name: str) -> None:
    path = ALL_PATHS[name]
    assert isinstance(path, Path2D)
    assert path.length > 0.0
    e = path.evaluate(np.array([0.0, 0.25, 1.0]))
    assert e.uv.shape == e.duv_ds.shape == e.d2uv_ds2.shape == (3, 2)
    assert e.pen.shape == e.dpen_ds.shape == (3,)
    assert path.evaluate(0.5).uv.shape == (1, 2)
    for field in (e.uv, e.duv_ds, e.d2uv_ds2, e.pen, e.dpen_ds):
        assert field.dtype == np.float64 and np.all(np.isfinite(field))


@pytest.mark.parametrize("name", sorted(ALL_PATHS))
def test_derivatives_match_finite_differences(name: str) -> None:
    _check_derivatives(ALL_PATHS[name])


@pytest.mark.parametrize("name", sorted(ALL_PATHS))
def test_c2_continuity(name: str) -> None:
    _check_c2(ALL_PATHS[name])


@pytest.mark.parametrize("name", sorted(ALL_PATHS))
def test_arc_length_uniform(name: str) -> None:
    _check_uniform(ALL_PATHS[name])


@pytest.mark.parametrize("name", sorted(ALL_PATHS))
def test_pen_in_unit_interval(name: str) -> None:
    pen = ALL_PATHS[name].evaluate(_fine()).pen
    assert pen.min() >= 0.0 and pen.max() <= 1.0


@pytest.mark.parametrize("name", ["circle", "lissajous", "circle_cw", "lissajous_3_2", "square"])
def test_closed_paths_are_closed(name: str) -> None:
    path = ALL_PATHS[name]
    assert path.closed  # type: ignore[attr-defined]
    e = path.evaluate(np.array([0.0, 1.0]))
    np.testing.assert_allclose(e.uv[0], e.uv[1], atol=1e-9)
    np.testing.assert_allclose(e.duv_ds[0], e.duv_ds[1], atol=1e-6 * path.length)
    np.testing.assert_allclose(e.d2uv_ds2[0], e.d2uv_ds2[1], atol=1e-3 * path.length**2 * 100)


@pytest.mark.parametrize("name", ["raster", "spiral", "text", "circle_partial", "zigzag_pen"])
def test_open_paths_are_open(name: str) -> None:
    path = ALL_PATHS[name]
    assert not path.closed  # type: ignore[attr-defined]
    e = path.evaluate(np.array([0.0, 1.0]))
    assert np.linalg.norm(e.uv[0] - e.uv[1]) > 1e-3


def test_circle_is_analytic() -> None:
    path = CirclePath(center=(0.01, 0.02), radius=0.03, turns=2.0, start_angle=0.5)
    assert path.length == pytest.approx(2 * math.pi * 0.03 * 2)
    e = path.evaluate(_fine(1001))
    np.testing.assert_allclose(np.linalg.norm(e.uv - (0.01, 0.02), axis=1), 0.03)
    np.testing.assert_allclose(e.uv[0], (0.01 + 0.03 * math.cos(0.5), 0.02 + 0.03 * math.sin(0.5)))
    np.testing.assert_allclose(e.d2uv_ds2, -((4 * math.pi) ** 2) * (e.uv - (0.01, 0.02)))


def test_spiral_radii() -> None:
    path = SpiralPath(r_start=0.01, r_end=0.06, turns=3.0, center=(0.0, 0.01))
    e = path.evaluate(np.array([0.0, 1.0]))
    r = np.linalg.norm(e.uv - (0.0, 0.01), axis=1)
    np.testing.assert_allclose(r, (0.01, 0.06), atol=1e-9)
    radius = np.linalg.norm(path.evaluate(_fine(5001)).uv - (0.0, 0.01), axis=1)
    assert np.all(np.diff(radius) > 0.0)


def test_lissajous_points_on_curve() -> None:
    path = LissajousPath()
    uv = path.evaluate(_fine(2001)).uv
    # Default figure of eight: u = A_u cos τ, v = A_v sin 2τ = 2 A_v (u/A_u) sin τ.
    u, v = uv[:, 0] / 0.06, uv[:, 1] / 0.04
    np.testing.assert_allclose(v**2, 4 * u**2 * (1 - u**2), atol=1e-7)


def test_raster_geometry() -> None:
    path = RasterPath(width=0.12, height=0.08, spacing=0.02, center=(0.01, -0.01))
    assert path.rows == 5
    uv = path.evaluate(_fine()).uv
    np.testing.assert_allclose(uv.min(axis=0), (0.01 - 0.06, -0.01 - 0.04), atol=2e-4)
    np.testing.assert_allclose(uv.max(axis=0), (0.01 + 0.06, -0.01 + 0.04), atol=2e-4)
    # Rows are straight away from the turns, at the expected heights, alternating direction.
    e = path.evaluate(_fine())
    straight = np.abs(uv[:, 0] - 0.01) < 0.03
    rows = np.unique(np.round(uv[straight, 1], 6))
    np.testing.assert_allclose(rows, -0.01 + np.array([-0.04, -0.02, 0.0, 0.02, 0.04]), atol=1e-9)
    np.testing.assert_allclose(e.d2uv_ds2[straight], 0.0, atol=1e-6 * path.length**2)
    assert e.duv_ds[0, 0] > 0 and e.duv_ds[-1, 0] > 0  # 5 rows: first and last run +u


def test_polyline_pen_levels_and_blend() -> None:
    path = ALL_PATHS["zigzag_pen"]
    e = path.evaluate(_fine())
    assert e.pen[0] == pytest.approx(1.0) and e.pen[-1] == pytest.approx(1.0)
    assert e.pen.min() == pytest.approx(0.0, abs=1e-12)
    # The transitions are blended: intermediate values occur, over a short arc length.
    blended = (e.pen > 0.01) & (e.pen < 0.99)
    assert blended.any()
    assert blended.mean() * path.length < 2 * 0.005 * 1.01


def test_polyline_input_normalised_and_hashable() -> None:
    a = PolylinePath(points=[[0, 0], [0.05, 0], [0.05, 0], [0.05, 0.04]])
    b = PolylinePath(points=((0.0, 0.0), (0.05, 0.0), (0.05, 0.04)))
    assert a.points == b.points == ((0.0, 0.0), (0.05, 0.0), (0.05, 0.04))
    assert a == b and hash(a) == hash(b)
    # A repeated first vertex closes a closed polyline without a zero-length segment.
    closed = PolylinePath(points=((0, 0), (0.04, 0), (0.04, 0.04), (0, 0)), closed=True)
    assert len(closed.points) == 3


@pytest.mark.parametrize("name", sorted(ALL_PATHS))
def test_hashable_and_equal(name: str) -> None:
    path = ALL_PATHS[name]
    before = hash(path)
    path.evaluate(0.5)  # building the cached spline does not change identity
    assert hash(path) == before
    table = {path: name}
    clone = make_path(name) if name in PATH_NAMES else path
    assert table[clone] == name
    assert clone == path and hash(clone) == hash(path)


@pytest.mark.parametrize("name", sorted(ALL_PATHS))
def test_pickle_round_trip(name: str) -> None:
    path = ALL_PATHS[name]
    fresh = pickle.loads(pickle.dumps(path))
    assert fresh == path
    assert pickle.dumps(fresh) == pickle.dumps(path)  # caches are not pickled
    np.testing.assert_allclose(fresh.evaluate(0.3).uv, path.evaluate(0.3).uv)


def test_equal_instances_hash_equal() -> None:
    assert CirclePath(radius=0.04) == CirclePath(radius=0.04)
    assert hash(SpiralPath(turns=2.0)) == hash(SpiralPath(turns=2.0))
    assert RasterPath(spacing=0.01) != RasterPath(spacing=0.02)
    assert len({LissajousPath(), LissajousPath(), LissajousPath(phase=1.0)}) == 2


@pytest.mark.parametrize(
    ("factory", "match"),
    [
        (lambda: CirclePath(radius=-0.01), "radius"),
        (lambda: CirclePath(turns=0.0), "turns"),
        (lambda: CirclePath(center=(0.0,)), "center"),
        (lambda: CirclePath(radius=float("nan")), "radius"),
        (lambda: SpiralPath(r_start=0.02, r_end=0.02), "r_start"),
        (lambda: SpiralPath(r_end=-0.01), "r_end"),
        (lambda: SpiralPath(turns=-1.0), "turns"),
        (lambda: LissajousPath(frequency=(1, 1), phase=0.0), "zero speed"),
        (lambda: LissajousPath(frequency=(3, 2), phase=math.pi / 4), "cusp"),
        (lambda: LissajousPath(frequency=(1.5, 2)), "frequency"),
        (lambda: LissajousPath(amplitude=(0.05, 0.0)), "amplitude"),
        (lambda: RasterPath(width=0.01, spacing=0.02), "width"),
        (lambda: RasterPath(height=0.01, spacing=0.02), "height"),
        (lambda: RasterPath(spacing=0.0), "spacing"),
        (lambda: PolylinePath(points=((0, 0), (0, 0))), "2 distinct"),
        (lambda: PolylinePath(points=((0, 0), (1, 0)), smoothing=0.0), "smoothing"),
        (lambda: PolylinePath(points=((0, 0), (0.1, 0), (0.1, 0.1)), pen=(1.0,)), "pen"),
        (lambda: PolylinePath(points=((0, 0), (0.1, 0)), pen=(1.5,)), "pen"),
        (
            lambda: PolylinePath(points=((0, 0), (0.1, 0), (0, 0.1)), closed=True, pen=(1, 1, 0)),
            "closed",
        ),
        (lambda: PolylinePath(points=((0, 0), (0.1, 0)), max_turn=4.0), "max_turn"),
        (lambda: make_path("hexagon"), "circle, raster, spiral, lissajous, text"),
    ],
)
def test_bad_input_raises(factory, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        factory()


def test_parameter_out_of_range_raises() -> None:
    path = CirclePath()
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        path.evaluate(np.array([0.5, 1.1]))
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        ALL_PATHS["spiral"].evaluate(-0.1)
    # Round-off beyond the ends is tolerated and clipped.
    np.testing.assert_allclose(path.evaluate(1.0 + 1e-12).uv, path.evaluate(1.0).uv)


@settings(max_examples=12, deadline=None)
@given(
    points=st.lists(
        st.tuples(st.floats(-0.08, 0.08), st.floats(-0.08, 0.08)), min_size=2, max_size=8
    ).filter(
        lambda p: min((math.dist(a, b) for a, b in itertools.pairwise(p)), default=0.0) > 0.01
    ),
    smoothing=st.floats(0.002, 0.006),
    closed=st.booleans(),
)
def test_random_polylines_are_c2_and_uniform(
    points: list[tuple[float, float]], smoothing: float, closed: bool
) -> None:
    if closed and (len(points) < 3 or math.dist(points[0], points[-1]) < 0.01):
        closed = False
    path = PolylinePath(points=tuple(points), closed=closed, smoothing=smoothing)
    _check_uniform(path, tolerance=5e-3)
    _check_derivatives(path)
    e = path.evaluate(_fine(20_001))
    # Curvature stays bounded by the smoothing scale (sharp corners become loops).
    speed = np.linalg.norm(e.duv_ds, axis=1)
    cross = e.duv_ds[:, 0] * e.d2uv_ds2[:, 1] - e.duv_ds[:, 1] * e.d2uv_ds2[:, 0]
    assert np.max(np.abs(cross) / speed**3) < 5.0 / smoothing

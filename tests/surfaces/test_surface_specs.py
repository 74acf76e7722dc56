"""Pose algebra, collision specs, the panel's mesh and geometry, and constructor validation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.optimize
from hypothesis import given, settings
from hypothesis import strategies as st

from ortho_gym.surfaces import (
    CollisionSpec,
    Cylinder,
    OffsetSurface,
    Panel,
    Plane,
    Pose,
    Sphere,
    make_surface,
    quaternion_from_rotation,
)

POSE = Pose((0.45, -0.12, 0.31), (0.21, 0.33, -0.12, 0.91))

quaternions = st.tuples(*(st.floats(-1.0, 1.0),) * 4).filter(
    lambda q: math.sqrt(sum(c * c for c in q)) > 0.1
)
coords = st.tuples(*(st.floats(-2.0, 2.0),) * 3)


# Pose --------------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None, derandomize=True)
@given(q=quaternions, p=coords, x=coords)
def test_pose_round_trip(q: tuple, p: tuple, x: tuple) -> None:
    pose = Pose(p, q)
    r = pose.rotation
    np.testing.assert_allclose(r.T @ r, np.eye(3), atol=1e-12)
    assert np.linalg.det(r) == pytest.approx(1.0)
    xv = np.asarray(x)
    np.testing.assert_allclose(pose.to_local(pose.to_world(xv)), xv, atol=1e-12)
    np.testing.assert_allclose(pose.to_world(pose.to_local(xv)), xv, atol=1e-12)
    np.testing.assert_allclose(Pose(p, quaternion_from_rotation(r)).rotation, r, atol=1e-12)
    ident = pose.compose(pose.inverse())
    np.testing.assert_allclose(ident.rotation, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(ident.position, 0.0, atol=1e-12)
    other = Pose((0.1, -0.2, 0.3), (0.0, 0.6, 0.0, 0.8))
    np.testing.assert_allclose(
        pose.compose(other).to_world(xv), pose.to_world(other.to_world(xv)), atol=1e-12
    )


def test_pose_fields_are_float_tuples() -> None:
    pose = Pose(np.array([1, 2, 3]), np.array([0, 0, 0, 2]))  # type: ignore[arg-type]
    assert pose.position == (1.0, 2.0, 3.0)
    assert all(type(c) is float for c in pose.position + pose.orientation)
    hash(pose)


@pytest.mark.parametrize(
    ("position", "orientation", "match"),
    [
        ((0.0, 0.0), (0.0, 0.0, 0.0, 1.0), "position"),
        ((0.0, math.nan, 0.0), (0.0, 0.0, 0.0, 1.0), "position"),
        ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0), "quaternion"),
        ((0.0, 0.0, 0.0), (0.0, 0.0, 1.0), "orientation"),
    ],
)
def test_pose_rejects_bad_values(position: tuple, orientation: tuple, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Pose(position, orientation)


def test_quaternion_from_rotation_rejects_non_rotation() -> None:
    with pytest.raises(ValueError, match="proper orthogonal"):
        quaternion_from_rotation(np.diag([1.0, 1.0, -1.0]))


# Collision specs -----------------------------------------------------------------------------


def test_plane_collision_is_slab_below_surface() -> None:
    plane = make_surface("plane", POSE)
    spec = plane.collision()
    assert isinstance(spec, CollisionSpec)
    assert spec.kind == "box"
    assert spec.half_extents == pytest.approx((0.3, 0.3, 0.01))
    top_centre = spec.pose.to_world(np.array([0.0, 0.0, 0.01]))
    np.testing.assert_allclose(top_centre, POSE.position, atol=1e-12)
    np.testing.assert_allclose(spec.pose.rotation, POSE.rotation, atol=1e-12)
    top_offset = plane.offset(0.01).collision().pose.to_world(np.array([0.0, 0.0, 0.01]))
    assert plane.phi(top_offset) == pytest.approx(0.01, abs=1e-12)


def test_sphere_and_cylinder_collision() -> None:
    sphere = make_surface("sphere", POSE).collision()
    assert (sphere.kind, sphere.radius, sphere.pose) == ("sphere", 0.25, POSE)
    cyl = make_surface("cylinder", POSE).collision()
    assert (cyl.kind, cyl.radius, cyl.height, cyl.pose) == ("cylinder", 0.08, 0.6, POSE)
    assert make_surface("sphere").offset(0.01).collision().radius == pytest.approx(0.26)
    assert make_surface("cylinder").offset(-0.01).collision().radius == pytest.approx(0.07)


def _face_normal_angles(panel: Panel, spec: CollisionSpec) -> np.ndarray:
    """Angle (deg) between each face normal and the analytic normal at its (x, y) centroid."""
    assert spec.vertices is not None
    tri = np.asarray(spec.indices).reshape(-1, 3)
    a, b, c = (spec.vertices[tri[:, k]] for k in range(3))
    face = np.cross(b - a, c - a)
    face /= np.linalg.norm(face, axis=-1, keepdims=True)
    centroid = (a + b + c) / 3.0
    analytic = panel.normals_local(centroid[:, 0], centroid[:, 1])
    return np.degrees(np.arccos(np.clip(np.sum(face * analytic, axis=-1), -1.0, 1.0)))


def test_panel_mesh_is_well_formed() -> None:
    panel = make_surface("panel", POSE)
    assert isinstance(panel, Panel)
    spec = panel.collision()
    assert spec.kind == "mesh"
    assert spec.pose == POSE
    assert spec.vertices is not None
    nx, ny = panel.mesh_shape
    assert (nx, ny) == (251, 251)
    assert spec.vertices.shape == (nx * ny, 3)
    assert len(spec.indices) == 3 * 2 * (nx - 1) * (ny - 1)
    idx = np.asarray(spec.indices)
    assert idx.min() == 0
    assert idx.max() == nx * ny - 1
    v = spec.vertices
    assert v[:, 0].min() == pytest.approx(-0.25)
    assert v[:, 1].max() == pytest.approx(0.25)
    # Every vertex lies on the surface (local frame of the spec = panel pose).
    heights = np.array([panel.height(x, y) for x, y in v[::997, :2]])
    np.testing.assert_allclose(v[::997, 2], heights, atol=1e-15)
    world = [spec.pose.to_world(p) for p in v[::4999]]
    assert max(abs(panel.phi(p)) for p in world) < 1e-12
    # Face normals against the analytic normal: first order in the cell size h (the chord of
    # a curved surface tilts by about κh), measured 0.474° at 2 mm and 1.18° at 5 mm.
    angles = _face_normal_angles(panel, spec)
    assert angles.max() < 0.5
    coarse = Panel(POSE, resolution=0.005)
    coarse_angles = _face_normal_angles(coarse, coarse.collision())
    assert coarse_angles.max() / angles.max() == pytest.approx(0.005 / 0.002, rel=0.05)
    # Winding: every face normal points up (local +z).
    tri = idx.reshape(-1, 3)
    face = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    assert np.all(face[:, 2] > 0.0)


def test_panel_offset_mesh() -> None:
    panel = Panel(POSE, resolution=0.01)
    d = 0.01
    spec = panel.offset(d).collision()
    assert spec.kind == "mesh"
    assert spec.vertices is not None
    world = [spec.pose.to_world(p) for p in spec.vertices[::37]]
    assert max(abs(panel.phi(p) - d) for p in world) < 1e-12


def test_coarse_mesh_fails_normal_criterion() -> None:
    """Why the default is 2 mm: at 4 mm the face normals are off by 0.95°."""
    panel = Panel(POSE, resolution=0.004)
    assert _face_normal_angles(panel, panel.collision()).max() == pytest.approx(0.947, abs=1e-3)


# Panel geometry ------------------------------------------------------------------------------


def test_panel_weingarten_matches_normal_derivative() -> None:
    panel = make_surface("panel")
    assert isinstance(panel, Panel)
    h = 1e-6
    for x, y in [(0.075, 0.0), (0.0, 0.075), (0.031, -0.12), (-0.2, 0.17)]:
        w = panel.weingarten_local(x, y)
        _, hx, hy, *_ = panel._derivatives(np.asarray(x), np.asarray(y))
        rx, ry = np.array([1.0, 0.0, float(hx)]), np.array([0.0, 1.0, float(hy)])
        nx = (panel.normals_local(x + h, y) - panel.normals_local(x - h, y)) / (2 * h)
        ny = (panel.normals_local(x, y + h) - panel.normals_local(x, y - h)) / (2 * h)
        np.testing.assert_allclose(w @ rx, nx, atol=1e-7)
        np.testing.assert_allclose(w @ ry, ny, atol=1e-7)
        np.testing.assert_allclose(w @ panel.normals_local(x, y), 0.0, atol=1e-12)
    # A peak is a dome: W positive there (like a sphere's), curvature a·k².
    np.testing.assert_allclose(
        np.linalg.eigvalsh(panel.weingarten_local(0.075, 0.0)),
        [0.0, panel.max_curvature, panel.max_curvature],
        atol=1e-9,
    )


def test_panel_max_curvature() -> None:
    panel = make_surface("panel")
    assert isinstance(panel, Panel)
    kappa = 0.02 * (2 * math.pi / 0.3) ** 2
    assert panel.max_curvature == pytest.approx(kappa)
    assert panel.max_curvature == pytest.approx(8.773, abs=1e-3)
    grid = np.linspace(-0.25, 0.25, 41)
    worst = max(
        float(np.abs(np.linalg.eigvals(panel.weingarten_local(x, y))).max())
        for x in grid
        for y in grid
    )
    assert worst <= kappa * (1 + 1e-12)
    assert worst > 0.99 * kappa
    assert panel.offset_range == pytest.approx((-1 / kappa, 1 / kappa))


def test_panel_vectorised_newton_matches_scalar() -> None:
    panel = make_surface("panel")
    assert isinstance(panel, Panel)
    rng = np.random.default_rng(7)
    q = rng.uniform(-1, 1, size=(500, 3)) * [0.25, 0.25, 0.05]
    xy = panel.closest_xy_local(q)
    xy_scalar = np.array([panel._closest_xy_scalar(*row) for row in q])
    np.testing.assert_allclose(xy, xy_scalar, atol=1e-14)
    # Closest-point condition: q − p is normal at p.
    p = np.column_stack([xy, [panel.height(x, y) for x, y in xy]])
    n = panel.normals_local(xy[:, 0], xy[:, 1])
    np.testing.assert_allclose(np.cross(q - p, n), 0.0, atol=1e-14)


def test_panel_project_is_global_minimum_near_surface() -> None:
    """Newton's foot equals a brute-force grid search refined by an independent optimiser."""
    panel = make_surface("panel", POSE)
    rng = np.random.default_rng(3)
    k = 2 * np.pi / 0.3
    for _ in range(20):
        c = panel.chart(*rng.uniform(-0.2, 0.2, 2))
        x = c + rng.uniform(-0.03, 0.03, 3)
        d = np.linalg.norm(x - panel.project(x))
        xl = POSE.to_local(x)

        def dist2(xy: np.ndarray, xl: np.ndarray = xl) -> float:
            z = 0.02 * np.sin(k * xy[0]) * np.cos(k * xy[1])
            return float((xy[0] - xl[0]) ** 2 + (xy[1] - xl[1]) ** 2 + (z - xl[2]) ** 2)

        g = np.linspace(-0.06, 0.06, 121)
        grid = [(xl[0] + a, xl[1] + b) for a in g for b in g]
        start = np.asarray(min(grid, key=lambda xy: dist2(np.asarray(xy))))
        best = scipy.optimize.minimize(
            dist2, start, method="Nelder-Mead", options={"xatol": 1e-12, "fatol": 1e-20}
        )
        assert d == pytest.approx(math.sqrt(best.fun), abs=1e-9)


# Validation ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("build", "match"),
    [
        (lambda: Plane(POSE, half_size=(0.3,)), "half_size"),  # type: ignore[arg-type]
        (lambda: Plane(POSE, half_size=(0.3, -0.1)), r"half_size\[1\]"),
        (lambda: Plane(POSE, thickness=0.0), "thickness"),
        (lambda: Plane((0, 0, 0)), "pose"),  # type: ignore[arg-type]
        (lambda: Sphere(POSE, -0.1), "radius"),
        (lambda: Sphere(POSE, math.nan), "radius"),
        (lambda: Sphere(POSE, "big"), "radius"),  # type: ignore[arg-type]
        (lambda: Cylinder(POSE, 0.08, 0.0), "length"),
        (lambda: Cylinder(POSE, math.inf, 0.6), "radius"),
        (lambda: Panel(POSE, amplitude=math.nan), "amplitude"),
        (lambda: Panel(POSE, wavelength=(0.0, 0.3)), r"wavelength\[0\]"),
        (lambda: Panel(POSE, half_size=(0.25, 0.0)), r"half_size\[1\]"),
        (lambda: Panel(POSE, resolution=0.0), "resolution"),
        (lambda: Panel(POSE, resolution=0.3), "resolution"),
        (lambda: Panel(POSE, resolution=1e-5), "resolution"),
        (lambda: make_surface("sphere").offset(-0.25), r"offset distance.*\(-0.25, inf\)"),
        (lambda: make_surface("cylinder").offset(-0.1), "offset distance"),
        (lambda: make_surface("panel").offset(0.2), "offset distance"),
        (lambda: make_surface("plane").offset(math.nan), "distance"),
        (lambda: OffsetSurface("plane", 0.01), "Surface protocol"),  # type: ignore[arg-type]
        (lambda: make_surface("plane", "identity"), "pose"),  # type: ignore[arg-type]
        (lambda: make_surface("plane").with_pose(None), "pose"),  # type: ignore[arg-type]
        (lambda: make_surface("plane").phi((0.0, 0.0)), "point"),  # type: ignore[arg-type]
        (lambda: make_surface("sphere").chart(math.nan, 0.0), "u"),
    ],
)
def test_bad_values_raise_value_error(build: object, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        build()  # type: ignore[operator]


def test_surfaces_are_frozen_and_hashable() -> None:
    for name in ("plane", "sphere", "cylinder", "panel"):
        s = make_surface(name, POSE)
        assert s == make_surface(name, POSE)
        hash(s)
        with pytest.raises(AttributeError):
            s.pose = Pose()  # type: ignore[misc]

"""Differential-geometry checks of every surface at a rotated, translated pose."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ortho_gym.surfaces import (
    SURFACE_NAMES,
    OffsetSurface,
    Panel,
    Pose,
    Surface,
    grad_hess,
    make_surface,
    tangent_basis,
)

POSE = Pose((0.45, -0.12, 0.31), (0.21, 0.33, -0.12, 0.91))
#: Chart window (m) sampled for each surface: (u range, v range).
WINDOW = {
    "plane": (0.25, 0.25),
    "sphere": (0.2, 0.2),
    "cylinder": (0.2, 0.25),
    "panel": (0.2, 0.2),
}
#: Points are drawn within this box (m) around a surface point: well inside 1/κ_max = 0.114 m.
NEAR = 0.03

FD_STEP_PHI = 1e-6
FD_STEP_GRAD = 1e-5
GRAD_TOL = 1e-7
HESS_RTOL = 1e-5

#: Examples per property (the suite's profile in ``conftest.py`` sets everything else:
#: derandomized, no deadline).
EXAMPLES = settings(max_examples=40)


def _surface(name: str) -> Surface:
    return make_surface(name, POSE)


def _point(name: str, fu: float, fv: float, w: tuple[float, float, float]) -> np.ndarray:
    su, sv = WINDOW[name]
    return _surface(name).chart(fu * su, fv * sv) + np.asarray(w)


def _fd_grad(s: Surface, x: np.ndarray) -> np.ndarray:
    h = FD_STEP_PHI
    return np.array([(s.phi(x + h * e) - s.phi(x - h * e)) / (2 * h) for e in np.eye(3)])


def _fd_hess(s: Surface, x: np.ndarray) -> np.ndarray:
    h = FD_STEP_GRAD
    return np.array([(s.grad(x + h * e) - s.grad(x - h * e)) / (2 * h) for e in np.eye(3)]).T


unit = st.floats(-1.0, 1.0)
near = st.tuples(*(st.floats(-NEAR, NEAR),) * 3)
names = pytest.mark.parametrize("name", SURFACE_NAMES)


@names
def test_registry_builds_surfaces(name: str) -> None:
    s = make_surface(name)
    assert isinstance(s, Surface)
    assert s.name == name
    assert s.pose == Pose()
    assert make_surface(name, POSE).pose == POSE


def test_registry_rejects_unknown_name() -> None:
    with pytest.raises(ValueError, match=r"cube.*plane.*sphere.*cylinder.*panel"):
        make_surface("cube")


@names
@EXAMPLES
@given(fu=unit, fv=unit, w=near)
def test_grad_matches_finite_differences(name: str, fu: float, fv: float, w: tuple) -> None:
    s = _surface(name)
    x = _point(name, fu, fv, w)
    g = s.grad(x)
    np.testing.assert_allclose(g, _fd_grad(s, x), atol=GRAD_TOL)
    assert abs(np.linalg.norm(g) - 1.0) < 1e-12


@names
@EXAMPLES
@given(fu=unit, fv=unit, w=near)
def test_hess_matches_finite_differences(name: str, fu: float, fv: float, w: tuple) -> None:
    s = _surface(name)
    x = _point(name, fu, fv, w)
    hess = s.hess(x)
    np.testing.assert_allclose(hess, hess.T, atol=1e-12)
    scale = max(1.0, float(np.abs(hess).max()))
    np.testing.assert_allclose(hess, _fd_hess(s, x), atol=HESS_RTOL * scale)
    # The normal is an eigenvector with eigenvalue 0 (‖∇φ‖ = 1 along the normal line).
    np.testing.assert_allclose(hess @ s.grad(x), 0.0, atol=1e-10)


@names
@EXAMPLES
@given(fu=unit, fv=unit, w=near, d=st.floats(-0.01, 0.01))
def test_grad_hess_equals_grad_and_hess(
    name: str, fu: float, fv: float, w: tuple, d: float
) -> None:
    """One conversion gives the same values as the two calls (the same operations: exact)."""
    for s in (_surface(name), _surface(name).offset(d)):
        x = _point(name, fu, fv, w)
        g, hess = grad_hess(s, x)
        np.testing.assert_array_equal(g, s.grad(x))
        np.testing.assert_array_equal(hess, s.hess(x))


def test_grad_hess_of_a_foreign_surface_and_bad_points() -> None:
    foreign = _Foreign(_surface("sphere"))
    x = foreign.chart(0.05, 0.02) + 0.01
    g, hess = grad_hess(foreign, x)  # type: ignore[arg-type]
    np.testing.assert_array_equal(g, foreign.grad(x))
    np.testing.assert_array_equal(hess, foreign.hess(x))
    for bad in ([0.1, math.nan, 0.2], [0.1, 0.2], [math.inf, 0.0, 0.0]):
        with pytest.raises(ValueError, match="3 finite coordinates"):
            grad_hess(_surface("sphere"), bad)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="centre"):
        grad_hess(_surface("sphere"), np.asarray(POSE.position))


@names
@EXAMPLES
@given(fu=unit, fv=unit, w=near)
def test_project_is_closest_point(name: str, fu: float, fv: float, w: tuple) -> None:
    s = _surface(name)
    x = _point(name, fu, fv, w)
    p = s.project(x)
    assert abs(s.phi(p)) < 1e-10
    n = s.grad(p)
    np.testing.assert_allclose(np.cross(x - p, n), 0.0, atol=1e-10)
    np.testing.assert_allclose(x - p, s.phi(x) * n, atol=1e-10)
    np.testing.assert_allclose(s.grad(x), n, atol=1e-10)


@names
@EXAMPLES
@given(fu=unit, fv=unit, d=st.floats(-NEAR, NEAR))
def test_signed_distance_along_normal(name: str, fu: float, fv: float, d: float) -> None:
    s = _surface(name)
    su, sv = WINDOW[name]
    c = s.chart(fu * su, fv * sv)
    x = c + d * s.grad(c)
    assert abs(s.phi(x) - d) < 1e-12
    np.testing.assert_allclose(s.project(x), c, atol=1e-12)


@names
@EXAMPLES
@given(fu=unit, fv=unit)
def test_chart_points_lie_on_surface(name: str, fu: float, fv: float) -> None:
    s = _surface(name)
    su, sv = WINDOW[name]
    assert abs(s.phi(s.chart(fu * su, fv * sv))) < 1e-12


def _chart_jacobian(s: Surface, u: float, v: float, h: float = 1e-6) -> np.ndarray:
    du = (s.chart(u + h, v) - s.chart(u - h, v)) / (2 * h)
    dv = (s.chart(u, v + h) - s.chart(u, v - h)) / (2 * h)
    return np.stack([du, dv], axis=-1)


@pytest.mark.parametrize("name", ["plane", "sphere", "cylinder"])
def test_chart_is_isometric_at_origin(name: str) -> None:
    jac = _chart_jacobian(_surface(name), 0.0, 0.0)
    np.testing.assert_allclose(jac.T @ jac, np.eye(2), atol=1e-9)


def test_panel_chart_metric_is_first_fundamental_form() -> None:
    """The panel's chart is (x, y) ↦ (x, y, h): metric G = I + ∇h∇hᵀ, not an isometry."""
    s = _surface("panel")
    assert isinstance(s, Panel)
    for u, v in [(0.0, 0.0), (0.07, -0.03), (-0.11, 0.18)]:
        jac = _chart_jacobian(s, u, v)
        _, hx, hy, *_ = s._derivatives(np.asarray(u), np.asarray(v))
        g = np.array([float(hx), float(hy)])
        np.testing.assert_allclose(jac.T @ jac, np.eye(2) + np.outer(g, g), atol=1e-8)
    jac0 = _chart_jacobian(s, 0.0, 0.0)
    assert np.linalg.norm(jac0[:, 0]) == pytest.approx(math.hypot(1.0, 0.02 * 2 * math.pi / 0.3))
    assert np.linalg.norm(jac0[:, 1]) == pytest.approx(1.0)


@pytest.mark.parametrize("name", ["plane", "sphere", "cylinder"])
@EXAMPLES
@given(fu=unit, fv=unit)
def test_primitive_charts_are_isometries(name: str, fu: float, fv: float) -> None:
    s = _surface(name)
    su, sv = WINDOW[name]
    u, v = fu * su, fv * sv
    jac = _chart_jacobian(s, u, v)
    if name == "sphere":
        # Azimuthal equidistant: radial direction is unit speed, geodesic distance = ρ.
        rho = math.hypot(u, v)
        pole = s.chart(0.0, 0.0)
        c = s.chart(u, v)
        radius = 0.25
        angle = math.acos(np.clip((pole - POSE.position) @ (c - POSE.position) / radius**2, -1, 1))
        assert radius * angle == pytest.approx(rho, abs=1e-9)
    else:
        np.testing.assert_allclose(jac.T @ jac, np.eye(2), atol=1e-8)


@names
@EXAMPLES
@given(fu=unit, fv=unit, w=near, d=st.floats(0.001, 0.02))
def test_offset_surface(name: str, fu: float, fv: float, w: tuple, d: float) -> None:
    s = _surface(name)
    o = s.offset(d)
    assert isinstance(o, OffsetSurface)
    assert o.name == f"{name}+offset"
    assert o.pose == s.pose
    x = _point(name, fu, fv, w)
    assert o.phi(x) == pytest.approx(s.phi(x) - d, abs=1e-15)
    np.testing.assert_allclose(o.grad(x), s.grad(x), atol=1e-15)
    np.testing.assert_allclose(o.hess(x), s.hess(x), atol=1e-12)
    q = o.project(x)
    assert abs(s.phi(q) - d) < 1e-10
    assert abs(o.phi(q)) < 1e-10
    np.testing.assert_allclose(np.cross(x - q, s.grad(q)), 0.0, atol=1e-10)
    su, sv = WINDOW[name]
    c = o.chart(fu * su, fv * sv)
    np.testing.assert_allclose(c, s.chart(fu * su, fv * sv) + d * s.grad(c), atol=1e-12)
    assert abs(s.phi(c) - d) < 1e-12
    o2 = o.offset(0.005)
    assert o2.distance == pytest.approx(d + 0.005)
    assert o2.base is s


@names
def test_offset_with_pose_moves_base(name: str) -> None:
    o = make_surface(name).offset(0.01)
    moved = o.with_pose(POSE)
    assert moved.pose == POSE
    assert moved.base == make_surface(name, POSE)


@names
def test_with_pose_copies_surface(name: str) -> None:
    s = make_surface(name)
    moved = s.with_pose(POSE)
    assert moved.pose == POSE
    assert s.pose == Pose()
    x = POSE.to_world(np.array([0.01, 0.02, 0.3]))
    assert moved.phi(x) == pytest.approx(s.phi(POSE.to_local(x)), abs=1e-14)


@names
@EXAMPLES
@given(fu=unit, fv=unit, w=near)
def test_tangent_basis(name: str, fu: float, fv: float, w: tuple) -> None:
    s = _surface(name)
    x = _point(name, fu, fv, w)
    t1, t2 = tangent_basis(s, x)
    n = s.grad(s.project(x))
    frame = np.stack([t1, t2, n], axis=-1)
    np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=1e-12)
    assert np.linalg.det(frame) == pytest.approx(1.0)
    t1o, t2o = tangent_basis(s.offset(0.01), x)
    np.testing.assert_allclose(t1o, t1)
    np.testing.assert_allclose(t2o, t2)


def test_tangent_basis_follows_charts() -> None:
    """Cylinder: t1 around the circumference, t2 along the axis; panel: t1 ∝ ∂chart/∂u."""
    cyl = _surface("cylinder")
    for u in (0.0, 0.1, -0.2):
        x = cyl.chart(u, 0.05)
        t1, t2 = tangent_basis(cyl, x)
        du = _chart_jacobian(cyl, u, 0.05)[:, 0]
        np.testing.assert_allclose(t1, du / np.linalg.norm(du), atol=1e-8)
        np.testing.assert_allclose(t2, POSE.rotation[:, 2], atol=1e-12)
    panel = _surface("panel")
    x = panel.chart(0.05, -0.07)
    du = _chart_jacobian(panel, 0.05, -0.07)[:, 0]
    np.testing.assert_allclose(tangent_basis(panel, x)[0], du / np.linalg.norm(du), atol=1e-8)


class _Foreign:
    """A minimal foreign Surface (delegating) without a tangent_basis method."""

    def __init__(self, inner: Surface) -> None:
        self._inner = inner

    name = "foreign"

    @property
    def pose(self) -> Pose:
        return self._inner.pose

    def phi(self, x: np.ndarray) -> float:
        return self._inner.phi(x)

    def grad(self, x: np.ndarray) -> np.ndarray:
        return self._inner.grad(x)

    def hess(self, x: np.ndarray) -> np.ndarray:
        return self._inner.hess(x)

    def project(self, x: np.ndarray) -> np.ndarray:
        return self._inner.project(x)

    def chart(self, u: float, v: float) -> np.ndarray:
        return self._inner.chart(u, v)

    def offset(self, distance: float) -> Surface:
        return OffsetSurface(self, distance)  # type: ignore[arg-type]

    def with_pose(self, pose: Pose) -> Surface:
        return _Foreign(self._inner.with_pose(pose))  # type: ignore[return-value]

    def collision(self):  # type: ignore[no-untyped-def]
        return self._inner.collision()


def test_tangent_basis_and_offset_of_foreign_surface() -> None:
    foreign = _Foreign(_surface("sphere"))
    assert isinstance(foreign, Surface)
    x = foreign.chart(0.05, 0.02) + 0.01 * foreign.grad(foreign.chart(0.05, 0.02))
    t1, t2 = tangent_basis(foreign, x)  # type: ignore[arg-type]
    n = foreign.grad(x)
    frame = np.stack([t1, t2, n], axis=-1)
    np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=1e-12)
    o = foreign.offset(0.01)
    assert o.phi(x) == pytest.approx(0.0, abs=1e-12)
    with pytest.raises(NotImplementedError, match="offset_collision"):
        o.collision()


def test_degenerate_points_raise_for_hess() -> None:
    sphere, cyl = _surface("sphere"), _surface("cylinder")
    centre = np.asarray(POSE.position)
    with pytest.raises(ValueError, match="centre"):
        sphere.hess(centre)
    with pytest.raises(ValueError, match="axis"):
        cyl.hess(centre + 0.1 * POSE.rotation[:, 2])
    assert sphere.phi(centre) == pytest.approx(-0.25)
    np.testing.assert_allclose(np.linalg.norm(sphere.grad(centre)), 1.0)


def test_the_panel_closest_point_stops_where_newton_cycles_at_rounding_level() -> None:
    # the chart corner 1e-5 m off along y: Newton's step stays at 1.28e-13 m (> NEWTON_TOL)
    # for ever on some machines; it must count as converged, in both the scalar and the
    # vectorised solve, and agree with a point a hair away
    s = _surface("panel")
    x = s.chart(0.2, 0.2)
    for sign in (1.0, -1.0):
        point = x + sign * 1e-5 * np.array([0.0, 1.0, 0.0])
        grad = s.grad(point)
        assert abs(np.linalg.norm(grad) - 1.0) < 1e-12
        np.testing.assert_allclose(grad, s.grad(point + 1e-12), atol=1e-9)
    local = np.array([[0.19999919839276742, 0.2000088247112004, 0.008655619180988519]])
    xy = s.closest_xy_local(local)
    assert np.all(np.isfinite(xy))


def test_constant_grad_hess_is_the_planes_grad_hess_at_every_point_and_none_elsewhere() -> None:
    from ortho_gym.surfaces.primitives import Cylinder, Plane, Sphere, constant_grad_hess, sphere_of

    pose = POSE
    rng = np.random.default_rng(4)
    for surface in (Plane(pose), Plane(pose).offset(0.01)):
        grad, hess = constant_grad_hess(surface)
        for x in rng.uniform(-2.0, 2.0, (200, 3)):
            g, h = grad_hess(surface, x)
            assert np.array_equal(g, grad) and np.array_equal(h, hess)
            assert np.array_equal(np.signbit(h), np.signbit(hess))  # the zeros' signs too
        assert sphere_of(surface) is None
    sphere = Sphere(pose, 0.3).offset(0.01)
    assert constant_grad_hess(sphere) is None
    _, origin = sphere_of(sphere)
    assert np.array_equal(origin, sphere.base.pose.position)
    assert constant_grad_hess(Cylinder(pose, 0.2, 0.5)) is None

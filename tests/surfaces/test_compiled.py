"""The compiled surfaces (tangent-plane pose, ∇φ and ∇²φ) against their Python methods, bit
for bit."""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
import pytest

from ortho_gym.sim.world import _tangent_quaternion
from ortho_gym.surfaces import Cylinder, OffsetSurface, Panel, Plane, Pose, Sphere
from ortho_gym.surfaces.base import grad_hess
from ortho_gym.surfaces.compiled import (
    DEGENERATE,
    HYPOT_MATCHES,
    NEWTON_MAX_ITER,
    NEWTON_STALL,
    NEWTON_TOL,
    closest_point_and_gradient,
    panel_foot_xy,
    python_hypot,
    surface_grad_hess,
    tangent_plane_pose,
)
from ortho_gym.surfaces.description import law_surface, proxy_description

DEPTH = 0.05
_SURFACES = {
    "plane": lambda pose: Plane(pose),
    "sphere": lambda pose: Sphere(pose, 0.3),
    "cylinder": lambda pose: Cylinder(pose, 0.1, 0.5),
    "panel": lambda pose: Panel(pose),
    "steep_panel": lambda pose: Panel(pose, amplitude=0.06, wavelength=(0.12, 0.2)),
}


def _python_pose(surface, x: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """World._place_proxy's Python arithmetic: (centre, quaternion), or None (far away)."""
    try:
        p = np.asarray(surface.project(x), dtype=float)
        n = np.asarray(surface.grad(x), dtype=float)
    except (RuntimeError, ValueError, FloatingPointError):
        p = n = np.zeros(3)
    norm = float(np.linalg.norm(n))
    if not (norm > 0.0 and np.isfinite(p).all()):
        return None
    n = n / norm
    return p - DEPTH * n, np.array(_tangent_quaternion(n))


def _random_pose(rng: np.random.Generator) -> Pose:
    return Pose(tuple(rng.normal(size=3) * 0.5), tuple(rng.normal(size=4)))


def _random_points(name: str, seed: int, bad: list[float]) -> Iterator[tuple]:
    """(surface, x) pairs: 60 surfaces ``name`` (the identity pose, then random poses), 40
    points each (the non-finite ``bad`` first, then random points 1 cm to 3 m from the
    origin in the surface's frame)."""
    if name == "cylinder" and not HYPOT_MATCHES:
        pytest.skip("math.hypot of another CPython: the cylinder keeps its Python methods")
    rng = np.random.default_rng(seed)
    for k in range(60):
        surface = _SURFACES[name](_random_pose(rng) if k else Pose())
        for j in range(40):
            local = rng.normal(size=3) * rng.choice([0.01, 0.1, 0.5, 3.0])
            yield surface, (np.array(bad) if j == 0 else surface.pose.to_world(local))


@pytest.mark.skipif(not HYPOT_MATCHES, reason="math.hypot of another CPython")
def test_python_hypot_is_math_hypot_bit_for_bit() -> None:
    rng = np.random.default_rng(0)
    pairs = rng.normal(size=(100_000, 2)) * 10.0 ** rng.uniform(-9, 4, size=(100_000, 2))
    mismatched = [(a, b) for a, b in pairs if python_hypot(a, b) != math.hypot(a, b)]
    assert not mismatched, mismatched[:5]
    specials = [(0.0, 0.0), (-3.0, 4.0), (5e-324, 1e-320), (1e308, 1e308), (0.0, -2.5),
                (math.inf, math.nan), (math.nan, -math.inf), (math.nan, 1.0)]  # fmt: skip
    for a, b in specials:
        mine, theirs = python_hypot(a, b), math.hypot(a, b)
        assert mine == theirs or (math.isnan(mine) and math.isnan(theirs)), (a, b, mine, theirs)


@pytest.mark.parametrize("name", sorted(_SURFACES))
def test_the_compiled_pose_is_the_python_placement_bit_for_bit(name: str) -> None:
    """Random posed surfaces, points near and far (in the local frame, 1 cm to 3 m), one
    point that is not finite each: the same centre and quaternion bits, or both far away."""
    placed = 0
    for surface, x in _random_points(name, sorted(_SURFACES).index(name), [np.nan, 0.0, 0.0]):
        expected = _python_pose(surface, x)
        position, quaternion = np.full(3, 7.0), np.full(4, 7.0)
        found = tangent_plane_pose(proxy_description(surface, DEPTH), x, position, quaternion)
        if expected is None:
            assert not found, (surface, x)
            continue
        assert found, (surface, x)
        np.testing.assert_array_equal(position, expected[0])
        np.testing.assert_array_equal(quaternion, expected[1])
        placed += 1
    assert placed >= 60 * 39 * 0.9, placed


def test_a_panel_point_without_a_closest_point_has_no_tangent_plane() -> None:
    """Where the panel's foot-point Newton raises (points 10⁷ m away: steps no longer reach
    its tolerance), the kernel reports no closest point."""
    panel = Panel(Pose(), amplitude=0.5, wavelength=(0.05, 0.05))
    rng = np.random.default_rng(5)
    description = proxy_description(panel, DEPTH)
    raised = 0
    for _ in range(100):
        x = rng.normal(size=3) * 1e7
        try:
            panel.project(x)
        except RuntimeError:
            raised += 1
            point, grad = np.empty(3), np.empty(3)
            assert not closest_point_and_gradient(description, x, point, grad)
            assert not tangent_plane_pose(description, x, np.empty(3), np.empty(4))
    assert raised > 0, "no point where the Newton fails: pick another panel"


def test_surfaces_the_kernel_does_not_know_have_no_description() -> None:
    @dataclass(frozen=True)
    class Bumpy(Plane):  # a subclass may override the methods
        pass

    assert proxy_description(Bumpy(Pose()), DEPTH) is None
    assert proxy_description(OffsetSurface(Plane(Pose()), 0.01), DEPTH) is None
    plane = proxy_description(Plane(Pose((0.1, 0.2, 0.3))), DEPTH)
    assert plane is not None and plane.shape == (6, 3)
    np.testing.assert_array_equal(plane[3], [0.1, 0.2, 0.3])


@pytest.mark.parametrize("name", sorted(_SURFACES))
def test_the_compiled_grad_hess_is_the_surfaces_grad_hess_bit_for_bit(name: str) -> None:
    """(∇φ, ∇²φ) of :func:`surface_grad_hess` against ``grad_hess`` (what the Python laws
    call) on random posed surfaces and their offsets (the tip surface of a controller):
    the same bits, or both fail (the Python one raising)."""
    computed = 0
    points = _random_points(name, 10 + sorted(_SURFACES).index(name), [0.0, np.inf, 0.0])
    for base, x in points:
        tip_surface = OffsetSurface(base, 0.005)
        found_law = law_surface(tip_surface)
        assert found_law is not None
        description = found_law[0] if name != "plane" else proxy_description(base, 0.0)
        try:
            expected = grad_hess(tip_surface, x)
        except (ValueError, RuntimeError):
            expected = None
        found, grad, hess = surface_grad_hess(description, x, DEGENERATE)
        if expected is None:
            assert not found, (base, x)
            continue
        assert found, (base, x)
        np.testing.assert_array_equal(grad, expected[0])
        np.testing.assert_array_equal(hess, expected[1])
        computed += 1
    assert computed >= 60 * 39 * 0.9, computed


def test_degenerate_points_have_no_grad_hess() -> None:
    """The sphere's centre and the cylinder's axis, where ``grad_hess`` raises."""
    sphere = Sphere(Pose((0.1, 0.2, 0.3)), 0.2)
    cylinder = Cylinder(Pose((0.1, 0.2, 0.3)), 0.1, 0.5)
    for surface, x in ((sphere, [0.1, 0.2, 0.3]), (cylinder, [0.1, 0.2, 0.7])):
        with pytest.raises(ValueError):
            surface.grad_hess(np.array(x))
        found, _, _ = surface_grad_hess(proxy_description(surface, 0.0), np.array(x), DEGENERATE)
        assert not found


def _reference_closest_xy(a: float, kx: float, ky: float, q: np.ndarray) -> tuple | None:
    """The panel's closest-point Newton as the package wrote it in Python before it was
    compiled (plain floats, ``math.hypot``): the reference of :func:`panel_foot_xy`."""
    qx, qy, qz = (float(v) for v in q)
    x, y = qx, qy
    step = math.inf
    for _ in range(NEWTON_MAX_ITER):
        sx, cx, sy, cy = math.sin(kx * x), math.cos(kx * x), math.sin(ky * y), math.cos(ky * y)
        h = a * sx * cy
        hx, hy = a * kx * cx * cy, -a * ky * sx * sy
        hxx, hxy, hyy = -kx * kx * h, -a * kx * ky * cx * sy, -ky * ky * h
        e = h - qz
        g1, g2 = x - qx + e * hx, y - qy + e * hy
        a11, a12, a22 = 1.0 + hx * hx + e * hxx, hx * hy + e * hxy, 1.0 + hy * hy + e * hyy
        lam_min = 0.5 * (a11 + a22) - math.sqrt(0.25 * (a11 - a22) ** 2 + a12 * a12)
        shift = max(0.0, 0.1 - lam_min)
        a11, a22 = a11 + shift, a22 + shift
        det = a11 * a22 - a12 * a12
        dx, dy = -(a22 * g1 - a12 * g2) / det, -(a11 * g2 - a12 * g1) / det
        previous, step = step, math.hypot(dx, dy)
        if step <= NEWTON_TOL or NEWTON_STALL >= step >= previous:
            return x + dx, y + dy
        f0 = 0.5 * ((x - qx) ** 2 + (y - qy) ** 2 + e * e)
        t = 1.0
        for _ in range(40):
            xn, yn = x + t * dx, y + t * dy
            en = a * math.sin(kx * xn) * math.cos(ky * yn) - qz
            if 0.5 * ((xn - qx) ** 2 + (yn - qy) ** 2 + en * en) <= f0 * (1.0 + 1e-12) + 1e-300:
                break
            t *= 0.5
        x, y = x + t * dx, y + t * dy
    return None


@pytest.mark.skipif(not HYPOT_MATCHES, reason="math.hypot of another CPython")
@pytest.mark.parametrize("name", ["panel", "steep_panel"])
def test_the_compiled_panel_newton_is_the_python_one_bit_for_bit(name: str) -> None:
    """:func:`panel_foot_xy` against the Python Newton it replaced, on points 1 mm to 30 cm
    from the panel and 10⁷ m away (where neither converges)."""
    panel = _SURFACES[name](Pose())
    kx, ky = panel.wavenumbers
    rng = np.random.default_rng(21)
    failed = 0
    for scale in (0.001, 0.01, 0.1, 0.3, 1e7):
        for _ in range(400):
            q = rng.normal(size=3) * scale
            expected = _reference_closest_xy(panel.amplitude, kx, ky, q)
            converged, x, y = panel_foot_xy(panel.amplitude, kx, ky, q)
            assert converged == (expected is not None), q
            if expected is None:
                failed += 1
            else:
                assert (x, y) == expected, q
    assert failed > 0

"""Bodies built from CollisionSpec, and the primitives whose PyBullet contact normals are exact.

Only the sphere and the box (planes) are checked for exact normals: the world's
``contact_geometry="auto"`` collides with those bodies directly and with a tangent-plane proxy
box for every other surface (cylinders, meshes), whose normal is then ∇φ by construction
(``tests/sim/test_world.py``), whatever PyBullet's cylinder or mesh normals are.

The normal checks use a free probe sphere the size of the tool tip, placed 0.1 mm deep at
points along a grid of surface coordinates (``resetBasePositionAndOrientation``), then
``performCollisionDetection``; the probe is moved far away between points so that every
reading starts from an empty contact manifold.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

from ortho_gym.sim.collision import MAX_MESH_INDICES, create_body
from ortho_gym.surfaces import CollisionSpec, Panel, Plane, Pose, Sphere

TIP_RADIUS = 0.01
DEPTH = 1e-4
#: A pipe lying along the world y axis.
_PIPE_ROTATION = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


@pytest.fixture
def client() -> BulletClient:
    c = BulletClient(pybullet.DIRECT)
    yield c
    c.disconnect()


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(min(1.0, max(-1.0, float(np.dot(a, b))))))


def _probe_normals(client: BulletClient, surface, uv: np.ndarray) -> tuple[float, float]:
    """Worst angle (deg) of the deepest contact normal and worst depth error (m)."""
    body = create_body(client, surface.collision())
    probe = create_body(client, CollisionSpec("sphere", Pose(), radius=TIP_RADIUS), mass=1.0)
    worst_angle = 0.0
    worst_depth = 0.0
    for u, v in uv:
        point = surface.chart(u, v)
        normal = surface.grad(point)
        client.resetBasePositionAndOrientation(probe, [0.0, 0.0, 50.0], [0, 0, 0, 1])
        client.performCollisionDetection()
        centre = point + (TIP_RADIUS - DEPTH) * normal
        client.resetBasePositionAndOrientation(probe, centre.tolist(), [0, 0, 0, 1])
        client.performCollisionDetection()
        points = client.getContactPoints(probe, body)
        assert points, f"no contact at (u, v) = ({u}, {v})"
        deepest = min(points, key=lambda pt: pt[8])
        # contactNormalOnB points from B (the surface) to A (the probe): the outward normal.
        worst_angle = max(worst_angle, _angle_deg(np.array(deepest[7]), normal))
        worst_depth = max(worst_depth, abs(deepest[8] + DEPTH))
    return worst_angle, worst_depth


def _grid(half: float, n: int) -> np.ndarray:
    u, v = np.meshgrid(np.linspace(-half, half, n), np.linspace(-half, half, n))
    return np.stack([u.ravel(), v.ravel()], axis=-1)


def test_primitive_bodies_have_the_spec_geometry(client: BulletClient) -> None:
    pose = Pose((0.4, -0.1, 0.3), (0.0, 0.0, math.sin(0.2), math.cos(0.2)))
    specs = {
        "box": CollisionSpec("box", pose, half_extents=(0.2, 0.1, 0.05)),
        "sphere": CollisionSpec("sphere", pose, radius=0.15),
        "cylinder": CollisionSpec("cylinder", Pose((0.4, -0.1, 0.3)), radius=0.08, height=0.6),
    }
    for kind, spec in specs.items():
        body = create_body(client, spec)
        position, orientation = client.getBasePositionAndOrientation(body)
        np.testing.assert_allclose(position, spec.pose.position, atol=1e-12, err_msg=kind)
        np.testing.assert_allclose(orientation, spec.pose.orientation, atol=1e-12, err_msg=kind)
        assert client.getDynamicsInfo(body, -1)[0] == 0.0  # static
    lo, hi = (np.array(v) for v in client.getAABB(2))
    np.testing.assert_allclose(hi - lo, [0.16, 0.16, 0.6], atol=1e-3)  # cylinder along z
    lo, hi = (np.array(v) for v in client.getAABB(1))
    np.testing.assert_allclose(hi - lo, [0.3, 0.3, 0.3], atol=1e-3)


def test_mesh_body_and_visual_only_body(client: BulletClient) -> None:
    panel = Panel(Pose((0.5, 0.0, 0.2)), half_size=(0.05, 0.05), resolution=0.005)
    mesh = create_body(client, panel.collision())
    visual = create_body(
        client, panel.with_pose(Pose((0.5, 0.5, 0.2))).collision(), collision=False
    )
    probe = create_body(client, CollisionSpec("sphere", Pose(), radius=TIP_RADIUS), mass=1.0)
    for body, y, expected in ((mesh, 0.0, True), (visual, 0.5, False)):
        top = panel.chart(0.0, 0.0) + np.array([0.0, y, TIP_RADIUS - DEPTH])
        client.resetBasePositionAndOrientation(probe, top.tolist(), [0, 0, 0, 1])
        client.performCollisionDetection()
        assert bool(client.getContactPoints(probe, body)) is expected


def test_create_body_rejects_bad_specs(client: BulletClient) -> None:
    pose = Pose()
    with pytest.raises(ValueError, match="kind='torus'"):
        create_body(client, CollisionSpec("torus", pose, radius=1.0))  # type: ignore[arg-type]
    with pytest.raises(ValueError, match=r"radius=-0\.1"):
        create_body(client, CollisionSpec("sphere", pose, radius=-0.1))
    with pytest.raises(ValueError, match="half_extents"):
        create_body(client, CollisionSpec("box", pose, half_extents=(0.1, 0.0, 0.1)))
    with pytest.raises(ValueError, match="height"):
        create_body(client, CollisionSpec("cylinder", pose, radius=0.1))
    vertices = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    with pytest.raises(ValueError, match="static"):
        create_body(client, CollisionSpec("mesh", pose, vertices=vertices, indices=(0, 1, 2)), 1.0)
    with pytest.raises(ValueError, match="out of range"):
        create_body(client, CollisionSpec("mesh", pose, vertices=vertices, indices=(0, 1, 3)))
    with pytest.raises(ValueError, match="multiple of 3"):
        create_body(client, CollisionSpec("mesh", pose, vertices=vertices, indices=(0, 1)))
    with pytest.raises(ValueError, match="limit"):
        big = (0, 1, 2) * (MAX_MESH_INDICES // 3 + 1)
        create_body(client, CollisionSpec("mesh", pose, vertices=vertices, indices=big))
    with pytest.raises(ValueError, match="no shape"):
        create_body(
            client, CollisionSpec("sphere", pose, radius=0.1), collision=False, visual=False
        )


def test_sphere_and_plane_contact_normals_are_exact(client: BulletClient) -> None:
    sphere = Sphere(Pose((0.5, 0.1, 0.2)), radius=0.25)
    plane = Plane(Pose.from_rotation(_PIPE_ROTATION, np.array([0.5, 0.0, 0.2])))
    for surface in (sphere, plane):
        angle, depth = _probe_normals(client, surface, _grid(0.2, 9))
        print(f"{surface.name}: worst normal angle {angle:.2e} deg, depth error {depth:.1e} m")
        assert angle < 1e-3
        assert depth < 1e-9

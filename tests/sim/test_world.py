"""The simulated world: lifetime, determinism, plant == model, contact, perturbations."""

from __future__ import annotations

import dataclasses
import functools
import gc
import math

import numpy as np
import pybullet
import pytest

from ortho_gym.robot.spec import RobotSpec, make_robot_spec
from ortho_gym.sim import ContactReading, Perturbations, World, WorldConfig
from ortho_gym.surfaces import Cylinder, Panel, Plane, Pose, Sphere

#: A plane far below every robot: no contact.
FAR_PLANE = Plane(Pose((0.5, 0.0, -5.0)))
#: Curved surfaces at the identity pose, with the contact geometry "auto" picks for them.
_CURVED = {
    "sphere": (Sphere(Pose(), radius=0.25), "body"),
    "cylinder": (
        Cylinder(Pose.from_rotation(np.diag([1.0, -1.0, -1.0])), 0.08, 0.6),
        "tangent_plane",
    ),
    "panel": (Panel(Pose()), "tangent_plane"),
}


@functools.cache
def _spec(name: str) -> RobotSpec:
    return make_robot_spec(name)


@functools.cache
def _home_tip(name: str) -> tuple[float, float, float]:
    with World(_spec(name), FAR_PLANE) as world:
        return tuple(float(v) for v in world.tip_position())  # type: ignore[return-value]


def _rss_mb() -> float:
    with open("/proc/self/status") as status:
        for line in status:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    raise RuntimeError("VmRSS not found")


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(min(1.0, max(-1.0, float(np.dot(a, b))))))


def _under_tip(base, u: float, v: float, name: str = "iiwa7"):
    """``base`` (at the identity pose) moved so that chart(u, v) touches the home tip."""
    point = base.chart(u, v)
    normal = base.grad(point)
    tip = np.array(_home_tip(name))
    p = tip - _spec(name).tool_radius * normal - point
    return base.with_pose(Pose((float(p[0]), float(p[1]), float(p[2]))))


def _gravity(world: World, q: np.ndarray) -> np.ndarray:
    zeros = [0.0] * world.n_joints
    return np.array(world.client.calculateInverseDynamics(world.robot_id, q.tolist(), zeros, zeros))


def _jacobian(world: World, q: np.ndarray) -> np.ndarray:
    zeros = [0.0] * world.n_joints
    jac, _ = world.client.calculateJacobian(
        world.robot_id, world.tool_link, [0.0, 0.0, 0.0], q.tolist(), zeros, zeros
    )
    return np.array(jac)


def _press_torque(world: World, surface, force: float, hold: np.ndarray) -> np.ndarray:
    """g(q) + J_xᵀ(−f n + tangential PD about ``hold``): press with ``force`` N along −n."""
    q, _ = world.joint_state()
    x, v = world.tip_position(), world.tip_velocity()
    n = surface.grad(x)
    e = hold - x
    e_t = e - (e @ n) * n
    v_t = v - (v @ n) * n
    return _gravity(world, q) + _jacobian(world, q).T @ (300.0 * e_t - 30.0 * v_t - force * n)


def _press(world: World, surface, force: float, ticks: int) -> None:
    hold = world.tip_position().copy()
    for _ in range(ticks):
        world.step(_press_torque(world, surface, force, hold))


# ------------------------------------------------------------------------------- config


def test_config_validation_names_the_bad_value() -> None:
    with pytest.raises(ValueError, match="time_step=0"):
        WorldConfig(time_step=0.0)
    with pytest.raises(ValueError, match="contact_stiffness=-1"):
        WorldConfig(contact_stiffness=-1.0)
    with pytest.raises(ValueError, match="solver_iterations=0"):
        WorldConfig(solver_iterations=0)
    with pytest.raises(ValueError, match="contact_geometry='mesh'"):
        WorldConfig(contact_geometry="mesh")
    with pytest.raises(ValueError, match=r"payload_mass=-0\.1"):
        Perturbations(payload_mass=-0.1)
    with pytest.raises(ValueError, match="inertia_scale=0"):
        Perturbations(inertia_scale=0.0)
    with pytest.raises(ValueError, match="actuation_delay=-1"):
        Perturbations(actuation_delay=-1)
    with pytest.raises(ValueError, match="torque_limit entry"):
        Perturbations(torque_limit=(10.0, -1.0))
    with pytest.raises(ValueError, match="surface_tilt"):
        Perturbations(surface_tilt=(0.1,))  # type: ignore[arg-type]


def test_world_rejects_bad_arguments() -> None:
    with pytest.raises(ValueError, match="render_mode='video'"):
        World(_spec("planar2"), FAR_PLANE, render_mode="video")
    with pytest.raises(ValueError, match="torque_limit has 3 entries"):
        World(_spec("planar2"), FAR_PLANE, perturbations=Perturbations(torque_limit=(1, 1, 1)))
    with World(_spec("planar2"), FAR_PLANE) as world:
        with pytest.raises(ValueError, match="shape"):
            world.step(np.zeros(3))
        with pytest.raises(ValueError, match="finite"):
            world.step(np.array([0.0, np.nan]))
        with pytest.raises(ValueError, match="shape"):
            world.reset(np.zeros(7))
        with pytest.raises(ValueError, match="width"):
            world.render(0, 10)
        with pytest.raises(ValueError, match="render_mode='rgb_array'"):
            world.render(64, 48)  # made without a render mode: no visual shapes


# ------------------------------------------------------------------------------- lifetime


def test_create_close_cycles_release_clients_and_memory() -> None:
    spec, surface = _spec("iiwa7"), Plane(Pose((0.6, 0.0, 0.3)))
    for _ in range(10):  # warm-up: imports, caches, allocator pools, and the tick kernels
        world = World(spec, surface)  # (their first step loads numba's machinery: ~44 MB once)
        world.step(np.zeros(world.n_joints))
        world.close()
    before = _rss_mb()
    for _ in range(200):
        world = World(spec, surface)
        world.step(np.zeros(world.n_joints))
        cid = world.client_id
        assert pybullet.getConnectionInfo(cid)["isConnected"] == 1
        world.close()
        world.close()  # idempotent
        assert not world.is_connected
        assert pybullet.getConnectionInfo(cid)["isConnected"] == 0
    growth = _rss_mb() - before
    print(f"RSS growth over 200 create/close cycles: {growth:.1f} MB")
    assert growth < 30.0


def test_panel_worlds_do_not_leak_the_mesh() -> None:
    """PyBullet leaks the Python lists given to createVisualShape (~25 MB per panel).
    The allocator's heap settles over the first ten or so worlds (about 11 MB, then flat
    to 48 worlds), so the growth is measured after a dozen; what other tests left in the
    heap moves it by ±20 MB (measured), against the 300 MB a leak would add."""
    spec, panel = _spec("iiwa7"), Panel(Pose((0.6, 0.0, 0.3)))
    for _ in range(12):
        World(spec, panel).close()
    before = _rss_mb()
    for _ in range(12):
        World(spec, panel).close()
    growth = _rss_mb() - before
    print(f"RSS growth over 12 panel-world cycles: {growth:.1f} MB")
    assert growth < 60.0  # 25 MB a world leaked: 300 MB


def test_garbage_collected_world_disconnects_and_closed_world_refuses_calls() -> None:
    world = World(_spec("planar2"), FAR_PLANE)
    cid = world.client_id
    del world
    gc.collect()
    assert pybullet.getConnectionInfo(cid)["isConnected"] == 0
    world = World(_spec("planar2"), FAR_PLANE)
    world.close()
    for call in (world.joint_state, world.contact, world.tip_position, world.render):
        with pytest.raises(RuntimeError, match="closed"):
            call()
    with pytest.raises(RuntimeError, match="closed"):
        world.step(np.zeros(2))


# ------------------------------------------------------------------------------- determinism


def _scenario(world: World, surface, ticks: int, seed: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    hold = np.array(_home_tip("iiwa7"))
    out = []
    for _ in range(ticks):
        tau = _press_torque(world, surface, 8.0, hold) + rng.normal(0.0, 0.2, world.n_joints)
        world.step(tau)
        q, dq = world.joint_state()
        out.append(np.concatenate([q, dq, [world.contact().force]]))
    return out


@pytest.mark.parametrize("surface_name", ["plane", "panel"])
def test_two_worlds_with_the_same_calls_are_bit_identical(surface_name: str) -> None:
    base = Plane(Pose()) if surface_name == "plane" else Panel(Pose(), half_size=(0.1, 0.1))
    surface = _under_tip(base, 0.01, 0.0)
    runs = []
    for _ in range(2):
        with World(_spec("iiwa7"), surface) as world:
            runs.append(np.array(_scenario(world, surface, 500, seed=3)))
    assert runs[0][-1, -1] > 5.0  # in contact
    assert np.array_equal(runs[0], runs[1])


@pytest.mark.parametrize("surface_name", ["plane", "cylinder"])
def test_reset_world_behaves_like_a_fresh_one(surface_name: str) -> None:
    base = Plane(Pose()) if surface_name == "plane" else _CURVED["cylinder"][0]
    surface = _under_tip(base, 0.0, 0.0)
    spec = _spec("iiwa7")
    with World(spec, surface) as used, World(spec, surface) as fresh:
        _scenario(used, surface, 300, seed=1)
        used.reset(np.array(spec.home_vector()))
        assert used.time == 0.0 and used.ticks == 0
        a = np.array(_scenario(used, surface, 300, seed=2))
        b = np.array(_scenario(fresh, surface, 300, seed=2))
    assert np.array_equal(a, b)


# ------------------------------------------------------------------------------- plant == model


@pytest.mark.parametrize("name", ["planar2", "iiwa7", "panda"])
def test_free_motion_obeys_the_model_with_joint_damping(name: str) -> None:
    """ddq = H⁻¹(τ − C q̇ − g − B₀ q̇) exactly: PyBullet applies the URDF damping B₀ itself."""
    spec = _spec(name)
    rng = np.random.default_rng(7)
    with World(spec, FAR_PLANE) as world:
        np.testing.assert_array_equal(world.joint_damping, spec.damping_vector())
        assert world.joint_names == spec.joint_names()
        c, n, dt = world.client, world.n_joints, world.config.time_step
        for _ in range(5):
            q0 = np.array(spec.home_vector()) + rng.uniform(-0.3, 0.3, n)
            dq0 = rng.uniform(-1.0, 1.0, n)
            tau = rng.uniform(-2.0, 2.0, n)
            world.reset(q0, dq0)
            world.step(tau)
            q1, dq1 = world.joint_state()
            mass = np.array(c.calculateMassMatrix(world.robot_id, q0.tolist()))
            bias = np.array(
                c.calculateInverseDynamics(world.robot_id, q0.tolist(), dq0.tolist(), [0.0] * n)
            )
            ddq_model = np.linalg.solve(mass, tau - bias - world.joint_damping * dq0)
            ddq_plant = (dq1 - dq0) / dt
            scale = max(1.0, float(np.abs(ddq_model).max()))
            np.testing.assert_allclose(ddq_plant, ddq_model, rtol=0, atol=1e-9 * scale)
            np.testing.assert_allclose(q1, q0 + dt * dq1, rtol=0, atol=1e-14)  # symplectic Euler


@pytest.mark.parametrize("name", ["planar2", "iiwa7"])
def test_gravity_compensation_holds_the_arm_still(name: str) -> None:
    spec = _spec(name)
    home = np.array(spec.home_vector())
    with World(spec, FAR_PLANE) as world:
        for _ in range(1000):
            q, _ = world.joint_state()
            world.step(_gravity(world, q))
        q, dq = world.joint_state()
        assert world.time == pytest.approx(1.0)
    assert np.abs(q - home).max() < 1e-6
    assert np.abs(dq).max() < 1e-5


def test_tip_velocity_is_the_jacobian_times_joint_velocity() -> None:
    """PyBullet's link velocity equals J_x q̇ to ~3e-7 relative (its cached link transforms)."""
    with World(_spec("iiwa7"), FAR_PLANE) as world:
        rng = np.random.default_rng(0)
        world.reset(np.array(_spec("iiwa7").home_vector()), rng.uniform(-1, 1, 7))
        for _ in range(3):
            world.step(rng.uniform(-1, 1, 7))
            q, dq = world.joint_state()
            expected = _jacobian(world, q) @ dq
            np.testing.assert_allclose(world.tip_velocity(), expected, rtol=0, atol=5e-7)


# ------------------------------------------------------------------------------- contact


@pytest.mark.parametrize(("name", "stiffness"), [("iiwa7", 1e5), ("planar2", 1e4)])
def test_pressing_a_plane_gives_the_commanded_force_and_f_over_k(
    name: str, stiffness: float
) -> None:
    surface = _under_tip(Plane(Pose()), 0.0, 0.0, name)
    force = 10.0
    config = WorldConfig(contact_stiffness=stiffness)
    with World(_spec(name), surface, config) as world:
        assert world.contact_geometry == "body"
        _press(world, surface, force, 1500)
        reading = world.contact()
        gap = surface.phi(world.tip_position()) - _spec(name).tool_radius
    print(f"{name}: force {reading.force:.6f} N, penetration {-reading.distance * 1e6:.4f} um")
    assert isinstance(reading, ContactReading) and reading.in_contact
    assert reading.force == pytest.approx(force, abs=1e-3)
    assert reading.distance == pytest.approx(-force / stiffness, rel=1e-4)
    assert gap == pytest.approx(reading.distance, abs=5e-8)
    assert _angle_deg(reading.normal, np.array([0.0, 0.0, 1.0])) < 1e-6


#: Worst angle (deg) between the contact normal and ∇φ over the four pressing points, measured.
MEASURED_NORMAL_ANGLE_DEG = {"sphere": 4.09e-6, "cylinder": 1.21e-6, "panel": 1.21e-6}


@pytest.mark.parametrize("surface_name", list(_CURVED))
def test_contact_normal_on_curved_surfaces_is_the_analytic_normal(surface_name: str) -> None:
    """Pressing 10 N at several points: normal within 3× the measured angle, force, f/k."""
    base, geometry = _CURVED[surface_name]
    worst = 0.0
    for u, v in ((0.0, 0.0), (0.04, -0.03), (-0.06, 0.05), (0.1, 0.08)):
        surface = _under_tip(base, u, v)
        with World(_spec("iiwa7"), surface) as world:
            assert world.contact_geometry == geometry
            _press(world, surface, 10.0, 800)
            reading = world.contact()
            analytic = surface.grad(world.tip_position())
            gap = surface.phi(world.tip_position()) - _spec("iiwa7").tool_radius
        worst = max(worst, _angle_deg(reading.normal, analytic))
        assert reading.force == pytest.approx(10.0, abs=0.02)
        assert gap == pytest.approx(-1e-4, rel=0.01)
    print(f"{surface_name}: worst contact-normal angle {worst:.2e} deg")
    assert worst < 3 * MEASURED_NORMAL_ANGLE_DEG[surface_name]


@pytest.mark.parametrize("surface_name", ["cylinder", "panel"])
def test_proxy_box_top_face_is_the_tangent_plane_at_the_closest_point(surface_name: str) -> None:
    """Each tick the proxy's top face is the tangent plane of the true surface at π(x).

    Before every tick the box is placed from the tip centre x: its local z axis is ∇φ(π(x))
    and its top face passes through π(x), the closest surface point; both to 1e-9 while the
    tip slides across the surface (so π(x) moves over the curvature).
    """
    base, _ = _CURVED[surface_name]
    surface = _under_tip(base, 0.02, -0.01)
    r = _spec("iiwa7").tool_radius
    config = WorldConfig(contact_geometry="tangent_plane")
    with World(_spec("iiwa7"), surface, config) as world:
        assert world.contact_body_id != world.surface_id
        shape = world.client.getCollisionShapeData(world.contact_body_id, -1)[0]
        half_depth = 0.5 * shape[3][2]  # box dimensions (full extents)
        for i in range(300):
            s = max(0.0, i * 1e-3 - 0.1) * 0.075  # 7.5 cm/s after 0.1 s
            target = surface.chart(0.02 + s, -0.01 + 0.5 * s)
            x = world.tip_position().copy()
            world.step(_press_torque(world, surface, 10.0, target + r * surface.grad(target)))
            centre, orientation = world.client.getBasePositionAndOrientation(world.contact_body_id)
            axes = np.array(pybullet.getMatrixFromQuaternion(orientation)).reshape(3, 3)
            closest = np.asarray(surface.project(x))
            normal = surface.grad(closest)
            np.testing.assert_allclose(axes[:, 2], normal, atol=1e-9)
            np.testing.assert_allclose(np.array(centre) + half_depth * normal, closest, atol=1e-9)
        assert world.contact().in_contact
        moved = np.linalg.norm(world.tip_position() - np.array(_home_tip("iiwa7")))
        assert moved > 0.005  # measured 8.7 mm


def test_body_mode_collides_with_the_surface_body_itself() -> None:
    """``contact_geometry="body"``: the reading is PyBullet's contact with the mesh body.

    No figure of PyBullet's mesh normals is pinned here: the reading must be the summary of
    the raw tip–mesh contact points (one point: its own normal, depth and force).
    """
    panel = _under_tip(Panel(Pose()), 0.03, -0.02)
    config = WorldConfig(contact_geometry="body")
    with World(_spec("iiwa7"), panel, config) as world:
        assert world.contact_geometry == "body"
        assert world.contact_body_id == world.surface_id
        _press(world, panel, 10.0, 800)
        reading = world.contact()
        points = world.client.getContactPoints(
            world.robot_id, world.surface_id, world.tool_link, -1
        )
    assert points and reading.in_contact
    forces = np.array([p[9] for p in points])
    resultant = forces @ np.array([p[7] for p in points])
    assert reading.force == pytest.approx(float(np.linalg.norm(resultant)), rel=1e-12)
    np.testing.assert_allclose(reading.normal, resultant / np.linalg.norm(resultant), atol=1e-12)
    assert reading.distance == pytest.approx(min(p[8] for p in points), abs=1e-15)
    assert reading.force > 0.0


def test_sliding_on_the_panel_keeps_the_analytic_normal_and_a_smooth_force() -> None:
    panel = _under_tip(Panel(Pose()), 0.03, -0.02)
    r = _spec("iiwa7").tool_radius
    angles, forces = [], []
    with World(_spec("iiwa7"), panel) as world:
        for i in range(1500):
            s = max(0.0, i * 1e-3 - 0.3) * 0.05  # 5 cm/s after 0.3 s
            target = panel.chart(0.03 + s, -0.02 + 0.3 * s)
            hold = target + r * panel.grad(target)
            world.step(_press_torque(world, panel, 10.0, hold))
            if i >= 300:
                reading = world.contact()
                assert reading.in_contact
                angles.append(_angle_deg(reading.normal, panel.grad(world.tip_position())))
                forces.append(reading.force)
    print(f"panel sliding: worst angle {max(angles):.3f} deg, force {min(forces):.2f}", end="")
    print(f"..{max(forces):.2f} N")
    assert max(angles) < 0.08  # measured 0.026°
    assert 9.0 < min(forces) and max(forces) < 11.0  # measured 9.64 … 10.28 N


# ------------------------------------------------------------------------------- perturbations


def test_payload_and_inertia_scale_change_the_plant_only() -> None:
    spec = _spec("iiwa7")
    q = np.array(spec.home_vector()) + 0.1
    with World(spec, FAR_PLANE) as nominal:
        h0 = np.array(nominal.client.calculateMassMatrix(nominal.robot_id, q.tolist()))
        jac = _jacobian(nominal, q)
        masses = [nominal.client.getDynamicsInfo(nominal.robot_id, j)[0] for j in range(-1, 8)]
    with World(spec, FAR_PLANE, perturbations=Perturbations(payload_mass=0.5)) as world:
        assert world.client.getDynamicsInfo(world.robot_id, world.tool_link)[0] == pytest.approx(
            spec.tool_mass + 0.5
        )
        h = np.array(world.client.calculateMassMatrix(world.robot_id, q.tolist()))
        np.testing.assert_allclose(h - h0, 0.5 * jac.T @ jac, atol=1e-10)  # point mass at tip
    with World(spec, FAR_PLANE, perturbations=Perturbations(inertia_scale=1.5)) as world:
        scaled = [world.client.getDynamicsInfo(world.robot_id, j)[0] for j in range(-1, 8)]
        np.testing.assert_allclose(scaled, 1.5 * np.array(masses), rtol=1e-12)
        h = np.array(world.client.calculateMassMatrix(world.robot_id, q.tolist()))
        np.testing.assert_allclose(h, 1.5 * h0, rtol=1e-10, atol=1e-12)


def test_torque_limits_clip_the_applied_torque() -> None:
    limit = (5.0, 2.0)
    rng = np.random.default_rng(1)
    commands = rng.uniform(-10.0, 10.0, (50, 2))
    pert = Perturbations(torque_limit=limit)
    with (
        World(_spec("planar2"), FAR_PLANE, perturbations=pert) as clipped,
        World(_spec("planar2"), FAR_PLANE) as plain,
    ):
        for tau in commands:
            clipped.step(tau)
            expected = np.clip(tau, -np.array(limit), np.array(limit))
            np.testing.assert_array_equal(clipped.applied_torque, expected)
            plain.step(expected)
            np.testing.assert_array_equal(clipped.joint_state()[0], plain.joint_state()[0])


def test_actuation_delay_shifts_the_torques_by_k_ticks() -> None:
    k = 3
    commands = np.random.default_rng(2).uniform(-3.0, 3.0, (40, 2))
    shifted = np.vstack([np.zeros((k, 2)), commands[:-k]])
    pert = Perturbations(actuation_delay=k)
    with (
        World(_spec("planar2"), FAR_PLANE, perturbations=pert) as delayed,
        World(_spec("planar2"), FAR_PLANE) as plain,
    ):
        for _ in range(2):  # the delay line is refilled with zeros on reset
            for tau, late in zip(commands, shifted, strict=True):
                delayed.step(tau)
                plain.step(late)
                np.testing.assert_array_equal(delayed.applied_torque, late)
                np.testing.assert_array_equal(delayed.joint_state()[1], plain.joint_state()[1])
            home = np.array(_spec("planar2").home_vector())
            delayed.reset(home)
            plain.reset(home)


def test_force_sensor_noise_and_bias_statistics() -> None:
    surface = _under_tip(Plane(Pose()), 0.0, 0.0)
    pert = Perturbations(force_noise_std=0.5, force_bias=0.2)
    with World(_spec("iiwa7"), surface, perturbations=pert) as world:
        _press(world, surface, 10.0, 600)
        true = world.contact().force
        draws = np.array([world.measured_force(np.random.default_rng(5)) for _ in range(3)])
        assert np.all(draws == draws[0])  # the rng is the only source of randomness
        rng = np.random.default_rng(11)
        samples = np.array([world.measured_force(rng) for _ in range(20000)])
    assert samples.mean() == pytest.approx(true + 0.2, abs=0.02)
    assert samples.std() == pytest.approx(0.5, rel=0.03)
    with World(_spec("planar2"), FAR_PLANE) as quiet:
        rng = np.random.default_rng(11)
        state = rng.bit_generator.state
        assert quiet.measured_force(rng) == 0.0
        assert rng.bit_generator.state == state  # no draw without noise


def test_surface_pose_error_moves_the_simulated_surface() -> None:
    nominal = _under_tip(Plane(Pose()), 0.0, 0.0)
    pert = Perturbations(surface_offset=0.002, surface_tilt=(0.05, -0.03))
    true_pose = pert.true_pose(nominal.pose)
    rx, ry = pert.surface_tilt
    cx, sx, cy, sy = math.cos(rx), math.sin(rx), math.cos(ry), math.sin(ry)
    rot_x = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    rot_y = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    np.testing.assert_allclose(
        true_pose.rotation, nominal.pose.rotation @ rot_x @ rot_y, atol=1e-12
    )
    np.testing.assert_allclose(
        np.subtract(true_pose.position, nominal.pose.position), [0.0, 0.0, 0.002], atol=1e-15
    )
    assert Perturbations().true_surface(nominal) is nominal
    with World(_spec("iiwa7"), nominal, perturbations=pert) as world:
        assert world.nominal_surface is nominal
        body = world.true_surface.collision().pose
        position, orientation = world.client.getBasePositionAndOrientation(world.surface_id)
        np.testing.assert_allclose(position, body.position, atol=1e-12)
        np.testing.assert_allclose(orientation, body.orientation, atol=1e-12)
        _press(world, world.true_surface, 5.0, 1500)
        reading = world.contact()
    true_normal = true_pose.rotation[:, 2]
    assert reading.force == pytest.approx(5.0, abs=0.01)
    assert _angle_deg(reading.normal, true_normal) < 1e-6
    assert _angle_deg(reading.normal, nominal.pose.rotation[:, 2]) > 3.0


def test_viscous_tip_friction_is_minus_xi_times_tip_velocity() -> None:
    """World with ξ == world without ξ plus the model term −ξJ_xᵀJ_x q̇ while in contact."""
    xi = 20.0
    surface = _under_tip(Plane(Pose()), 0.0, 0.0)
    pert = Perturbations(viscous_tip_friction=xi)
    start = np.array(_home_tip("iiwa7"))
    with (
        World(_spec("iiwa7"), surface, perturbations=pert) as rough,
        World(_spec("iiwa7"), surface) as smooth,
    ):
        for i in range(400):
            hold = start + np.array([0.05 * i * 1e-3, 0.0, 0.0])  # slide at 5 cm/s
            tau = _press_torque(smooth, surface, 10.0, hold)
            rough.step(_press_torque(rough, surface, 10.0, hold))
            if smooth.contact().in_contact:
                q, dq = smooth.joint_state()
                jac = _jacobian(smooth, q)
                tau = tau - xi * jac.T @ (jac @ dq)
            smooth.step(tau)
        assert rough.contact().in_contact and np.linalg.norm(rough.tip_velocity()) > 0.01
        np.testing.assert_allclose(rough.joint_state()[0], smooth.joint_state()[0], atol=1e-9)
        np.testing.assert_allclose(rough.joint_state()[1], smooth.joint_state()[1], atol=1e-7)


# ------------------------------------------------------------------------------- rendering


def test_render_returns_an_rgb_image() -> None:
    surface = _under_tip(Plane(Pose()), 0.0, 0.0)
    with World(_spec("iiwa7"), surface, render_mode="rgb_array") as world:
        image = world.render(160, 120)
    assert image.shape == (120, 160, 3)
    assert image.dtype == np.uint8
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 10


def _step_both_alike(one: World, other: World, tau: np.ndarray) -> bool:
    """Step both worlds with ``tau``; their joint states and every field of their contact
    readings must be equal, bit for bit. Whether the tip is in contact."""
    one.step(tau)
    other.step(tau)
    for mine, theirs in zip(one.joint_state(), other.joint_state(), strict=True):
        np.testing.assert_array_equal(mine, theirs)
    mine, theirs = one.contact(), other.contact()
    for field in dataclasses.fields(mine):
        a, b = getattr(mine, field.name), getattr(theirs, field.name)
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    return mine.in_contact


@pytest.mark.parametrize("robot", ["iiwa7", "panda"])
def test_a_world_without_visual_shapes_runs_the_same_physics(robot: str) -> None:
    """render_mode=None loads no visual shapes; the ticks are those of a rendering world,
    bit for bit (the tip 2 mm above a plane, random torques: it presses on it)."""
    surface = _under_tip(Plane(Pose()), 0.0, 0.002)
    rng = np.random.default_rng(3)
    touching = 0
    with World(_spec(robot), surface) as bare, World(
        _spec(robot), surface, render_mode="rgb_array"
    ) as rendering:
        for _ in range(300):
            touching += _step_both_alike(bare, rendering, rng.normal(scale=2.0, size=bare.n_joints))
    assert touching > 0, touching


@pytest.mark.parametrize("surface_name", ["cylinder", "panel"])
def test_the_compiled_proxy_placement_runs_the_python_placements_physics(
    surface_name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The proxy placed from compiled code (:func:`ortho_gym.sim.proxy.place_proxy`) gives
    the ticks of the surfaces' Python methods placing it, bit for bit: joint states and
    every contact field, the tip pressing and sliding (torques recorded from a third world),
    on a surface whose true pose is perturbed."""
    from ortho_gym.sim import world as world_module

    base, _ = _CURVED[surface_name]
    surface = _under_tip(base, 0.02, -0.01)
    r = _spec("iiwa7").tool_radius
    config = WorldConfig(contact_geometry="tangent_plane")
    plant = Perturbations(surface_offset=0.0004, surface_tilt=(0.01, -0.02))
    torques = []
    with World(_spec("iiwa7"), surface, config, perturbations=plant) as recorder:
        for i in range(250):
            s = max(0.0, i * 1e-3 - 0.05) * 0.075
            target = surface.chart(0.02 + s, -0.01 + 0.5 * s)
            hold = target + r * surface.grad(target)
            torques.append(_press_torque(recorder, surface, 10.0, hold))
            recorder.step(torques[-1])
    placed = []
    compiled_place = world_module.place_proxy

    def counting(*args):  # type: ignore[no-untyped-def]
        placed.append(1)
        return compiled_place(*args)

    monkeypatch.setattr(world_module, "place_proxy", counting)
    touching = 0
    with World(_spec("iiwa7"), surface, config, perturbations=plant) as compiled, World(
        _spec("iiwa7"), surface, config, perturbations=plant
    ) as python:
        assert compiled._proxy_description.shape == (6, 3)
        python._proxy_description = np.zeros((0, 3))  # the surfaces' methods place it
        python.reset(python.joint_state()[0])
        compiled.reset(compiled.joint_state()[0])
        for tau in torques:
            touching += _step_both_alike(compiled, python, tau)
    assert len(placed) >= len(torques), len(placed)
    assert touching > 100, touching


@pytest.mark.parametrize("surface_name", ["cylinder", "panel"])
def test_a_proxy_world_without_a_render_mode_runs_the_same_physics(surface_name: str) -> None:
    """Without a render mode the proxy world's surface body is a 1 mm marker at the surface's
    pose, not its mesh: the ticks are a rendering world's, bit for bit."""
    base, _ = _CURVED[surface_name]
    surface = _under_tip(base, 0.02, -0.01)
    config = WorldConfig(contact_geometry="tangent_plane")
    rng = np.random.default_rng(4)
    touching = 0
    with World(_spec("iiwa7"), surface, config) as bare, World(
        _spec("iiwa7"), surface, config, render_mode="rgb_array"
    ) as rendering:
        marker = bare.client.getVisualShapeData(bare.surface_id)
        assert marker[0][3][0] == pytest.approx(1e-3)  # the marker sphere's radius
        position, _ = bare.client.getBasePositionAndOrientation(bare.surface_id)
        expected, _ = rendering.client.getBasePositionAndOrientation(rendering.surface_id)
        np.testing.assert_array_equal(position, expected)
        hold = bare.tip_position().copy()
        for _ in range(300):
            tau = _press_torque(bare, surface, 8.0, hold) + rng.normal(scale=0.5, size=7)
            rendering.tip_position()  # (both worlds read the tip's link state alike)
            touching += _step_both_alike(bare, rendering, tau)
    assert touching > 100, touching

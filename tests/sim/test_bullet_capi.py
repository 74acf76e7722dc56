"""The C API kernels of a world's tick (ortho_gym.sim.bullet_capi): the same simulation, bit
for bit, as the pybullet calls they replace, and a clear fallback when there is no handle."""

from __future__ import annotations

import numpy as np
import pybullet
import pytest
from test_world import _press_torque, _under_tip  # tests/sim is on the path (rootdir-less)

from ortho_gym.robot.spec import make_robot_spec
from ortho_gym.sim import World, bullet_capi
from ortho_gym.sim.world import CAPI_VARIABLE
from ortho_gym.surfaces import Panel, Plane, Pose, Sphere

_SURFACES = {
    "plane": lambda: _under_tip(Plane(Pose()), 0.0, 0.0),  # the surface's own body
    "sphere": lambda: _under_tip(Sphere(Pose(), radius=0.25), 0.0, 0.0),
    "panel": lambda: _under_tip(Panel(Pose(), half_size=(0.1, 0.1)), 0.01, 0.0),  # the proxy
}


def _record(world: World, surface, ticks: int, seed: int) -> list[tuple]:
    """Per tick: q, q̇, the contact force, the reading and wrench, the contact tuples."""
    rng = np.random.default_rng(seed)
    hold = world.tip_position().copy()
    out = []
    for _ in range(ticks):
        tau = _press_torque(world, surface, 8.0, hold) + rng.normal(0.0, 0.2, world.n_joints)
        world.step(tau)
        q, dq = world.joint_state()
        force = world.contact_force()
        reading = world.contact()
        wrench = world.contact_wrench().as_array()
        points = world._contact_points()
        out.append((q.tolist(), dq.tolist(), force, reading.distance, reading.normal.tolist(),
                    wrench.tolist(), points))  # fmt: skip
    return out


@pytest.mark.parametrize("surface_name", sorted(_SURFACES))
def test_the_kernels_simulate_bit_for_bit_as_the_pybullet_calls(
    surface_name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    surface = _SURFACES[surface_name]()
    spec = make_robot_spec("iiwa7")
    with World(spec, surface) as fast:
        assert fast.capi == (True, "")
        kernels = _record(fast, surface, 300, seed=4)
    monkeypatch.setenv(CAPI_VARIABLE, "0")
    with World(spec, surface) as slow:
        assert slow.capi == (False, f"{CAPI_VARIABLE}=0")
        calls = _record(slow, surface, 300, seed=4)
    assert max(tick[2] for tick in calls) > 5.0  # pressing: the contact path is exercised
    assert any(tick[6] == () for tick in calls) or all(tick[6] for tick in calls)
    assert kernels == calls  # every float, int and tuple equal


def test_the_contact_tuples_are_those_of_get_contact_points() -> None:
    surface = _SURFACES["sphere"]()
    with World(make_robot_spec("iiwa7"), surface) as world:
        hold = world.tip_position().copy()
        for _ in range(200):
            world.step(_press_torque(world, surface, 8.0, hold))
        expected = pybullet.getContactPoints(
            world.robot_id, world.contact_body_id, world.tool_link, -1,
            physicsClientId=world.client_id,
        )  # fmt: skip
        assert len(expected) == 1
        world._contact_rows = np.zeros((0, bullet_capi.CONTACT_COLUMNS))  # too small: grows
        world._force = None
        assert world._contact_points() == expected
        assert world._contact_rows.shape[0] >= 1
        assert world.contact_force() == expected[0][9]


def test_a_client_id_without_a_handle_is_refused_with_the_reason() -> None:
    handle, reason = bullet_capi.client_handle(1000, 0)
    assert handle is None and "no handle" in reason
    handle, reason = bullet_capi.client_handle(-1, 0)
    assert handle is None and "outside" in reason


def test_a_handle_that_answers_otherwise_than_pybullet_is_refused() -> None:
    with World(make_robot_spec("planar2"), Plane(Pose((0.0, 0.0, -5.0)))) as world:
        bodies = pybullet.getNumBodies(physicsClientId=world.client_id)
        assert bullet_capi.client_handle(world.client_id, bodies)[0] is not None
        handle, reason = bullet_capi.client_handle(world.client_id, bodies + 1)
        assert handle is None and "does not answer" in reason


def test_non_finite_joint_states_are_reported_not_raised() -> None:
    with World(make_robot_spec("planar2"), Plane(Pose((0.0, 0.0, -5.0)))) as world:
        assert world.joint_state_finite()
        for _ in range(50):
            world.step(np.full(world.n_joints, 1e12))
            if not world.joint_state_finite():
                break
        q, dq = world.joint_state()
        assert world.joint_state_finite() == bool(np.isfinite(q).all() and np.isfinite(dq).all())


def _box_on_floor() -> tuple[int, int, int]:
    """A client of its own with a 10 cm box resting flat on a fixed 2 m box: a contact of 4
    points, the corners (box–box; a plane gives the resting box 2). (client, floor, box)"""
    cid = pybullet.connect(pybullet.DIRECT)
    kw = {"physicsClientId": cid}
    floor_shape = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[1.0, 1.0, 0.1],
                                                **kw)  # fmt: skip
    floor = pybullet.createMultiBody(0.0, floor_shape, basePosition=[0.0, 0.0, -0.1], **kw)
    box_shape = pybullet.createCollisionShape(pybullet.GEOM_BOX, halfExtents=[0.05] * 3, **kw)
    box = pybullet.createMultiBody(1.0, box_shape, basePosition=[0.0, 0.0, 0.05], **kw)
    pybullet.setGravity(0.0, 0.0, -9.81, **kw)
    for _ in range(20):
        pybullet.stepSimulation(**kw)
    return cid, floor, box


def _row_tuple(row: np.ndarray) -> tuple:
    """One row of the C API's contact buffer as ``getContactPoints`` gives the point."""
    ints = row[:3].copy().view(np.int32)[: bullet_capi.CONTACT_INT_FIELDS].tolist()
    r = row.tolist()
    return (*ints, tuple(r[3:6]), tuple(r[6:9]), tuple(r[9:12]), r[12], r[13], r[14],
            tuple(r[16:19]), r[15], tuple(r[19:22]))  # fmt: skip


@pytest.mark.parametrize(
    "spare", [-1, 0, 1], ids=["one-point-more", "exactly-full", "one-row-more"]
)
def test_the_contact_rows_copied_are_as_many_as_the_buffer_holds(spare: int) -> None:
    """``read_contact_points`` into a buffer of one row fewer than the points, exactly as many,
    and one more: it reports every point, fills every row it has up to the points, each as
    ``getContactPoints`` gives it, and writes nothing beyond (a copy of one row fewer when
    the buffer is full survived the whole default run)."""
    cid, floor, box = _box_on_floor()
    try:
        expected = pybullet.getContactPoints(box, floor, -1, -1, physicsClientId=cid)
        count = len(expected)
        assert count == 4  # the corners
        bodies = pybullet.getNumBodies(physicsClientId=cid)
        handle, reason = bullet_capi.client_handle(cid, bodies)
        assert handle is not None, reason
        rows = np.full((count + spare, bullet_capi.CONTACT_COLUMNS), np.nan)
        info = np.zeros(2, dtype=np.int64)
        assert bullet_capi.read_contact_points(handle, box, floor, -1, -1, info, rows) == count
        kept = min(count, rows.shape[0])
        assert [_row_tuple(row) for row in rows[:kept]] == list(expected[:kept])
        assert np.isnan(rows[kept:]).all()  # no row past the points written
    finally:
        pybullet.disconnect(cid)

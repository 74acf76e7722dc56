"""The compiled contact wrench against its Python form, bit for bit, with several points."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from ortho_gym.sim import bullet_capi
from ortho_gym.sim.world import World
from ortho_gym.sim.wrench import wrench_from_rows


def _python_wrench(rows: np.ndarray, count: int, centre: np.ndarray) -> np.ndarray:
    """``World._contact_wrench_of_tuples`` on the tuples ``World._point_tuples`` builds from
    the rows (a stand-in world holding only the rows and the tip centre)."""
    holder = SimpleNamespace(_contact_rows=rows, _n_points=count)
    points = World._point_tuples(holder)  # type: ignore[arg-type]
    link = (None, None, None, None, tuple(centre.tolist()))
    stand_in = SimpleNamespace(_contact_points=lambda: points, _link_state=lambda: link)
    wrench = World._contact_wrench_of_tuples(stand_in)  # type: ignore[arg-type]
    return np.array([wrench.force, wrench.torque, wrench.friction])


@pytest.mark.parametrize("count", [0, 1, 2, 5])
def test_the_compiled_wrench_is_the_python_sums_bit_for_bit(count: int) -> None:
    rng = np.random.default_rng(count)
    for _ in range(200):
        rows = rng.normal(size=(8, bullet_capi.CONTACT_COLUMNS)) * rng.choice(
            [1e-4, 1.0, 30.0], size=(8, bullet_capi.CONTACT_COLUMNS)
        )
        rows[:, :3] = 0.0  # the int columns (flags, bodies, links) as the C API leaves them
        centre = rng.normal(size=3) * 0.5
        out = np.full((3, 3), np.nan)
        wrench_from_rows(rows, count, centre, out)
        expected = _python_wrench(rows, count, centre)
        assert out.tobytes() == expected.tobytes()  # equal bit for bit (signed zeros too)


def test_a_worlds_wrench_is_the_same_with_its_link_state_read_or_not() -> None:
    """A pressing world, tick by tick: the compiled wrench with the tip centre read through
    the C API, then with the link state already read by ``tip_position()``, and the Python
    sums over ``getContactPoints``'s tuples, all equal."""
    from test_world import _press_torque, _under_tip  # tests/sim is on the path

    from ortho_gym.robot.spec import make_robot_spec
    from ortho_gym.surfaces import Pose, Sphere

    surface = _under_tip(Sphere(Pose(), radius=0.25), 0.0, 0.0)
    touching = 0
    with World(make_robot_spec("iiwa7"), surface) as world:
        assert world.capi == (True, "")
        hold = world.tip_position().copy()
        for _ in range(150):
            world.step(_press_torque(world, surface, 8.0, hold))
            through_capi = world.contact_wrench().as_array()
            world.tip_position()  # the link state of this tick, cached
            with_link = world.contact_wrench().as_array()
            python = world._contact_wrench_of_tuples().as_array()
            assert through_capi.tobytes() == with_link.tobytes() == python.tobytes()
            touching += bool(world.contact_force() > 0.0)
    assert touching > 100, touching

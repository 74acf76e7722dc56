"""Pinocchio's C++ functions called from compiled code give the bindings' values bit for bit."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from ortho_gym.robot import ROBOT_NAMES, RobotModel, make_robot_spec
from ortho_gym.robot import pinocchio_capi as capi


def _models(name: str) -> list[RobotModel]:
    """The robot, and a derived one (its Model made by pin.Model(model): another holder)."""
    robot = RobotModel(make_robot_spec(name))
    return [robot, robot.perturbed(payload_mass=0.7, inertia_scale=1.3)]


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_the_tick_terms_are_the_bindings_bit_for_bit(name: str) -> None:
    rng = np.random.default_rng(7)
    for robot in _models(name):
        handles = robot._compiled_handles()
        assert handles is not None
        n = robot.n
        words, scratch = capi.workspace(n)
        out = [np.empty(3), np.empty((3, n)), np.empty((3, n))]
        out += [np.empty((n, n)), np.empty((n, n)), np.empty(n)]
        for _ in range(300):
            q = rng.uniform(robot.lower, robot.upper)
            dq = rng.normal(scale=2.0, size=n)
            expected = robot.tick_terms(q, dq)
            capi.tick_terms(*handles, q, dq, words, scratch, *out)
            wanted = (expected.position, expected.jacobian, expected.jacobian_dot,
                      expected.mass_matrix, expected.coriolis_matrix, expected.gravity)  # fmt: skip
            for got, want in zip(out, wanted, strict=True):
                np.testing.assert_array_equal(got, want)
            _, _, *inertia = robot._tick_inertia_terms(q, dq)
            capi.inertia_terms(*handles, q, dq, words, scratch, *out[:4])
            for got, want in zip(out[:4], inertia, strict=True):
                np.testing.assert_array_equal(got, want)


@pytest.mark.parametrize("name", ROBOT_NAMES)
def test_the_torque_regressor_is_the_bindings_bit_for_bit(name: str) -> None:
    rng = np.random.default_rng(8)
    for robot in _models(name):
        n = robot.n
        words, scratch = capi.workspace(n)
        out = np.empty((n, 10 * n))
        for free, (model, data) in ((False, (robot._model, robot._data)),
                                    (True, (robot._free_model, robot._free_data))):  # fmt: skip
            handles = robot._compiled_handles(free=free)
            assert handles is not None
            for _ in range(100):
                q, v, a = rng.uniform(-2.0, 2.0, n), rng.normal(size=n), rng.normal(size=n)
                capi.torque_regressor(handles.model, handles.data, q, v, a, words, scratch, out)
                np.testing.assert_array_equal(
                    out, pin.computeJointTorqueRegressor(model, data, q, v, a)
                )


def test_the_handles_are_found_once_per_model_and_data() -> None:
    robot = RobotModel(make_robot_spec("iiwa7"))
    first = robot._compiled_handles()
    assert first is robot._compiled_handles()
    assert first != robot._compiled_handles(free=True)
    derived = robot.perturbed(payload_mass=0.5)
    assert derived._compiled_handles() not in (None, first)


def test_what_is_not_a_pinocchio_model_and_data_gets_no_handles() -> None:
    robot = RobotModel(make_robot_spec("planar2"))
    handles, reason = capi.handles(object(), robot._data, robot.tip_frame_id)
    assert handles is None and "pin.Model" in reason
    handles, reason = capi.handles(robot._model, robot._data, 10_000)
    assert handles is None and "frame 10000" in reason


def test_the_environment_variable_turns_the_compiled_calls_off(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    robot = RobotModel(make_robot_spec("planar2"))
    monkeypatch.setenv("ORTHO_GYM_PINOCCHIO_CAPI", "0")
    handles, reason = capi.handles(robot._model, robot._data, robot.tip_frame_id)
    assert handles is None and "ORTHO_GYM_PINOCCHIO_CAPI=0" in reason


@pytest.mark.parametrize("how", ["pickle", "deepcopy"])
def test_a_copy_finds_its_own_handles(how: str) -> None:
    """The addresses are of the original's C++ objects: a copy must not carry them."""
    import copy
    import pickle

    robot = RobotModel(make_robot_spec("iiwa7"))
    original = robot._compiled_handles()
    other = pickle.loads(pickle.dumps(robot)) if how == "pickle" else copy.deepcopy(robot)
    assert other._handles_cache == {}
    handles = other._compiled_handles()
    assert handles is not None and handles.data != original.data
    q, dq = np.full(robot.n, 0.3), np.full(robot.n, -0.2)
    words, scratch = capi.workspace(robot.n)
    n = robot.n
    out = [np.empty(3), np.empty((3, n)), np.empty((3, n)), np.empty((n, n))]
    capi.inertia_terms(*handles, q, dq, words, scratch, *out)
    np.testing.assert_array_equal(out[3], other.mass_matrix(q))

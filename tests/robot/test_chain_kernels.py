"""The compiled forward kinematics (ortho_gym.robot.chain_kernels): Pinocchio's x(q) bit for
bit, on every robot."""

from __future__ import annotations

import numpy as np
import pytest

from ortho_gym.robot.chain_kernels import (
    chain_tip_jacobian,
    chain_tip_position,
    chain_tip_position_jacobian,
)
from ortho_gym.robot.model import RobotModel
from ortho_gym.robot.spec import make_robot_spec


@pytest.mark.parametrize("name", ["planar2", "iiwa7", "panda"])
def test_the_chain_gives_pinocchios_tip_position_bit_for_bit(name: str) -> None:
    model = RobotModel(make_robot_spec(name))
    chain = model.kinematic_chain()
    assert chain is not None
    rng = np.random.default_rng(11)
    postures = [model.home, np.zeros(model.n), *rng.uniform(-3.2, 3.2, (3000, model.n))]
    for q in postures:
        assert np.array_equal(chain_tip_position(*chain, q), model.tip_position(q)), q


@pytest.mark.parametrize("name", ["planar2", "iiwa7", "panda"])
def test_the_chain_gives_pinocchios_jacobians_bit_for_bit(name: str) -> None:
    """Both of Pinocchio's LOCAL_WORLD_ALIGNED Jacobians: getFrameJacobian after
    computeJointJacobians (p × ω − x × ω) and computeFrameJacobian ((p − x) × ω), which
    differ in the last bits."""
    model = RobotModel(make_robot_spec(name))
    chain = model.kinematic_chain()
    rng = np.random.default_rng(12)
    differ = 0
    for q in [model.home, *rng.uniform(-3.2, 3.2, (2000, model.n))]:
        x, jacobian = chain_tip_position_jacobian(*chain, q)
        position, expected = model.tip_position_jacobian(q)
        assert np.array_equal(x, position) and np.array_equal(jacobian, expected), q
        direct = chain_tip_jacobian(*chain, q)
        assert np.array_equal(direct, model.tip_jacobian(q)), q
        differ += not np.array_equal(direct, jacobian)
    if name != "planar2":  # the two forms are told apart (the test can fail)
        assert differ > 0


def test_the_chain_holds_the_models_placements_and_axes() -> None:
    model = RobotModel(make_robot_spec("planar2"))
    chain = model.kinematic_chain()
    assert chain.rotations.shape == (2, 3, 3) and chain.translations.shape == (2, 3)
    assert chain.axes.tolist() == [1, 1]  # planar2 turns about y
    assert chain.tip.shape == (3,)

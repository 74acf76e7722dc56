"""The compiled forward kinematics (ortho_gym.robot.chain_kernels): Pinocchio's x(q) bit for
bit, on every robot."""

from __future__ import annotations

import numpy as np
import pytest

from ortho_gym.robot.chain_kernels import chain_tip_position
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


def test_the_chain_holds_the_models_placements_and_axes() -> None:
    model = RobotModel(make_robot_spec("planar2"))
    chain = model.kinematic_chain()
    assert chain.rotations.shape == (2, 3, 3) and chain.translations.shape == (2, 3)
    assert chain.axes.tolist() == [1, 1]  # planar2 turns about y
    assert chain.tip.shape == (3,)

"""OrthogonalTerms: the per-tick fast path and the full decomposition agree with decompose."""

from __future__ import annotations

import numpy as np

from ortho_gym.baselines import ControlState
from ortho_gym.baselines.orthogonal import OrthogonalTerms
from ortho_gym.constraint import Decomposition, Gains, TickDecomposition, decompose
from ortho_gym.reference.task import ReferencePoint
from ortho_gym.robot.model import RobotModel, TipKinematics
from ortho_gym.robot.spec import make_robot_spec
from ortho_gym.surfaces.base import Pose
from ortho_gym.surfaces.primitives import Sphere

DT = 1e-3


def _setup() -> tuple[RobotModel, Sphere, list[ControlState], list[ReferencePoint]]:
    model = RobotModel(make_robot_spec("iiwa7"))
    tip = model.tip_position(model.home)
    surface = Sphere(Pose(tuple(tip - np.array([0.0, 0.0, 0.3]))), radius=0.3)
    rng = np.random.default_rng(8)
    states, points = [], []
    for k in (0, 1, 2, 2, 5):  # a repeated tick and a gap of three
        q = model.home + 0.01 * rng.standard_normal(model.n)
        states.append(ControlState(k, k * DT, q, rng.standard_normal(model.n), 5.0 + k, 0.0))
        points.append(
            ReferencePoint(
                time=k * DT,
                q=q + 0.001,
                dq=np.zeros(model.n),
                ddq=np.zeros(model.n),
                force=5.0,
                impulse=0.0,
                position=tip,
                normal=np.array([0.0, 0.0, 1.0]),
                pen=1.0,
                normal_gain=0.5,
                joint_force=2.5,
                joint_impulse=0.0025 * k,
            )
        )
    return model, surface, states, points


def test_tick_and_evaluate_equal_decompose_with_the_trapezoidal_impulse() -> None:
    model, surface, states, points = _setup()
    gains = Gains(alpha=20.0, beta=0.01)
    fast = OrthogonalTerms(model, surface, DT, gains)
    full = OrthogonalTerms(model, surface, DT, gains)
    impulse, last_tick, last_force = 0.0, -1, 0.0
    for state, point in zip(states, points, strict=True):
        dec, terms = fast.tick(state, point)
        whole, kin = full.evaluate(state, point)
        assert isinstance(dec, TickDecomposition) and isinstance(whole, Decomposition)
        assert isinstance(kin, TipKinematics)
        grad, hess = surface.grad(terms.position), surface.hess(terms.position)
        joint_force = float(np.linalg.norm(terms.jacobian.T @ grad)) * state.force
        if state.tick <= 0 or last_tick < 0:
            impulse = 0.0
        elif state.tick != last_tick:
            impulse += 0.5 * (last_force + joint_force) * DT * (state.tick - last_tick)
        last_tick, last_force = state.tick, joint_force
        expected = decompose(
            grad=grad,
            hess=hess,
            jacobian=terms.jacobian,
            jacobian_dot=terms.jacobian_dot,
            q=state.q,
            dq=state.dq,
            impulse=impulse,
            force=joint_force,
            q_d=point.q,
            dq_d=point.dq,
            ddq_d=point.ddq,
            impulse_d=point.joint_impulse,
            force_d=point.joint_force,
            gains=gains,
        )
        assert fast.joint_impulse == impulse
        for field in Decomposition.__dataclass_fields__:
            np.testing.assert_array_equal(getattr(whole, field), getattr(expected, field))
            np.testing.assert_array_equal(getattr(dec.full(), field), getattr(expected, field))

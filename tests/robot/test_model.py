"""RobotModel: identities of the rigid-body model and agreement with PyBullet's own dynamics."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pinocchio as pin
import pybullet
import pytest
from pybullet_utils.bullet_client import BulletClient

from ortho_gym.robot import (
    ROBOT_NAMES,
    TOOL_LINK,
    RigidBodyTerms,
    RobotModel,
    TipKinematics,
    make_robot_spec,
)

N_SAMPLES = 20
TOL = 1e-9


@pytest.fixture(scope="module", params=ROBOT_NAMES)
def model(request: pytest.FixtureRequest) -> RobotModel:
    return RobotModel(make_robot_spec(request.param))


def _samples(model: RobotModel, seed: int, count: int = 4) -> Iterator[tuple[np.ndarray, ...]]:
    """Random (q, v1, v2, ...) within the joint limits and |v| ≤ 2 rad/s."""
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(model.lower, -np.pi), np.minimum(model.upper, np.pi)
    for _ in range(N_SAMPLES):
        q = rng.uniform(lo, hi)
        yield (q, *(rng.uniform(-2.0, 2.0, model.n) for _ in range(count - 1)))


class _Bullet:
    """The generated URDF loaded in a PyBullet DIRECT client (lists in, lists out)."""

    def __init__(self, model: RobotModel) -> None:
        self.client = BulletClient(connection_mode=pybullet.DIRECT)
        self.client.setGravity(0.0, 0.0, -9.81)
        self.body = self.client.loadURDF(
            str(model.spec.build_urdf()),
            [0.0, 0.0, 0.0],
            useFixedBase=True,
            flags=pybullet.URDF_USE_INERTIA_FROM_FILE,
        )
        infos = [
            self.client.getJointInfo(self.body, j)
            for j in range(self.client.getNumJoints(self.body))
        ]
        self.joints = [i[0] for i in infos if i[2] != pybullet.JOINT_FIXED]
        self.joint_names = tuple(infos[j][1].decode() for j in self.joints)
        self.damping = [infos[j][6] for j in self.joints]
        self.tip = next(i[0] for i in infos if i[12].decode() == TOOL_LINK)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        return np.array(self.client.calculateMassMatrix(self.body, q.tolist()))

    def inverse_dynamics(self, q: np.ndarray, dq: np.ndarray, ddq: np.ndarray) -> np.ndarray:
        return np.array(
            self.client.calculateInverseDynamics(self.body, q.tolist(), dq.tolist(), ddq.tolist())
        )

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        zeros = [0.0] * len(q)
        linear, _ = self.client.calculateJacobian(
            self.body, self.tip, [0.0, 0.0, 0.0], q.tolist(), zeros, zeros
        )
        return np.array(linear)

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        for j, angle in zip(self.joints, q.tolist(), strict=True):
            self.client.resetJointState(self.body, j, angle)
        state = self.client.getLinkState(self.body, self.tip, computeForwardKinematics=True)
        return np.array(state[4])


@pytest.fixture(scope="module")
def bullet(model: RobotModel) -> Iterator[_Bullet]:
    sim = _Bullet(model)
    yield sim
    sim.client.disconnect()


# ------------------------------------------------------------------ against PyBullet


def test_joint_order_and_damping_match_pybullet(model: RobotModel, bullet: _Bullet) -> None:
    assert bullet.joint_names == model.joint_names
    np.testing.assert_allclose(bullet.damping, model.damping)


def test_mass_matrix_matches_pybullet(model: RobotModel, bullet: _Bullet) -> None:
    for q, _ in _samples(model, 1, 2):
        h = model.mass_matrix(q)
        np.testing.assert_allclose(h, bullet.mass_matrix(q), rtol=0, atol=TOL)
        np.testing.assert_array_equal(h, h.T)


def test_inverse_dynamics_matches_pybullet(model: RobotModel, bullet: _Bullet) -> None:
    for q, dq, ddq in _samples(model, 2, 3):
        # PyBullet applies no damping in calculateInverseDynamics: compare H q̈ + C q̇ + g.
        expected = bullet.inverse_dynamics(q, dq, ddq)
        terms = model.dynamics(q, dq)
        rigid = terms.mass_matrix @ ddq + terms.coriolis_matrix @ dq + terms.gravity
        np.testing.assert_allclose(rigid, expected, rtol=0, atol=TOL)
        np.testing.assert_allclose(
            model.inverse_dynamics(q, dq, ddq) - model.damping * dq, expected, rtol=0, atol=TOL
        )
        zeros = np.zeros(model.n)
        np.testing.assert_allclose(
            model.gravity(q), bullet.inverse_dynamics(q, zeros, zeros), rtol=0, atol=TOL
        )


def test_tip_jacobian_and_position_match_pybullet(model: RobotModel, bullet: _Bullet) -> None:
    for q, _ in _samples(model, 3, 2):
        np.testing.assert_allclose(model.tip_jacobian(q), bullet.jacobian(q), rtol=0, atol=TOL)
        np.testing.assert_allclose(model.tip_position(q), bullet.tip_position(q), atol=TOL)


def test_one_pybullet_step_matches_forward_dynamics(model: RobotModel, bullet: _Bullet) -> None:
    """With link damping 0 and motors off, PyBullet's step is semi-implicit Euler on
    q̈ = forward_dynamics(q, q̇, τ), B₀ from the URDF included (inside the joint limits)."""
    c, body, dt = bullet.client, bullet.body, 1e-3
    c.setTimeStep(dt)
    for link in range(-1, c.getNumJoints(body)):
        c.changeDynamics(body, link, linearDamping=0.0, angularDamping=0.0)
    c.setJointMotorControlArray(
        body, bullet.joints, pybullet.VELOCITY_CONTROL, forces=[0.0] * model.n
    )
    rng = np.random.default_rng(13)
    for _ in range(5):
        q = rng.uniform(
            0.8 * model.lower + 0.2 * model.upper, 0.2 * model.lower + 0.8 * model.upper
        )
        dq, tau = rng.uniform(-1.0, 1.0, model.n), rng.uniform(-5.0, 5.0, model.n)
        for j, qi, vi in zip(bullet.joints, q.tolist(), dq.tolist(), strict=True):
            c.resetJointState(body, j, qi, vi)
        c.setJointMotorControlArray(
            body, bullet.joints, pybullet.TORQUE_CONTROL, forces=tau.tolist()
        )
        c.stepSimulation()
        dq_next = np.array([s[1] for s in c.getJointStates(body, bullet.joints)])
        np.testing.assert_allclose(
            (dq_next - dq) / dt, model.forward_dynamics(q, dq, tau), rtol=0, atol=1e-8
        )


# ------------------------------------------------------------------ identities


def test_forward_dynamics_inverts_inverse_dynamics(model: RobotModel) -> None:
    for q, dq, ddq in _samples(model, 4, 3):
        tau = model.inverse_dynamics(q, dq, ddq)
        np.testing.assert_allclose(model.forward_dynamics(q, dq, tau), ddq, rtol=0, atol=1e-8)


def test_dynamics_matches_single_terms(model: RobotModel) -> None:
    q, dq = next(_samples(model, 5, 2))
    terms = model.dynamics(q, dq)
    assert isinstance(terms, RigidBodyTerms)
    np.testing.assert_array_equal(terms.mass_matrix, model.mass_matrix(q))
    np.testing.assert_array_equal(terms.coriolis_matrix, model.coriolis_matrix(q, dq))
    np.testing.assert_array_equal(terms.gravity, model.gravity(q))


def test_hdot_minus_2c_is_skew(model: RobotModel) -> None:
    eps = 1e-6
    for q, dq in _samples(model, 6, 2):
        h_dot = (model.mass_matrix(q + eps * dq) - model.mass_matrix(q - eps * dq)) / (2 * eps)
        n_mat = h_dot - 2.0 * model.coriolis_matrix(q, dq)
        np.testing.assert_allclose(n_mat + n_mat.T, 0.0, atol=1e-7)


def test_slotine_li_regressor(model: RobotModel) -> None:
    theta = model.parameters()
    assert theta.shape == (11 * model.n,) == (model.n_parameters,)
    assert len(model.parameter_names()) == theta.size
    for q, dq, dq_r, ddq_r in _samples(model, 7):
        terms = model.dynamics(q, dq)
        expected = (
            terms.mass_matrix @ ddq_r
            + terms.coriolis_matrix @ dq_r
            + terms.gravity
            + model.damping * dq_r
        )
        y = model.regressor(q, dq, dq_r, ddq_r)
        assert y.shape == (model.n, theta.size)
        np.testing.assert_allclose(y @ theta, expected, rtol=0, atol=TOL)
    # with q̇_r = q̇, q̈_r = q̈ the regressor is the inverse dynamics
    np.testing.assert_allclose(
        model.regressor(q, dq, dq, ddq_r) @ theta,
        model.inverse_dynamics(q, dq, ddq_r),
        rtol=0,
        atol=TOL,
    )


def test_momentum_regressors(model: RobotModel) -> None:
    """Y_p Θ = H q̇ and Y_r Θ = −Cᵀq̇ + g + B₀q̇ (the central differences of ∂T/∂q: measured
    relative error 5e-12 on the iiwa), so that ṗ + Y_r Θ is the inverse dynamics."""
    theta = model.parameters().copy()
    theta[: 10 * model.n] *= np.linspace(0.7, 1.4, 10 * model.n)  # not the URDF's Θ
    other = model.with_parameters(theta)
    for q, dq in _samples(other, 8, 2):
        terms = other.dynamics(q, dq)
        np.testing.assert_allclose(
            model.momentum_regressor(q, dq) @ theta, terms.mass_matrix @ dq, rtol=0, atol=TOL
        )
        expected = -terms.coriolis_matrix.T @ dq + terms.gravity + other.damping * dq
        got = model.momentum_rate_regressor(q, dq) @ theta
        np.testing.assert_allclose(got, expected, rtol=0, atol=1e-8 * np.abs(expected).max())


def test_tick_regressors_are_the_public_ones_bit_for_bit(model: RobotModel) -> None:
    """The adaptive controller's fast path fills Y, Y_p, Y_r exactly as regressor(),
    momentum_regressor() and momentum_rate_regressor() return them (also at q̇ = 0, where
    the rate regressor has no central difference)."""
    n = model.n
    for q, dq, dq_r, ddq_r in _samples(model, 11):
        for v in (dq, np.zeros(n)):
            out = np.full((3, n, 11 * n), np.nan)
            model._tick_regressors(q, v, dq_r, ddq_r, out, True)
            np.testing.assert_array_equal(out[0], model.regressor(q, v, dq_r, ddq_r))
            np.testing.assert_array_equal(out[1], model.momentum_regressor(q, v))
            np.testing.assert_array_equal(out[2], model.momentum_rate_regressor(q, v))
            only = np.full((3, n, 11 * n), np.nan)
            model._tick_regressors(q, v, dq_r, ddq_r, only, False)
            np.testing.assert_array_equal(only[0], out[0])
            assert np.isnan(only[1:]).all()  # not computed


def test_tip_kinematics(model: RobotModel) -> None:
    eps = 1e-6
    data = pin.Data(model.pinocchio_model)
    for q, dq in _samples(model, 8, 2):
        kin = model.tip_kinematics(q, dq)
        assert isinstance(kin, TipKinematics)
        np.testing.assert_allclose(kin.position, model.tip_position(q), atol=1e-12)
        np.testing.assert_allclose(kin.jacobian, model.tip_jacobian(q), atol=1e-12)
        np.testing.assert_allclose(kin.velocity, kin.jacobian @ dq, atol=1e-12)
        # J_x is ∂x/∂q, J̇_x the derivative of J_x along q(t) = q + t q̇
        for i in range(model.n):
            step = np.zeros(model.n)
            step[i] = eps
            fd = (model.tip_position(q + step) - model.tip_position(q - step)) / (2 * eps)
            np.testing.assert_allclose(kin.jacobian[:, i], fd, atol=1e-8)
        fd_dot = (model.tip_jacobian(q + eps * dq) - model.tip_jacobian(q - eps * dq)) / (2 * eps)
        np.testing.assert_allclose(kin.jacobian_dot, fd_dot, atol=1e-7)
        np.testing.assert_allclose(kin.bias_acceleration, kin.jacobian_dot @ dq, atol=1e-12)
        # J̇_x q̇ is the classical (not spatial) tip acceleration at q̈ = 0
        pin.forwardKinematics(model.pinocchio_model, data, q, dq, np.zeros(model.n))
        classical = pin.getFrameClassicalAcceleration(
            model.pinocchio_model, data, model.tip_frame_id, pin.LOCAL_WORLD_ALIGNED
        ).linear
        np.testing.assert_allclose(kin.bias_acceleration, classical, atol=1e-10)


def test_returned_arrays_are_copies(model: RobotModel) -> None:
    q = model.home
    h = model.mass_matrix(q)
    h[0, 0] = 1e6
    assert model.mass_matrix(q)[0, 0] != 1e6
    kin = model.tip_kinematics(q, np.ones(model.n))
    model.tip_kinematics(q + 0.3, -np.ones(model.n))
    np.testing.assert_allclose(kin.position, model.tip_position(q))


# ------------------------------------------------------------------ parameters


def test_with_parameters_reproduces_the_model(model: RobotModel) -> None:
    theta = model.parameters()
    same = model.with_parameters(theta)
    np.testing.assert_allclose(same.parameters(), theta, atol=1e-15)
    for q, dq, ddq in _samples(model, 9, 3):
        np.testing.assert_allclose(same.mass_matrix(q), model.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(
            same.inverse_dynamics(q, dq, ddq), model.inverse_dynamics(q, dq, ddq), atol=1e-12
        )


def test_with_parameters_changes_dynamics_linearly(model: RobotModel) -> None:
    theta = model.parameters()
    rng = np.random.default_rng(10)
    other = theta * rng.uniform(0.5, 1.5, theta.size)
    est = model.with_parameters(other)
    np.testing.assert_allclose(est.parameters(), other, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(est.damping, other[10 * model.n :])
    for q, dq, dq_r, ddq_r in _samples(model, 11):
        terms = est.dynamics(q, dq)
        expected = (
            terms.mass_matrix @ ddq_r
            + terms.coriolis_matrix @ dq_r
            + terms.gravity
            + est.damping * dq_r
        )
        np.testing.assert_allclose(model.regressor(q, dq, dq_r, ddq_r) @ other, expected, atol=TOL)
    np.testing.assert_allclose(model.parameters(), theta)  # the original is untouched


def test_with_parameters_rejects_bad_theta(model: RobotModel) -> None:
    theta = model.parameters()
    with pytest.raises(ValueError, match=rf"\({theta.size},\)"):
        model.with_parameters(theta[:-1])
    bad = theta.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match=r"link1\.mcz"):
        model.with_parameters(bad)
    bad = theta.copy()
    bad[0] = 0.0
    with pytest.raises(ValueError, match="body 1"):
        model.with_parameters(bad)


def test_perturbed_payload_adds_exactly_its_weight(model: RobotModel) -> None:
    payload = 1.7
    plant = model.perturbed(payload_mass=payload)
    delta = plant.parameters() - model.parameters()
    masses = slice(0, 10 * model.n, 10)
    assert delta[masses].sum() == pytest.approx(payload, abs=1e-12)
    zeros = np.zeros(model.n)
    for (q,) in _samples(model, 12, 1):
        y = model.regressor(q, zeros, zeros, zeros)
        extra = payload * 9.81 * model.tip_jacobian(q)[2]
        np.testing.assert_allclose(y @ delta, extra, atol=1e-12)
        np.testing.assert_allclose(plant.gravity(q) - model.gravity(q), extra, atol=1e-12)


def test_perturbed_inertia_scale(model: RobotModel) -> None:
    plant = model.perturbed(inertia_scale=1.3)
    theta = model.parameters()
    n = model.n
    np.testing.assert_allclose(plant.parameters()[: 10 * n], 1.3 * theta[: 10 * n], atol=1e-14)
    np.testing.assert_allclose(plant.parameters()[10 * n :], theta[10 * n :])
    q = model.home
    np.testing.assert_allclose(plant.mass_matrix(q), 1.3 * model.mass_matrix(q), atol=1e-12)


def test_perturbed_rejects_bad_values(model: RobotModel) -> None:
    with pytest.raises(ValueError, match="payload_mass"):
        model.perturbed(payload_mass=-1.0)
    with pytest.raises(ValueError, match="inertia_scale"):
        model.perturbed(inertia_scale=0.0)


# ------------------------------------------------------------------ description


def test_description(model: RobotModel) -> None:
    n = model.n
    assert n == len(model.joint_names) == len(model.spec.joint_names())
    for vec in (model.lower, model.upper, model.velocity_limit, model.effort_limit, model.damping):
        assert vec.shape == (n,) and vec.dtype == np.float64
    assert np.all(model.lower < model.upper)
    assert np.all(model.lower <= model.home) and np.all(model.home <= model.upper)
    assert model.tool_radius == model.spec.tool_radius
    names = model.parameter_names()
    assert names[0] == "link1.m" and names[-1] == f"joint{n}.damping"
    assert f"link{n}.Izz" in names


def test_home_places_the_tip_in_front(model: RobotModel) -> None:
    x = model.tip_position(model.home)
    assert x[0] > 0.4 and abs(x[1]) < 1e-9 and 0.25 < x[2] < 0.45
    if model.spec.name != "planar2":
        data = pin.Data(model.pinocchio_model)
        pin.framesForwardKinematics(model.pinocchio_model, data, model.home)
        tool_axis = data.oMf[model.tip_frame_id].rotation[:, 2]
        assert tool_axis[2] < -0.99  # pointing down


def test_wrong_lengths_raise(model: RobotModel) -> None:
    with pytest.raises(ValueError, match=rf"needs shape \({model.n},\)"):
        model.mass_matrix(np.zeros(model.n + 1))
    with pytest.raises(ValueError, match="dq_r"):
        model.regressor(model.home, model.home, np.zeros(1), model.home)


def test_tick_terms_equal_the_separate_kinematics_and_dynamics_calls(model: RobotModel) -> None:
    """One pass gives what tip_kinematics and dynamics give (measured: bit-identical)."""
    other = RobotModel(model.spec)  # its own workspace: no stale value can be shared
    for q, dq, q_other, dq_other in _samples(model, seed=11):
        other.tick_terms(q_other, dq_other)  # a previous tick at another state
        terms = other.tick_terms(q, dq)
        kin = model.tip_kinematics(q, dq)
        dyn = model.dynamics(q, dq)
        expected = {
            "position": kin.position,
            "velocity": kin.velocity,
            "jacobian": kin.jacobian,
            "jacobian_dot": kin.jacobian_dot,
            "bias_acceleration": kin.bias_acceleration,
            "mass_matrix": dyn.mass_matrix,
            "coriolis_matrix": dyn.coriolis_matrix,
            "gravity": dyn.gravity,
        }
        for field, value in expected.items():
            np.testing.assert_allclose(getattr(terms, field), value, rtol=0, atol=1e-12)
        assert terms.kinematics.jacobian is terms.jacobian  # the views share, never copy
        assert terms.dynamics.coriolis_matrix is terms.coriolis_matrix
        # the record owns its arrays: the next tick (same workspace) leaves it unchanged
        kept = {field: np.array(getattr(terms, field)) for field in expected}
        other.tick_terms(q_other, dq_other)
        for field, value in kept.items():
            np.testing.assert_array_equal(getattr(terms, field), value, err_msg=field)


def test_the_lean_tick_terms_are_the_tick_terms_bit_for_bit(model: RobotModel) -> None:
    """The compiled hybrid law's call (_tick_terms_now) gives tick_terms' x, J_x, J̇_x, H, C, g
    exactly, also after a pass at another state."""
    other = RobotModel(model.spec)
    fields = ("position", "jacobian", "jacobian_dot", "mass_matrix", "coriolis_matrix", "gravity")
    for q, dq, q_other, dq_other in _samples(model, seed=13):
        other._tick_terms_now(q_other, dq_other)
        lean = other._tick_terms_now(np.asarray(q, float), np.asarray(dq, float))
        terms = model.tick_terms(q, dq)
        for got, field in zip(lean, fields, strict=True):
            np.testing.assert_array_equal(got, getattr(terms, field), err_msg=field)


def test_tick_inertia_terms_are_the_tick_terms_bit_for_bit(model: RobotModel) -> None:
    """The adaptive controller's lighter pass gives x, J_x, J̇_x and H exactly as
    tick_terms does, in fresh arrays (also after a pass at another state)."""
    other = RobotModel(model.spec)
    for q, dq, q_other, dq_other in _samples(model, seed=12):
        other.tick_terms(q_other, dq_other)
        q_out, dq_out, x, jac, jac_dot, mass = other._tick_inertia_terms(q, dq)
        terms = model.tick_terms(q, dq)
        np.testing.assert_array_equal(q_out, q)
        np.testing.assert_array_equal(dq_out, dq)
        for got, field in ((x, "position"), (jac, "jacobian"), (jac_dot, "jacobian_dot")):
            np.testing.assert_array_equal(got, getattr(terms, field), err_msg=field)
        np.testing.assert_array_equal(mass, terms.mass_matrix)
        kept = [np.array(a) for a in (x, jac, jac_dot, mass)]
        other._tick_inertia_terms(q_other, dq_other)
        for value, array in zip(kept, (x, jac, jac_dot, mass), strict=True):
            np.testing.assert_array_equal(array, value)


def test_tick_terms_reject_a_wrong_length(model: RobotModel) -> None:
    with pytest.raises(ValueError, match="dq has shape"):
        model.tick_terms(model.home, np.zeros(model.n + 1))


def test_tip_position_jacobian_equals_tip_kinematics_bit_for_bit(model: RobotModel) -> None:
    """x and J_x without J̇_x (the ILC's per-tick call): exactly tip_kinematics' values."""
    for q, dq, q_other in _samples(model, seed=12, count=3):
        kin = model.tip_kinematics(q, dq)
        position, jacobian = model.tip_position_jacobian(q)
        assert jacobian.shape == (3, model.n)
        np.testing.assert_array_equal(position, kin.position)
        np.testing.assert_array_equal(jacobian, kin.jacobian)
        # fresh arrays: the next call (same workspace) leaves them unchanged
        model.tip_position_jacobian(q_other)
        np.testing.assert_array_equal(position, kin.position)
        np.testing.assert_array_equal(jacobian, kin.jacobian)
    with pytest.raises(ValueError, match=rf"needs shape \({model.n},\)"):
        model.tip_position_jacobian(np.zeros(model.n + 1))

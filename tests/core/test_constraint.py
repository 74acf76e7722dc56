"""The orthogonalization core: projector identities and the analytic derivatives."""

from __future__ import annotations

import numpy as np
import pytest

from ortho_gym.constraint import (
    Gains,
    decompose,
    normal_row,
    normal_row_dot,
    tangent_projector,
    tangent_projector_dot,
)
from ortho_gym.robot.model import RobotModel
from ortho_gym.robot.spec import make_robot_spec
from ortho_gym.surfaces.base import Pose
from ortho_gym.surfaces.primitives import Cylinder, Sphere


@pytest.fixture(scope="module", params=["planar2", "iiwa7", "panda"])
def model(request: pytest.FixtureRequest) -> RobotModel:
    return RobotModel(make_robot_spec(request.param))


def _surface_through_tip(model: RobotModel):
    """A sphere whose tip-centre surface passes through the home tip position."""
    tip = model.tip_position(model.home)
    centre = tip - np.array([0.0, 0.0, 0.3])
    return Sphere(Pose(tuple(centre)), radius=0.3 - model.tool_radius).offset(model.tool_radius)


def test_projector_identities_at_random_rows() -> None:
    rng = np.random.default_rng(0)
    for n in (2, 3, 7):
        for _ in range(20):
            jac = rng.normal(size=(3, n))
            grad = rng.normal(size=3)
            grad /= np.linalg.norm(grad)
            normal, norm = normal_row(grad, jac)
            q_mat = tangent_projector(normal)
            assert np.linalg.norm(normal) == pytest.approx(1.0, abs=1e-15)
            assert norm == pytest.approx(np.linalg.norm(jac.T @ grad))
            np.testing.assert_allclose(normal @ q_mat, 0.0, atol=1e-15)
            np.testing.assert_allclose(q_mat @ q_mat, q_mat, atol=1e-15)
            np.testing.assert_allclose(q_mat, q_mat.T, atol=0)
            assert np.trace(q_mat) == pytest.approx(n - 1)


def test_undefined_normal_is_a_clear_error() -> None:
    with pytest.raises(ValueError, match="joint-space normal undefined"):
        normal_row(np.array([0.0, 1.0, 0.0]), np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]]))


def test_gains_validation() -> None:
    with pytest.raises(ValueError, match="alpha"):
        Gains(alpha=0.0)
    with pytest.raises(ValueError, match="beta"):
        Gains(beta=-1.0)
    for bad in (np.nan, np.inf):
        with pytest.raises(ValueError, match="alpha"):
            Gains(alpha=bad)
        with pytest.raises(ValueError, match="beta"):
            Gains(beta=bad)
    assert Gains(alpha=1e-6, beta=0.0).beta == 0.0  # β = 0: the paper's remark, allowed


def _trajectory(model: RobotModel, t: float):
    """A smooth joint trajectory (q, q̇, q̈) around home, with known derivatives."""
    n = model.n
    k = np.arange(1, n + 1)
    amp, w, ph = 0.05 / k, 1.0 + 0.3 * k, 0.2 * k
    q = model.home + amp * np.sin(w * t + ph)
    dq = amp * w * np.cos(w * t + ph)
    ddq = -amp * w * w * np.sin(w * t + ph)
    return q, dq, ddq


def _reference(model: RobotModel, t: float):
    n = model.n
    k = np.arange(1, n + 1)
    q_d = model.home + 0.04 / k * np.sin(0.8 * t + k)
    dq_d = 0.04 / k * 0.8 * np.cos(0.8 * t + k)
    ddq_d = -0.04 / k * 0.64 * np.sin(0.8 * t + k)
    impulse_d = 10.0 * t - 0.5 * np.sin(2 * t)
    force_d = 10.0 - np.cos(2 * t)
    return q_d, dq_d, ddq_d, impulse_d, force_d


def _decompose(model: RobotModel, surface, t: float, gains: Gains):
    q, dq, _ = _trajectory(model, t)
    q_d, dq_d, ddq_d, impulse_d, force_d = _reference(model, t)
    impulse = 10.2 * t + 0.1 * np.sin(3 * t)  # measured F(t); f = dF/dt
    force = 10.2 + 0.3 * np.cos(3 * t)
    kin = model.tip_kinematics(q, dq)
    return decompose(
        grad=surface.grad(kin.position),
        hess=surface.hess(kin.position),
        jacobian=kin.jacobian,
        jacobian_dot=kin.jacobian_dot,
        q=q,
        dq=dq,
        impulse=impulse,
        force=force,
        q_d=q_d,
        dq_d=dq_d,
        ddq_d=ddq_d,
        impulse_d=impulse_d,
        force_d=force_d,
        gains=gains,
    )


@pytest.mark.parametrize("t", [0.1, 0.7, 1.9])
def test_analytic_derivatives_equal_finite_differences(model: RobotModel, t: float) -> None:
    surface = _surface_through_tip(model)
    gains = Gains(alpha=15.0, beta=0.05)
    h = 1e-6
    now = _decompose(model, surface, t, gains)
    plus = _decompose(model, surface, t + h, gains)
    minus = _decompose(model, surface, t - h, gains)
    fd_normal = (plus.normal - minus.normal) / (2 * h)
    fd_projector = (plus.projector - minus.projector) / (2 * h)
    fd_nominal = (plus.nominal_velocity - minus.nominal_velocity) / (2 * h)
    scale = max(1.0, float(np.abs(fd_nominal).max()))
    np.testing.assert_allclose(now.normal_dot, fd_normal, atol=1e-7)
    np.testing.assert_allclose(now.projector_dot, fd_projector, atol=1e-7)
    np.testing.assert_allclose(now.nominal_acceleration, fd_nominal, atol=1e-7 * scale)


def test_residual_split_and_orthogonality(model: RobotModel) -> None:
    surface = _surface_through_tip(model)
    dec = _decompose(model, surface, 0.4, Gains(alpha=10.0, beta=0.1))
    # s₀ ⟂ s₁ and s = s₀ + s₁ + J_φᵀ(J_φ q̇) in general (the last term vanishes on the surface).
    assert abs(dec.residual_tangent @ dec.residual_normal) < 1e-12
    _, dq, _ = _trajectory(model, 0.4)
    np.testing.assert_allclose(
        dec.residual,
        dec.residual_tangent + dec.residual_normal + dec.normal * (dec.normal @ dq),
        atol=1e-12,
    )
    np.testing.assert_allclose(dec.normal @ dec.projector, 0.0, atol=1e-14)


def test_normal_row_dot_on_a_cylinder() -> None:
    """J̇_φ against finite differences with a surface whose Hessian is not isotropic."""
    model = RobotModel(make_robot_spec("iiwa7"))
    tip = model.tip_position(model.home)
    cyl = Cylinder(Pose(tuple(tip - np.array([0.0, 0.0, 0.1])), (0.7071068, 0, 0, 0.7071068)),
                   radius=0.1, length=1.0)  # fmt: skip
    h = 1e-6

    def row(t: float):
        q, dq, _ = _trajectory(model, t)
        kin = model.tip_kinematics(q, dq)
        normal, norm = normal_row(cyl.grad(kin.position), kin.jacobian)
        return normal, norm, kin

    normal, norm, kin = row(0.3)
    analytic = normal_row_dot(
        cyl.grad(kin.position), cyl.hess(kin.position), kin.jacobian, kin.jacobian_dot,
        kin.velocity, normal, norm,
    )  # fmt: skip
    fd = (row(0.3 + h)[0] - row(0.3 - h)[0]) / (2 * h)
    np.testing.assert_allclose(analytic, fd, atol=1e-7)
    np.testing.assert_allclose(
        tangent_projector_dot(normal, analytic),
        (tangent_projector(row(0.3 + h)[0]) - tangent_projector(row(0.3 - h)[0])) / (2 * h),
        atol=1e-7,
    )


def test_analytic_nominal_acceleration_along_a_simulated_trajectory() -> None:
    """q̈_r against the finite difference of q̇_r over ticks of a PyBullet run (PolishSphere)."""
    import gymnasium as gym

    import ortho_gym  # noqa: F401

    env = gym.make("OrthoGym/PolishSphere-v2", duration=0.6, initial_joint_noise=0.01)
    base = env.unwrapped
    records = []
    compute = base.controller.compute

    def recording(state, reference):
        tau = compute(state, reference)
        terms = base.controller._terms
        records.append((state, reference, terms.joint_impulse, terms._last_force))
        return tau

    base.controller.compute = recording
    try:
        env.reset(seed=0)
        for _ in range(10):
            env.step(np.zeros(7))
    finally:
        env.close()
    gains = base.controller.config.gains
    model, surface, dt = base.model, base._tip_surface, base.reference.time_step

    def nominal(k: int):
        state, ref, impulse, force = records[k]
        kin = model.tip_kinematics(state.q, state.dq)
        return decompose(
            grad=surface.grad(kin.position), hess=surface.hess(kin.position),
            jacobian=kin.jacobian, jacobian_dot=kin.jacobian_dot, q=state.q, dq=state.dq,
            impulse=impulse, force=force, q_d=ref.q, dq_d=ref.dq, ddq_d=ref.ddq,
            impulse_d=ref.joint_impulse, force_d=ref.joint_force, gains=gains,
        )  # fmt: skip

    worst = 0.0
    for k in range(50, len(records) - 1, 7):
        fd = (nominal(k + 1).nominal_velocity - nominal(k - 1).nominal_velocity) / (2 * dt)
        analytic = nominal(k).nominal_acceleration
        worst = max(worst, float(np.max(np.abs(fd - analytic)) / np.max(np.abs(analytic))))
    # The samples are 1 ms apart and the compliant contact rings at about 50 Hz, so the
    # central difference itself is off by about (ωΔt)²/6 ≈ 1.6% (measured: 1.1e-2).
    print(f"worst relative mismatch of q̈_r: {worst:.2e}")
    assert worst < 2e-2, f"relative mismatch {worst:.2e}"

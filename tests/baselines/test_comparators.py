"""The classic comparators: computed torque, Raibert–Craig hybrid control, Cartesian impedance."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym  # noqa: F401  (registers the environments)
from ortho_gym.baselines import ControllerContext, ControlState, make_controller
from ortho_gym.baselines.computed_torque import ComputedTorqueConfig, ComputedTorqueController
from ortho_gym.baselines.impedance import ImpedanceConfig, ImpedanceController
from ortho_gym.baselines.raibert_craig import (
    RaibertCraigConfig,
    RaibertCraigController,
    task_space_terms,
)
from ortho_gym.constraint import normal_row
from ortho_gym.robot.model import RobotModel
from ortho_gym.robot.spec import make_robot_spec

COMPARATORS = ("computed_torque", "raibert_craig", "impedance")


def _run(env_id: str, controller: str, params: dict | None = None) -> dict:
    env = gym.make(env_id, controller=controller, controller_params=params, duration=2.0)
    try:
        env.reset(seed=0)
        zero = np.zeros(env.action_space.shape)
        while True:
            _, _, terminated, truncated, info = env.step(zero)
            if terminated or truncated:
                return info["metrics"]
    finally:
        env.close()


# On the planar cylinder the path sweeps 86° of arc: a frame fixed at its start ends up pushing
# the tool almost tangentially, so there Raibert–Craig runs with the rotating frame (the fixed
# frame's failure is a separate test below).
# The last two numbers are the measured RMS force error (N) and RMS tangential error (mm) of
# the episode (seed 0); the test allows 3× each.
CASES = [
    ("OrthoGym/PlanarCircle-v2", "computed_torque", None, 0.0314, 0.0397),
    ("OrthoGym/PlanarCircle-v2", "raibert_craig", {"rotate_frame": True}, 0.0119, 0.119),
    ("OrthoGym/PlanarCircle-v2", "impedance", None, 0.382, 0.0790),
    ("OrthoGym/PolishSphere-v2", "computed_torque", None, 0.102, 0.172),
    ("OrthoGym/PolishSphere-v2", "raibert_craig", None, 1.16, 10.3),
    ("OrthoGym/PolishSphere-v2", "raibert_craig", {"rotate_frame": True}, 0.0945, 0.648),
    ("OrthoGym/PolishSphere-v2", "impedance", None, 0.446, 0.266),
]


@pytest.mark.parametrize(("env_id", "controller", "params", "force_N", "tangential_mm"), CASES)
def test_keeps_contact_at_zero_action(
    env_id: str, controller: str, params: dict | None, force_N: float, tangential_mm: float
) -> None:
    metrics = _run(env_id, controller, params)
    assert metrics["failure"] is None
    assert metrics["contact_ratio"] == pytest.approx(1.0)
    assert metrics["rms_force_error_N"] < 3 * force_N
    assert metrics["rms_tangential_error_mm"] < 3 * tangential_mm


def test_fixed_frame_degrades_on_curved_surfaces() -> None:
    """The point of the comparison: the frame fixed at x_d(0) loses the path on a curve."""
    rotating = _run("OrthoGym/PolishSphere-v2", "raibert_craig", {"rotate_frame": True})
    fixed = _run("OrthoGym/PolishSphere-v2", "raibert_craig", None)
    # Measured 10.3 mm against 0.648 mm (16×).
    assert fixed["rms_tangential_error_mm"] > 5.0 * rotating["rms_tangential_error_mm"]
    planar = _run("OrthoGym/PlanarCircle-v2", "raibert_craig", None)
    assert planar["failure"] is not None or planar["rms_tangential_error_mm"] > 5.0


# ----------------------------------------------------------------------------- unit level


@pytest.fixture(scope="module")
def sphere_env():
    env = gym.make("OrthoGym/PolishSphere-v2", duration=2.0)
    yield env.unwrapped
    env.close()


def _context(env) -> ControllerContext:
    return ControllerContext(
        model=env.model,
        surface=env.task.surface,
        time_step=env.task.time_step,
        n_ticks=env.reference.n_ticks,
    )


def _at_rest_on_reference(env, tick: int, force: float | None = None):
    """The reference point of ``tick`` made static, and the state sitting on it."""
    ref = dataclasses.replace(
        env.reference.point(tick),
        dq=np.zeros(env.model.n),
        ddq=np.zeros(env.model.n),
    )
    state = ControlState(
        tick=tick,
        time=ref.time,
        q=ref.q.copy(),
        dq=np.zeros(env.model.n),
        force=ref.force if force is None else force,
        impulse=ref.impulse,
    )
    return ref, state


def test_at_the_reference_at_rest_every_comparator_outputs_gravity_and_force_feedforward(
    sphere_env,
) -> None:
    """With q = q_d, q̇ = q̇_d = 0, q̈_d = 0 and f = f_d: u = g − J_φᵀ f_φ,d = g − Jᵀ n_d f_d."""
    env = sphere_env
    model = env.model
    ref, state = _at_rest_on_reference(env, 0)
    ref = dataclasses.replace(ref, force=10.0, joint_force=10.0 * ref.normal_gain)
    state = dataclasses.replace(state, force=10.0)
    jac = model.tip_jacobian(ref.q)
    normal, _ = normal_row(_context(env).tip_surface.grad(ref.position), jac)
    expected = model.gravity(ref.q) - normal * ref.joint_force
    np.testing.assert_allclose(expected, model.gravity(ref.q) - jac.T @ ref.normal * 10.0,
                               atol=1e-9)  # fmt: skip
    for name in COMPARATORS:
        controller = make_controller(name, _context(env))
        controller.reset()
        u = controller.compute(state, ref)
        np.testing.assert_allclose(u, expected, atol=1e-6, err_msg=name)


def test_computed_torque_has_no_force_feedback(sphere_env) -> None:
    """Computed torque ignores the measured force; the hybrid of the paper would not."""
    env = sphere_env
    ref, state = _at_rest_on_reference(env, 500)
    controller = ComputedTorqueController(_context(env))
    u0 = controller.compute(state, ref)
    u1 = controller.compute(dataclasses.replace(state, force=ref.force + 5.0), ref)
    np.testing.assert_array_equal(u0, u1)
    plain = ComputedTorqueController(_context(env), ComputedTorqueConfig(force_feedforward=False))
    np.testing.assert_allclose(plain.compute(state, ref), env.model.gravity(ref.q), atol=1e-9)


def test_raibert_craig_force_loop_and_frames(sphere_env) -> None:
    env = sphere_env
    ctx = _context(env)
    fixed = RaibertCraigController(ctx)
    fixed.reset()
    ref0, state0 = _at_rest_on_reference(env, 0)
    fixed.compute(state0, ref0)
    np.testing.assert_allclose(fixed.frame_normal, ref0.normal / np.linalg.norm(ref0.normal))
    ref, state = _at_rest_on_reference(env, env.reference.n_ticks - 1)
    fixed.compute(state, ref)
    # the fixed frame stays at the start normal; the rotating one follows the surface
    np.testing.assert_allclose(fixed.frame_normal, ref0.normal / np.linalg.norm(ref0.normal))
    assert fixed.diagnostics()["frame_angle_deg"] > 1.0
    rotating = RaibertCraigController(ctx, RaibertCraigConfig(rotate_frame=True))
    rotating.reset()
    rotating.compute(state0, ref0)
    u = rotating.compute(state, ref)
    assert rotating.diagnostics()["frame_angle_deg"] == pytest.approx(0.0, abs=1e-6)
    # at rest on the reference with f = f_d the rotating frame presses exactly along −n_d
    jac = env.model.tip_jacobian(ref.q)
    expected = env.model.gravity(ref.q) - jac.T @ ref.normal * ref.force
    np.testing.assert_allclose(u, expected, atol=1e-6)
    # 2 N more measured force → the P term pushes k_f·2 N less along −n (no integral here)
    proportional = RaibertCraigController(
        ctx, RaibertCraigConfig(rotate_frame=True, force_integral=0.0)
    )
    proportional.reset()
    u_more = proportional.compute(dataclasses.replace(state, force=ref.force + 2.0), ref)
    task_force = np.linalg.lstsq(jac.T, u_more - env.model.gravity(ref.q), rcond=None)[0]
    assert float(ref.normal @ task_force) + ref.force == pytest.approx(
        RaibertCraigConfig().force_gain * 2.0, rel=1e-3
    )


def test_impedance_steady_force_and_target_depth(sphere_env) -> None:
    """Tip pushed δ into the surface: the spring returns K δ along +n_d; depth d shifts it."""
    env = sphere_env
    model = env.model
    ref, state = _at_rest_on_reference(env, 500)
    jac = model.tip_jacobian(ref.q)
    plain = ImpedanceController(_context(env))
    deep = ImpedanceController(_context(env), ImpedanceConfig(target_depth=1e-3))
    g = model.gravity(ref.q)
    for controller, depth in ((plain, 0.0), (deep, 1e-3)):
        u = controller.compute(state, ref)
        task_force = np.linalg.lstsq(jac.T, u - g, rcond=None)[0]
        k = controller.config.stiffness
        np.testing.assert_allclose(task_force, -ref.normal * (ref.force + k * depth), atol=1e-6)


@pytest.mark.parametrize("robot", ["planar2", "iiwa7", "panda"])
def test_task_space_terms_are_robust_and_consistent(robot: str) -> None:
    model = RobotModel(make_robot_spec(robot))
    q = model.home
    h, jac = model.mass_matrix(q), model.tip_jacobian(q)
    terms = task_space_terms(h, jac)
    reachable = jac @ np.linalg.pinv(jac)  # projector on the directions the tip can move in
    # Λ inverts J H⁻¹ Jᵀ on the reachable directions (the planar arm has no y direction)
    np.testing.assert_allclose(
        terms.inertia @ (jac @ np.linalg.solve(h, jac.T)), reachable, atol=1e-8
    )
    np.testing.assert_allclose(terms.inertia_sqrt @ terms.inertia_sqrt, terms.inertia, atol=1e-8)
    # null-space torques do not accelerate the tip
    np.testing.assert_allclose(jac @ np.linalg.solve(h, terms.null_projector), 0.0, atol=1e-8)
    if robot == "planar2":
        np.testing.assert_allclose(terms.null_projector, 0.0, atol=1e-8)
        np.testing.assert_allclose(terms.inertia[1], 0.0, atol=1e-12)


@pytest.mark.parametrize(
    ("name", "params"),
    [
        ("computed_torque", {"omega": -1.0}),
        ("computed_torque", {"zeta": float("nan")}),
        ("computed_torque", {"force_feedforward": "yes"}),
        ("computed_torque", {"kp": 1.0}),
        ("raibert_craig", {"omega": 0.0}),
        ("raibert_craig", {"force_integral": -1.0}),
        ("raibert_craig", {"force_damping": float("inf")}),
        ("raibert_craig", {"rotate_frame": 1}),
        ("raibert_craig", {"selection": "xy"}),
        ("impedance", {"stiffness": 0.0}),
        ("impedance", {"zeta": -0.5}),
        ("impedance", {"target_depth": float("nan")}),
        ("impedance", {"null_omega": -1.0}),
    ],
)
def test_bad_params_raise_value_error(sphere_env, name: str, params: dict) -> None:
    with pytest.raises(ValueError):
        make_controller(name, _context(sphere_env), params)


def test_registry_builds_the_named_classes(sphere_env) -> None:
    ctx = _context(sphere_env)
    assert isinstance(make_controller("computed_torque", ctx), ComputedTorqueController)
    assert isinstance(make_controller("raibert_craig", ctx), RaibertCraigController)
    assert isinstance(make_controller("impedance", ctx), ImpedanceController)
    rc = make_controller("raibert_craig", ctx, {"rotate_frame": True})
    assert rc.config.rotate_frame is True

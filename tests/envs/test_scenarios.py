"""Every scenario of ``envs/scenarios.py`` through the env with ``hybrid``: its own effect.

Each test runs a short episode with the scenario's perturbation, records what the world did at
every physics tick (the commanded and applied torques, PyBullet's contact points, the force
sensor against the true force) and checks the perturbation against its definition. The
tip-friction compensation of the controllers is checked against its formula ξJ_xᵀJ_x q̇_r.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym  # noqa: F401  (registers the ids)
from ortho_gym.baselines import ControlState, make_controller
from ortho_gym.baselines.orthogonal import OrthogonalTerms
from ortho_gym.envs.plants import FAMILY_NAMES
from ortho_gym.envs.scenarios import FIXED_SCENARIO_NAMES, SCENARIO_NAMES, SCENARIOS

PLANE = "OrthoGym/PolishPlane-v2"
PLANAR = "OrthoGym/PlanarCircle-v2"
SPHERE = "OrthoGym/PolishSphere-v2"


@dataclass
class Ticks:
    """What the world did at every physics tick of one episode."""

    commanded: list[np.ndarray] = field(default_factory=list)
    applied: list[np.ndarray] = field(default_factory=list)
    tip_velocity: list[np.ndarray] = field(default_factory=list)
    contact_points: list[tuple] = field(default_factory=list)
    measured_force: list[float] = field(default_factory=list)
    true_force: list[float] = field(default_factory=list)
    metrics: dict = field(default_factory=dict)


def run(env_id: str, duration: float = 1.0, **kwargs: object) -> tuple[Ticks, gym.Env]:
    """One zero-action ``hybrid`` episode (seed 0), recorded tick by tick; the env is closed."""
    env = gym.make(env_id, controller="hybrid", duration=duration, **kwargs)
    world = env.unwrapped.world  # type: ignore[attr-defined]
    ticks = Ticks()
    step, sensor = world.step_owned, world.measured_force

    def recording_step(tau: np.ndarray) -> None:
        ticks.commanded.append(np.array(tau, dtype=float))
        step(tau)
        ticks.applied.append(world.applied_torque.copy())
        ticks.tip_velocity.append(world.tip_velocity().copy())
        ticks.contact_points.append(
            world.client.getContactPoints(
                world.robot_id, world.contact_body_id, world.tool_link, -1
            )
        )

    def recording_sensor(rng: np.random.Generator) -> float:
        value = sensor(rng)
        ticks.measured_force.append(value)
        ticks.true_force.append(world.contact().force)
        return value

    world.step_owned, world.measured_force = recording_step, recording_sensor
    try:
        env.reset(seed=0)
        done = False
        while not done:
            *_, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
            done = terminated or truncated
        ticks.metrics = info["metrics"]
    finally:
        env.close()
    return ticks, env


def test_every_fixed_scenario_is_covered_here() -> None:
    """The fixed scenarios; the randomized families are covered in test_plants.py."""
    covered = {
        "nominal",
        "coulomb_friction",
        "surface_pose_error",
        "payload",
        "sensor_noise",
        "actuation_delay",
        "torque_limits",
    }
    assert set(FIXED_SCENARIO_NAMES) == covered
    assert set(SCENARIO_NAMES) == covered | set(FAMILY_NAMES)


# ---------------------------------------------------------------------------- Coulomb friction
def _sliding_friction(ticks: Ticks, min_speed: float) -> tuple[np.ndarray, np.ndarray]:
    """(|f_t|/f_n, cos(f_t, tangential tip velocity)) over the sliding ticks with one point."""
    ratios, cosines = [], []
    for points, v in zip(ticks.contact_points, ticks.tip_velocity, strict=True):
        if len(points) != 1:
            continue
        point = points[0]
        normal_force, normal = point[9], np.array(point[7])
        friction = point[10] * np.array(point[11]) + point[12] * np.array(point[13])
        v_t = v - (v @ normal) * normal
        speed = float(np.linalg.norm(v_t))
        if normal_force > 1.0 and speed > min_speed:
            ratios.append(float(np.linalg.norm(friction)) / normal_force)
            cosines.append(float(friction @ v_t) / (float(np.linalg.norm(friction)) * speed))
    return np.array(ratios), np.array(cosines)


def test_coulomb_friction_is_mu_times_the_normal_force_while_sliding() -> None:
    """PyBullet's lateral friction on the tip: |f_t| = μ f_n (μ = 0.3), against the motion.

    Measured on a 1 s PolishPlane episode: 925 of 1000 ticks slide faster than 1 mm/s, all
    with |f_t|/f_n = 0.3 to 1e-16; on the 899 ticks faster than 1 cm/s the force opposes the
    tip velocity within 13° (cos ≤ −0.976).
    """
    mu = SCENARIOS["coulomb_friction"].lateral_friction
    assert mu == 0.3
    ticks, _ = run(PLANE, scenario="coulomb_friction")
    assert ticks.metrics["failure"] is None
    ratios, _ = _sliding_friction(ticks, min_speed=1e-3)
    assert len(ratios) > 800  # measured 925
    np.testing.assert_allclose(ratios, mu, rtol=1e-9)
    _, cosines = _sliding_friction(ticks, min_speed=1e-2)
    assert len(cosines) > 800 and cosines.max() < -0.95


def test_nominal_contact_is_frictionless() -> None:
    ticks, _ = run(PLANE, duration=0.3)
    friction = [
        math.hypot(p[10], p[12]) for points in ticks.contact_points for p in points if p[9] > 1.0
    ]
    assert len(friction) > 100 and max(friction) == 0.0


# ---------------------------------------------------------------------------- actuation delay
def test_actuation_delay_applies_the_commanded_torque_k_ticks_late() -> None:
    k = SCENARIOS["actuation_delay"].actuation_delay
    assert k == 5
    # On PlanarCircle (1 s) hybrid keeps contact under the delay; on the iiwa ids (and on a
    # 0.5 s PlanarCircle) it loses contact after 148 ticks (measured): the scenario's point.
    ticks, _ = run(PLANAR, scenario="actuation_delay")
    commanded, applied = np.array(ticks.commanded), np.array(ticks.applied)
    assert ticks.metrics["failure"] is None and len(commanded) == 1000
    np.testing.assert_array_equal(applied[:k], 0.0)  # the delay line starts with zeros
    np.testing.assert_array_equal(applied[k:], commanded[:-k])
    assert np.abs(np.diff(commanded, axis=0)).max() > 0.0  # the lag is visible


def test_without_delay_the_commanded_torque_is_applied_at_once() -> None:
    ticks, _ = run(PLANAR, duration=0.2)
    np.testing.assert_array_equal(np.array(ticks.applied), np.array(ticks.commanded))


# ---------------------------------------------------------------------------- torque limits
def test_torque_limits_clip_the_applied_torque_at_the_fraction_of_the_effort_limit() -> None:
    fraction = SCENARIOS["torque_limits"].torque_limit_fraction
    ticks, env = run(SPHERE, scenario="torque_limits")
    assert ticks.metrics["failure"] is None  # the 1 s episode keeps contact (measured)
    limit = fraction * np.asarray(env.unwrapped.model.effort_limit, dtype=float)  # type: ignore[attr-defined]
    commanded, applied = np.array(ticks.commanded), np.array(ticks.applied)
    np.testing.assert_array_equal(applied, np.clip(commanded, -limit, limit))
    # The limit (45 N·m) is reached in this episode: hybrid asks up to 46.8 N·m of joint 2.
    assert np.any(np.abs(commanded) > limit)


# ---------------------------------------------------------------------------- sensor noise
def test_sensor_noise_and_bias_have_the_scenario_mean_and_spread() -> None:
    """measured − true force over 1000 ticks: mean ≈ bias 1 N, std ≈ σ 0.5 N.

    Measured (seed 0): mean 0.977 N, std 0.489 N; the limits are about 3 standard errors
    (σ/√n = 0.016 N for the mean, σ/√(2n) = 0.011 N for the spread).
    """
    scenario = SCENARIOS["sensor_noise"]
    ticks, _ = run(PLANAR, scenario="sensor_noise")
    error = np.array(ticks.measured_force) - np.array(ticks.true_force)
    assert len(error) == 1001  # the reset's reading and one per tick
    assert error.mean() == pytest.approx(scenario.force_bias, abs=0.05)
    assert error.std(ddof=1) == pytest.approx(scenario.force_noise_std, abs=0.035)
    # Independent draws: no correlation from one tick to the next.
    centred = error - error.mean()
    lag_one = float(centred[1:] @ centred[:-1]) / float(centred @ centred)
    assert abs(lag_one) < 0.1  # measured 0.006; 3/√n = 0.095


def test_without_sensor_noise_the_measured_force_is_the_true_force() -> None:
    ticks, _ = run(PLANAR, duration=0.2)
    np.testing.assert_array_equal(ticks.measured_force, ticks.true_force)


# ---------------------------------------------------------------------------- surface pose
def test_surface_pose_error_puts_the_contact_on_the_lowered_and_tilted_surface() -> None:
    """In the nominal plane's frame the true plane is z = offset + y·tan(θ_x).

    The scenario lowers the surface 3 mm along its normal and tilts it 3° about its x axis;
    every contact point PyBullet reports lies on that plane (checked to 1e-6 m).
    """
    scenario = SCENARIOS["surface_pose_error"]
    offset, (tilt_x, tilt_y) = scenario.surface_offset, scenario.surface_tilt
    assert tilt_y == 0.0
    ticks, env = run(PLANE, scenario="surface_pose_error")
    assert ticks.metrics["failure"] is None
    pose = env.unwrapped.task.surface.pose  # type: ignore[attr-defined]
    rotation, origin = pose.rotation, np.asarray(pose.position, dtype=float)
    local = np.array(
        [
            rotation.T @ (np.array(p[6]) - origin)
            for points in ticks.contact_points
            for p in points
            if p[9] > 1.0
        ]
    )
    assert len(local) > 700  # measured 816 of 1000 ticks with f_n > 1 N
    expected_height = offset + local[:, 1] * math.tan(tilt_x)
    np.testing.assert_allclose(local[:, 2], expected_height, atol=1e-6)
    # The path spans y = −38 … +39 mm: the true surface is 5.0 … 0.94 mm below the nominal.
    assert local[:, 2].min() < -0.0045 and local[:, 2].max() < -0.0005


# ---------------------------------------------------------------------------- payload
def test_payload_adds_its_mass_to_the_simulated_tool_link_only() -> None:
    payload = SCENARIOS["payload"].payload_mass
    masses = {}
    for scenario in ("nominal", "payload"):
        env = gym.make(SPHERE, controller="hybrid", duration=0.2, scenario=scenario)
        world = env.unwrapped.world  # type: ignore[attr-defined]
        masses[scenario] = [
            world.client.getDynamicsInfo(world.robot_id, link)[0]
            for link in range(world.client.getNumJoints(world.robot_id))
        ]
        tool = world.tool_link
        env.close()
    difference = np.array(masses["payload"]) - np.array(masses["nominal"])
    assert difference[tool] == pytest.approx(payload)
    assert np.count_nonzero(difference) == 1


def test_payload_degrades_hybrid_with_the_nominal_model() -> None:
    """The controllers are not told: hybrid's tracking error grows (measured 0.190 → 21.7 mm).

    1 s PolishSphere episodes (114×); the payload's weight pulls the tip off the path.
    """
    nominal, _ = run(SPHERE)
    loaded, _ = run(SPHERE, scenario="payload")
    assert loaded.metrics["failure"] is None
    ratio = loaded.metrics["rms_tangential_error_mm"] / nominal.metrics["rms_tangential_error_mm"]
    assert ratio > 38.0


# ---------------------------------------------------------------------------- tip friction
@pytest.mark.parametrize("controller", ["hybrid", "adaptive"])
def test_tip_friction_compensation_is_xi_jt_j_times_the_nominal_velocity(controller: str) -> None:
    """u(ξ) − u(compensate_friction=False) = ξ J_xᵀ J_x q̇_r at random states (ξ = 25 N·s/m)."""
    xi = 25.0
    env = gym.make(SPHERE, controller=controller, duration=0.2, tip_friction=xi)
    base = env.unwrapped.controller  # type: ignore[attr-defined]
    context, reference = base.context, env.unwrapped.reference  # type: ignore[attr-defined]
    model = context.model
    assert context.tip_friction == xi
    rng = np.random.default_rng(4)
    for tick in (0, 0, 0):
        point = reference.point(tick)
        state = ControlState(
            tick=tick,
            time=0.0,
            q=np.asarray(point.q) + rng.normal(0.0, 0.02, len(point.q)),
            dq=rng.normal(0.0, 0.3, len(point.q)),
            force=float(rng.uniform(5.0, 15.0)),
            impulse=0.0,
        )
        with_xi = make_controller(controller, context, {"compensate_friction": True})
        without = make_controller(controller, context, {"compensate_friction": False})
        terms = OrthogonalTerms(model, context.tip_surface, context.time_step, with_xi.config.gains)
        decomposition, kinematics = terms.evaluate(state, point)
        jac = kinematics.jacobian
        expected = xi * jac.T @ (jac @ decomposition.nominal_velocity)
        difference = with_xi.compute(state, point) - without.compute(state, point)
        assert np.linalg.norm(expected) > 0.1
        np.testing.assert_allclose(difference, expected, rtol=1e-9, atol=1e-9)
    env.close()

"""The contact environment: API checks, determinism, the zero-action contract, bad input."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import ortho_gym
from ortho_gym.envs.metrics import METRIC_KEYS

SHORT = {"duration": 1.0, "settle_time": 0.2}


def _run(env: gym.Env, seed: int, action_fn=None) -> tuple[list[np.ndarray], list[float], dict]:
    obs, info = env.reset(seed=seed)
    observations, rewards = [obs], []
    done = False
    while not done:
        action = np.zeros(env.action_space.shape) if action_fn is None else action_fn(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        rewards.append(reward)
        done = terminated or truncated
    return observations, rewards, info


def test_env_ids_are_registered() -> None:
    assert len(ortho_gym.ENV_IDS) == 7
    for env_id in ortho_gym.ENV_IDS:
        assert env_id in gym.registry


@pytest.mark.parametrize("env_id", ortho_gym.ENV_IDS)
def test_gymnasium_and_sb3_check_env(env_id: str) -> None:
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, duration=0.5, settle_time=0.1)
    try:
        gym_check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=True)
    finally:
        env.close()


def test_same_seed_gives_identical_episodes() -> None:
    kwargs = dict(SHORT, initial_joint_noise=0.01)
    first = gym.make("OrthoGym/PlanarCircle-v2", **kwargs)
    second = gym.make("OrthoGym/PlanarCircle-v2", **kwargs)
    rng = np.random.default_rng(3)
    actions = rng.uniform(-0.3, 0.3, size=(100, 2))
    try:
        runs = []
        for env in (first, second):
            it = iter(actions)
            runs.append(_run(env, seed=11, action_fn=lambda _obs, it=it: next(it)))
        (obs_a, rew_a, info_a), (obs_b, rew_b, info_b) = runs
        assert len(obs_a) == len(obs_b)
        for a, b in zip(obs_a, obs_b, strict=True):
            np.testing.assert_array_equal(a, b)
        assert rew_a == rew_b
        assert info_a["metrics"] == info_b["metrics"]
        # a different seed gives a different start
        other, _ = first.reset(seed=12)
        assert not np.array_equal(other, obs_a[0])
    finally:
        first.close()
        second.close()


def test_zero_action_is_exactly_the_controller() -> None:
    env = gym.make("OrthoGym/PlanarCircle-v2", **SHORT)
    base = env.unwrapped
    controller_out: list[np.ndarray] = []
    applied: list[np.ndarray] = []
    compute, step = base.controller.compute, base.world.step_owned

    def recording_compute(state, reference):
        tau = compute(state, reference)
        controller_out.append(np.array(tau))
        return tau

    def recording_step(tau):
        applied.append(np.array(tau))
        step(tau)

    base.controller.compute = recording_compute
    base.world.step_owned = recording_step
    try:
        env.reset(seed=0)
        env.step(np.zeros(2))
        assert len(applied) == 20
        for u, tau in zip(controller_out, applied, strict=True):
            np.testing.assert_array_equal(u, tau)
        controller_out.clear()
        applied.clear()
        action = np.array([0.5, -0.25])
        env.step(action)
        scale = base._action_scale
        for u, tau in zip(controller_out, applied, strict=True):
            np.testing.assert_allclose(tau, u + action * scale, rtol=0, atol=1e-12)
    finally:
        env.close()


def test_episode_metrics_and_info_keys() -> None:
    env = gym.make("OrthoGym/PlanarCircle-v2", **SHORT)
    try:
        _, rewards, info = _run(env, seed=0)
        for key in (
            "tangential_error_mm",
            "normal_offset_mm",
            "force_N",
            "force_error_N",
            "in_contact",
            "cost_tangential",
            "cost_force",
            "cost_action",
            "trial",
        ):
            assert key in info
        metrics = info["metrics"]
        assert set(METRIC_KEYS) <= set(metrics)
        assert metrics["failure"] is None
        assert metrics["contact_ratio"] >= 0.99
        assert metrics["duration_s"] == pytest.approx(1.0)
        assert all(np.isfinite(rewards))
        assert metrics["episode_cost"] == pytest.approx(-sum(rewards))
    finally:
        env.close()


def test_trial_counter_and_reset_learning() -> None:
    env = gym.make("OrthoGym/PlanarCircle-v2", duration=0.3, settle_time=0.0)
    try:
        trials = [_run(env, seed=0)[2]["trial"] for _ in range(2)]
        assert trials == [0, 0]  # episodes of a non-learning controller are independent
        inner = env.unwrapped
        inner.setup = dataclasses.replace(inner.setup, learns=True)  # as a learning entry sets
        trials = [_run(env, seed=0)[2]["trial"] for _ in range(3)]
        assert trials == [1, 2, 3]
        _, info = env.reset(options={"reset_learning": True})
        assert info["trial"] == 0
        with pytest.raises(ValueError, match="reset_learning"):
            env.reset(options={"bogus": 1})
    finally:
        env.close()


def test_instability_ends_the_episode_with_a_reason() -> None:
    # λ·Δt = 3 is far past the discrete stability limit of the inertia-shaped damping.
    env = gym.make("OrthoGym/PlanarCircle-v2", duration=2.0, controller_params={"damping": 3000.0})
    try:
        observations, rewards, info = _run(env, seed=0)
        assert info["metrics"]["failure"] is not None
        assert all(np.all(np.isfinite(o)) for o in observations)
        assert all(np.isfinite(r) for r in rewards)
    finally:
        env.close()


def test_large_actions_never_produce_nan() -> None:
    env = gym.make("OrthoGym/PlanarCircle-v2", duration=1.0)
    try:
        observations, rewards, info = _run(env, seed=0, action_fn=lambda _o: np.ones(2))
        assert all(np.all(np.isfinite(o)) for o in observations)
        assert all(np.isfinite(r) for r in rewards)
        assert "metrics" in info
        env.reset(seed=0)
        obs, reward, *_ = env.step(np.array([-np.inf, np.inf]))
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
        with pytest.raises(ValueError, match="NaN at index 0"):  # the caller's bug: loud
            env.step(np.array([np.nan, np.inf]))
    finally:
        env.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"controller": "pid"}, "unknown controller 'pid'; valid controllers: hybrid"),
        ({"robot": "ur5"}, "ur5"),
        ({"surface": "torus"}, "torus"),
        ({"path": "zigzag"}, "zigzag"),
        ({"force": -3.0}, "force must be > 0"),
        ({"render_mode": "ascii"}, "render_mode 'ascii'"),
        ({"policy_rate": 0.0}, "policy_rate"),
        ({"controller_params": {"alpha": -1.0}}, "alpha"),
        ({"controller_params": {"alfa": 1.0}}, "valid parameters"),
        ({"action_scale": [1.0]}, "action_scale"),
        ({"payload_mass": -1.0}, "payload_mass"),
    ],
)
def test_bad_arguments_fail_at_make_time(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        gym.make("OrthoGym/PlanarCircle-v2", **kwargs)


def test_rgb_array_rendering() -> None:
    env = gym.make("OrthoGym/PlanarCircle-v2", duration=0.3, render_mode="rgb_array")
    try:
        env.reset(seed=0)
        frame = env.render()
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
        assert frame.std() > 0
    finally:
        env.close()


def test_close_twice_is_safe() -> None:
    env = gym.make("OrthoGym/PlanarCircle-v2", duration=0.3)
    env.close()
    env.close()


def test_scenarios_set_plant_perturbations_and_explicit_arguments_win() -> None:
    from ortho_gym.envs.scenarios import SCENARIO_NAMES

    assert "nominal" in SCENARIO_NAMES and "coulomb_friction" in SCENARIO_NAMES
    env = gym.make("OrthoGym/PlanarCircle-v2", duration=0.3, scenario="payload")
    try:
        assert env.unwrapped.world.perturbations.payload_mass == 1.5
    finally:
        env.close()
    env = gym.make("OrthoGym/PlanarCircle-v2", duration=0.3, scenario="payload", payload_mass=0.2)
    try:
        assert env.unwrapped.world.perturbations.payload_mass == 0.2
    finally:
        env.close()
    env = gym.make("OrthoGym/PlanarCircle-v2", duration=0.3, scenario="torque_limits")
    try:
        limits = env.unwrapped.world.perturbations.torque_limit
        np.testing.assert_allclose(limits, 0.15 * env.unwrapped.model.effort_limit)
    finally:
        env.close()
    with pytest.raises(ValueError, match="valid scenarios: nominal"):
        gym.make("OrthoGym/PlanarCircle-v2", scenario="earthquake")


def test_task_variants_are_drawn_per_episode() -> None:
    env = gym.make("OrthoGym/PlanarCircle-v2", duration=0.4, task_variants=4)
    try:
        seen = set()
        for seed in range(12):
            _, info = env.reset(seed=seed)
            seen.add(info["variant"])
        assert seen == {0, 1, 2, 3}
        base = env.unwrapped
        base._select_variant(1)
        np.testing.assert_allclose(base.reference.position[0], base._references[0].position[-1])
        base._select_variant(3)
        peak = np.max(base._references[0].force)
        assert np.max(base.reference.force) == pytest.approx(1.2 * peak)
    finally:
        env.close()
    fixed = gym.make("OrthoGym/PlanarCircle-v2", duration=0.4, task_variants=4, randomize=False)
    try:
        assert {fixed.reset(seed=s)[1]["variant"] for s in range(5)} == {0}
    finally:
        fixed.close()
    with pytest.raises(ValueError, match="task_variants"):
        gym.make("OrthoGym/PlanarCircle-v2", task_variants=0)


def test_a_user_robot_spec_works_like_a_named_one() -> None:
    import pybullet_data

    from ortho_gym.robot.spec import make_robot_spec, robot_from_urdf

    named = make_robot_spec("iiwa7")
    custom = robot_from_urdf(
        f"{pybullet_data.getDataPath()}/kuka_iiwa/model.urdf",
        tool_link="lbr_iiwa_link_7",
        tool_offset=named.tool_offset,
        tool_radius=0.012,
        joint_damping=0.3,
        home=named.home,
        name="my_arm",
    )
    env = gym.make("OrthoGym/Contact-v2", robot=custom, surface="panel", duration=1.0)
    try:
        _, _, info = _run(env, seed=0)
        assert info["metrics"]["failure"] is None
        assert info["metrics"]["contact_ratio"] >= 0.99
    finally:
        env.close()

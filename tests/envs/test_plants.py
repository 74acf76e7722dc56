"""Randomized plants: drawn at every reset from the env's generator, applied to the plant only."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym  # noqa: F401
from ortho_gym.envs.plants import FAMILIES, sample_plant
from ortho_gym.envs.scenarios import SCENARIO_NAMES

ENV = "OrthoGym/PlanarCircle-v2"


def test_every_family_is_a_scenario_name() -> None:
    assert set(FAMILIES) <= set(SCENARIO_NAMES)


def test_samples_are_in_their_ranges_and_reproducible() -> None:
    ranges = {"payload_mass": (0.5, 2.5), "actuation_delay": (0, 5)}
    draws = [sample_plant(ranges, np.random.default_rng(s)) for s in range(200)]
    assert all(0.5 <= d["payload_mass"] <= 2.5 for d in draws)
    assert {d["actuation_delay"] for d in draws} == {0.0, 1.0, 2.0, 3.0, 4.0, 5.0}
    assert sample_plant(ranges, np.random.default_rng(7)) == draws[7]


def dynamics(env: gym.Env) -> float:
    inner = env.unwrapped
    world = inner.world
    return float(world._client.getDynamicsInfo(world._robot, world._tool)[0])


def test_payload_family_draws_per_reset_and_the_same_seed_gives_the_same_plant() -> None:
    nominal = gym.make(ENV, duration=0.3)
    env = gym.make(ENV, scenario="payload_random", duration=0.3)
    try:
        nominal_tool_mass = dynamics(nominal)
        seen = {}
        for seed in (0, 1, 0):
            _, info = env.reset(seed=seed)
            payload = info["plant"]["payload_mass"]
            assert 0.5 <= payload <= 2.5
            # the plant's tool link carries the payload; the controllers' model does not
            assert dynamics(env) == pytest.approx(nominal_tool_mass + payload, abs=1e-12)
            np.testing.assert_array_equal(
                env.unwrapped.controller.context.model.parameters(),
                nominal.unwrapped.model.parameters(),
            )
            seen.setdefault(seed, payload)
            assert seen[seed] == payload
        assert seen[0] != seen[1]
    finally:
        env.close()
        nominal.close()


def test_plant_ranges_override_and_explicit_values_fix() -> None:
    env = gym.make(
        ENV, scenario="payload_random", plant_ranges={"payload_mass": (3.0, 3.0)}, duration=0.3
    )
    try:
        _, info = env.reset(seed=0)
        assert info["plant"]["payload_mass"] == 3.0
    finally:
        env.close()
    env = gym.make(ENV, scenario="surface_pose_random", surface_offset=0.001, duration=0.3)
    try:
        for seed in (0, 1):
            _, info = env.reset(seed=seed)
            assert info["plant"]["surface_offset"] == 0.001
            assert "surface_tilt_x" in info["plant"]
    finally:
        env.close()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"scenario": "payload_random", "plant_ranges": {"inertia_scale": (1, 2)}}, "draws"),
        ({"scenario": "payload_random", "plant_ranges": {"payload_mass": (2, 1)}}, "low"),
        ({"scenario": "payload_random", "plant_ranges": {"payload_mass": (-1, 1)}}, "payload"),
        ({"scenario": "payload_random", "plant_ranges": {"payload_mass": "x"}}, "low, high"),
        ({"scenario": "nominal", "plant_ranges": {"payload_mass": (0, 1)}}, "family"),
        ({"scenario": "delay_random", "plant_ranges": {"actuation_delay": (-2, 1)}}, "delay"),
    ],
)
def test_bad_ranges_are_refused_at_make_time(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        gym.make(ENV, duration=0.3, **kwargs)


@pytest.mark.parametrize("family", sorted(FAMILIES))
def test_every_family_runs_an_episode_with_hybrid(family: str) -> None:
    env = gym.make(ENV, scenario=family, duration=0.4)
    try:
        _, info = env.reset(seed=3)
        assert info["plant"], family
        done = False
        while not done:
            _, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
            assert np.isfinite(reward)
            done = terminated or truncated
        assert info["plant"] == env.unwrapped.plant
    finally:
        env.close()


def test_a_fixed_scenario_reports_its_plant() -> None:
    env = gym.make(ENV, scenario="payload", duration=0.3)
    try:
        _, info = env.reset(seed=0)
        assert info["plant"] == {"payload_mass": 1.5}
    finally:
        env.close()
    env = gym.make(ENV, duration=0.3)
    try:
        assert env.reset(seed=0)[1]["plant"] == {}
    finally:
        env.close()


def _episode(env: gym.Env, seed: int) -> list[float]:
    _, info = env.reset(seed=seed)
    forces = []
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        forces.append(info["force_N"])
        done = terminated or truncated
    return forces


def test_a_drawn_nominal_plant_behaves_bit_for_bit_like_the_nominal_env() -> None:
    """set_plant sets everything from the nominal values: a zero draw changes nothing."""
    drawn = gym.make(
        ENV,
        scenario="inertia_random",
        plant_ranges={"inertia_scale": (1.0, 1.0)},
        duration=0.3,
        randomize=False,
    )
    nominal = gym.make(ENV, duration=0.3, randomize=False)
    try:
        other = gym.make(ENV, scenario="inertia_random", duration=0.3, randomize=False)
        try:
            _episode(other, 5)  # a perturbed episode first, in another env
        finally:
            other.close()
        assert _episode(drawn, 0) == _episode(nominal, 0)
    finally:
        drawn.close()
        nominal.close()


def test_evaluate_rows_carry_the_plant(tmp_path) -> None:
    import json

    from ortho_gym.cli import main
    from ortho_gym.evaluation import read_episodes

    args = ["evaluate", "--env", ENV, "--controllers", "hybrid", "--episodes", "2"]
    args += ["--out", str(tmp_path), "--no-plots", "duration=0.3", "scenario=payload_random"]
    assert main(args) == 0
    rows = read_episodes(tmp_path / "episodes.csv")
    plants = [json.loads(r["plant"]) for r in rows]
    env = gym.make(ENV, scenario="payload_random", duration=0.3)
    try:
        expected = [env.reset(seed=r["seed"])[1]["plant"] for r in rows]
    finally:
        env.close()
    assert plants == expected and plants[0] != plants[1]

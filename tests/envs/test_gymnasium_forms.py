"""The Gymnasium ways to reach the envs work in a fresh interpreter."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

FRESH = """
import gymnasium as gym
import numpy as np
env = gym.make("ortho_gym:OrthoGym/PlanarCircle-v2", duration=0.3)  # imports ortho_gym first
obs, info = env.reset(seed=0)
obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
assert np.isfinite(reward) and obs.shape == env.observation_space.shape
env.close()
print("ok")
"""

REGISTER = """
import gymnasium as gym
import ortho_gym
gym.register_envs(ortho_gym)  # the form linters accept for an import kept for its side effect
assert set(ortho_gym.ENV_IDS) <= set(gym.registry)
print("ok")
"""


def run(code: str) -> str:
    result = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120
    )
    assert result.returncode == 0, result.stderr[-2000:]
    return result.stdout.strip().splitlines()[-1]


def test_the_module_prefix_form_imports_the_package_in_a_fresh_interpreter() -> None:
    assert run(FRESH) == "ok"


def test_register_envs_with_the_package() -> None:
    assert run(REGISTER) == "ok"


def test_render_fps_is_the_policy_rate_of_the_instance() -> None:
    import gymnasium as gym

    import ortho_gym  # noqa: F401

    for rate in (50.0, 100.0):
        env = gym.make("OrthoGym/PlanarCircle-v2", policy_rate=rate, duration=0.3)
        try:
            fps = env.unwrapped.metadata["render_fps"]
            assert fps == rate and type(fps) is int  # gymnasium.utils.play refuses a float
        finally:
            env.close()
    from ortho_gym.envs.contact_env import ContactEnv

    assert ContactEnv.metadata["render_fps"] == 50  # the default rate; never changed per instance


def test_render_fps_stays_a_float_when_the_policy_rate_is_not_whole() -> None:
    import gymnasium as gym

    import ortho_gym  # noqa: F401

    env = gym.make("OrthoGym/PlanarCircle-v2", policy_rate=1000 / 3, duration=0.3)
    try:
        fps = env.unwrapped.metadata["render_fps"]
        assert isinstance(fps, float) and abs(fps - 1000 / 3) < 1e-9
    finally:
        env.close()


PLANAR = "OrthoGym/PlanarCircle-v2"


def _episode(env: gym.Env) -> tuple[int, bool, bool]:
    """Zero actions to the end: (steps, terminated, whether ``info`` had the metrics)."""
    env.reset(seed=0)
    steps = 0
    while True:
        steps += 1
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape, np.float32))
        if terminated or truncated:
            return steps, terminated, "metrics" in info


def test_no_id_registers_max_episode_steps() -> None:
    import ortho_gym

    for env_id in ortho_gym.ENV_IDS:
        assert gym.spec(env_id).max_episode_steps is None, env_id


@pytest.mark.parametrize(
    ("kwargs", "steps"),
    [
        ({"duration": 0.3}, 15),  # 0.3 s at the default 50 Hz
        ({"duration": 0.5}, 25),
        ({"duration": 0.3, "policy_rate": 100.0}, 30),
    ],
)
def test_the_instance_spec_reports_the_length_it_truncates_at(
    kwargs: dict[str, float], steps: int
) -> None:
    import ortho_gym  # noqa: F401

    env = gym.make(PLANAR, **kwargs)
    try:
        assert env.spec.max_episode_steps == env.unwrapped.spec.max_episode_steps == steps
        assert env.spec.kwargs["duration"] == kwargs["duration"]
        assert _episode(env) == (steps, False, True)
    finally:
        env.close()


@pytest.mark.parametrize(("limit", "steps", "metrics"), [(7, 7, False), (40, 15, True)])
def test_make_max_episode_steps_and_the_env_whichever_comes_first(
    limit: int, steps: int, metrics: bool
) -> None:
    import ortho_gym  # noqa: F401

    env = gym.make(PLANAR, duration=0.3, max_episode_steps=limit)
    try:
        assert env.spec.max_episode_steps == limit  # the TimeLimit's; the env's own stays 15
        assert env.unwrapped.spec.max_episode_steps == 15
        assert _episode(env) == (steps, False, metrics)
    finally:
        env.close()


def test_make_of_the_instance_spec_keeps_its_length() -> None:
    import ortho_gym  # noqa: F401

    first = gym.make(PLANAR, duration=0.3, policy_rate=100.0)
    again = gym.make(first.spec)  # a TimeLimit of 30 steps on an env of 30 steps
    try:
        assert again.spec.max_episode_steps == 30
        assert _episode(again) == (30, False, True)
    finally:
        first.close()
        again.close()


def test_time_aware_observation_reads_the_episode_length() -> None:
    import ortho_gym  # noqa: F401

    env = gym.wrappers.TimeAwareObservation(gym.make(PLANAR, duration=0.3))
    try:
        assert env.max_timesteps == 15
    finally:
        env.close()


def test_sb3_contrib_time_feature_reads_the_episode_length() -> None:
    time_feature = pytest.importorskip("sb3_contrib.common.wrappers").TimeFeatureWrapper

    import ortho_gym  # noqa: F401

    env = time_feature(gym.make(PLANAR, duration=0.3))
    try:
        assert env._max_steps == 15
    finally:
        env.close()


def test_record_video_writes_a_clip_at_the_policy_rate(tmp_path: Path) -> None:
    pytest.importorskip("moviepy")
    from moviepy import VideoFileClip

    import ortho_gym  # noqa: F401

    env = gym.make(PLANAR, duration=0.2, render_mode="rgb_array")
    env = gym.wrappers.RecordVideo(env, str(tmp_path / "videos"), disable_logger=True)
    try:
        assert env.frames_per_sec == 50 and type(env.frames_per_sec) is int
        assert _episode(env)[0] == 10
    finally:
        env.close()  # writes the clip of the episode
    (clip_path,) = (tmp_path / "videos").glob("*.mp4")
    clip = VideoFileClip(str(clip_path))
    try:
        assert clip.fps == 50
    finally:
        clip.close()


def test_a_registered_limit_would_cut_a_longer_duration_without_metrics() -> None:
    """Why no id registers ``max_episode_steps``: the registry's ``TimeLimit`` ignores kwargs."""
    import ortho_gym  # noqa: F401

    limited = "OrthoGymProbe/PlanarCircleLimited-v0"
    spec = gym.spec(PLANAR)
    gym.register(limited, entry_point=spec.entry_point, kwargs=spec.kwargs, max_episode_steps=15)
    try:
        env = gym.make(limited, duration=0.5)  # the env's own length: 25 steps
        try:
            assert env.unwrapped.spec.max_episode_steps == 25
            assert _episode(env) == (15, False, False)  # cut at 15, no info["metrics"]
        finally:
            env.close()
    finally:
        del gym.registry[limited]

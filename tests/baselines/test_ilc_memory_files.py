"""ILC memory files: a corrupted file is named, a failed save never loses the episode."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym  # noqa: F401  (registers the environments)
from ortho_gym.baselines.ilc import LearningController

PLANAR = "OrthoGym/PlanarCircle-v2"


def _env(memory_file: Path | None = None) -> gym.Env:
    params = {} if memory_file is None else {"memory_file": str(memory_file)}
    return gym.make(PLANAR, controller="ilc", controller_params=params, duration=0.5)


def _episode(env: gym.Env) -> dict:
    env.reset()
    while True:
        _, _, terminated, truncated, info = env.step(np.zeros(2))
        if terminated or truncated:
            return info


@pytest.mark.parametrize("damage", ["truncated", "empty", "garbage_zip"])
def test_a_corrupted_memory_file_is_a_value_error_naming_it(tmp_path: Path, damage: str) -> None:
    path = tmp_path / "memory.npz"
    env = _env(path)
    try:
        _episode(env)  # writes the memory
    finally:
        env.close()
    data = path.read_bytes()
    path.write_bytes(
        {"truncated": data[: len(data) // 2], "empty": b"", "garbage_zip": b"PK\x03\x04xx"}[damage]
    )
    # before the fix: BadZipFile / EOFError without the file's name
    with pytest.raises(ValueError, match=f"cannot read a learning memory from '{path}'"):
        _env(path)


def test_a_memory_that_cannot_be_saved_keeps_the_episode_and_stays_consistent(
    tmp_path: Path,
) -> None:
    blocker = tmp_path / "not_a_directory"
    blocker.write_text("a file where the memory's directory should be")
    path = blocker / "memory.npz"
    env = _env(path)
    try:
        controller = env.unwrapped.controller
        assert isinstance(controller, LearningController)
        with pytest.warns(RuntimeWarning, match="cannot save the learning memory"):
            info = _episode(env)  # before the fix: the last step() raised, the metrics lost
        assert info["metrics"]["failure"] is None
        assert str(path) in info["memory_save_error"]
        assert controller.trial == 0 and not path.exists()  # memory and disk agree: trial 0
        blocker.unlink()  # the disk is fixed: the next trial is trial 0 again, and saved
        info = _episode(env)
        assert "memory_save_error" not in info
        assert controller.trial == 1
        with np.load(path) as data:
            assert int(data["trial"]) == 1
    finally:
        env.close()

"""Checkpoints are written atomically, and resuming falls back to the newest complete one."""

from __future__ import annotations

import zipfile
from pathlib import Path

import pytest

from ortho_gym.rl.checkpoints import (
    checkpoint_file,
    resumable_checkpoints,
    write_checkpoint,
)


class FakeModel:
    """What write_checkpoint uses of an SB3 algorithm; ``fail`` makes ``save`` die midway."""

    def __init__(self, steps: int, fail: bool = False) -> None:
        self.num_timesteps = steps
        self.replay_buffer = object()
        self.fail = fail

    def save_replay_buffer(self, path: str) -> None:
        Path(path).write_bytes(b"buffer" * 100)

    def get_vec_normalize_env(self) -> None:
        return None

    def save(self, path: str) -> None:
        with zipfile.ZipFile(path, "w") as archive:
            archive.writestr("data", "x" * 1000)
        if self.fail:
            raise OSError(28, "No space left on device")


def test_a_save_that_dies_midway_leaves_the_previous_checkpoint_whole(tmp_path: Path) -> None:
    write_checkpoint(FakeModel(100), tmp_path)
    write_checkpoint(FakeModel(200), tmp_path)
    with pytest.raises(OSError, match="No space left"):
        write_checkpoint(FakeModel(300, fail=True), tmp_path)
    assert not checkpoint_file(tmp_path, 300).exists()  # no partial model under its name
    assert not list(tmp_path.glob(".partial-*"))
    needs = ("replay_buffer",)
    assert [s for s, _ in resumable_checkpoints(tmp_path, needs)] == [200, 100]
    # a damaged newest model: the one before is used, with its replay buffer
    newest = checkpoint_file(tmp_path, 200)
    newest.write_bytes(newest.read_bytes()[:50])
    assert [s for s, _ in resumable_checkpoints(tmp_path, needs)] == [100]


def test_only_the_two_newest_complete_replay_buffers_are_kept(tmp_path: Path) -> None:
    for steps in (100, 200, 300):
        write_checkpoint(FakeModel(steps), tmp_path)
    buffers = sorted(p.name for p in tmp_path.glob("rl_model_replay_buffer_*"))
    assert buffers == [
        "rl_model_replay_buffer_200_steps.pkl",
        "rl_model_replay_buffer_300_steps.pkl",
    ]
    # an old checkpoint without its buffer is complete for on-policy, not for off-policy
    assert [s for s, _ in resumable_checkpoints(tmp_path)] == [300, 200, 100]
    assert [s for s, _ in resumable_checkpoints(tmp_path, ("replay_buffer",))] == [300, 200]


def test_a_checkpoint_of_an_earlier_version_without_manifest_is_checked_by_its_zip(
    tmp_path: Path,
) -> None:
    FakeModel(100).save(str(checkpoint_file(tmp_path, 100)))
    assert [s for s, _ in resumable_checkpoints(tmp_path)] == [100]
    checkpoint_file(tmp_path, 100).write_bytes(b"PK\x03\x04 truncated")
    assert resumable_checkpoints(tmp_path) == []

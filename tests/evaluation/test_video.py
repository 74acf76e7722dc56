"""Videos: the rendered frame, Gymnasium's RecordVideo, and ``evaluate --video``."""

from __future__ import annotations

import subprocess
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym  # noqa: F401
from ortho_gym.cli import main
from ortho_gym.evaluation.video import frame_stride, frames_per_episode, video_cost_line, video_path

pytest.importorskip("moviepy")
pytest.importorskip("imageio_ffmpeg")

ENV = "OrthoGym/PlanarCircle-v2"


def frames_of(path: Path) -> int:
    """The number of frames ffmpeg counts in a video file."""
    import imageio_ffmpeg

    count, _ = imageio_ffmpeg.count_frames_and_secs(str(path))
    return int(count)


def test_the_frame_shows_the_overlay_and_the_camera_is_checked() -> None:
    env = gym.make(ENV, render_mode="rgb_array", duration=0.5)
    try:
        env.reset(seed=0)
        for _ in range(10):
            env.step(np.zeros(env.action_space.shape))
        frame = env.render()
        assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
        # the desired path is drawn in its blue and the traced one in its orange
        assert np.any(np.all(frame == (40, 110, 220), axis=-1))
        assert np.any(np.all(frame == (230, 120, 20), axis=-1))
    finally:
        env.close()
    with pytest.raises(ValueError, match="valid cameras"):
        gym.make(ENV, camera="drone")


def test_record_video_writes_an_mp4(tmp_path: Path) -> None:
    env = gym.make(ENV, render_mode="rgb_array", duration=0.4)
    env = gym.wrappers.RecordVideo(env, str(tmp_path), episode_trigger=lambda k: True)
    try:
        env.reset(seed=0)
        done = False
        while not done:
            *_, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
            done = terminated or truncated
    finally:
        env.close()
    videos = sorted(tmp_path.glob("*.mp4"))
    assert len(videos) == 1 and frames_of(videos[0]) >= 15  # 0.4 s at 50 fps, plus the reset


def test_evaluate_films_the_first_episodes(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    args = ["evaluate", "--env", ENV, "--controllers", "hybrid", "--episodes", "2"]
    args += ["--video", "1", "--no-plots", "--out", str(tmp_path), "duration=0.4"]
    assert main(args) == 0
    # announced before it starts: 1 episode of 1 + 20 frames at 50 ms a frame
    assert "rendering 1 episode(s) x 21 frames, about 1 s" in capsys.readouterr().err
    first = video_path(tmp_path, ENV, "hybrid", 0)
    assert first.exists() and not video_path(tmp_path, ENV, "hybrid", 1).exists()
    assert frames_of(first) == 1 + 20  # the reset and every policy step of 0.4 s at 50 Hz
    assert first.stat().st_mode & 0o044  # readable by others, like every file the run writes


def test_frames_are_thinned_to_at_most_50_per_second() -> None:
    assert frame_stride(50.0) == 1 and frame_stride(100.0) == 2 and frame_stride(1000.0) == 20
    assert frame_stride(10.0) == 1


def test_the_cost_line_counts_the_frames_of_every_env() -> None:
    assert frames_per_episode(0.4, 50.0) == 21 and frames_per_episode(0.4, 100.0) == 21
    line = video_cost_line([ENV, "OrthoGym/GrindCylinder-v2"], {"duration": 2.0}, 2, 3)
    assert line.startswith("rendering 12 episode(s) x 101 frames, about 61 s")
    default = video_cost_line([ENV], {}, 1, 1)  # PlanarCircle: 4 s at 50 Hz
    assert default.startswith("rendering 1 episode(s) x 201 frames, about 10 s")


def test_the_ffmpeg_of_the_extra_runs() -> None:
    import imageio_ffmpeg

    result = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-version"], capture_output=True)
    assert result.returncode == 0

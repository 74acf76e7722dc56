"""Videos of evaluated episodes: ``ortho-gym evaluate --video N`` (the ``video`` extra).

The first N episodes of every contender are rendered at every policy step (the env's
``render_mode="rgb_array"`` frame: the tool on the surface, the desired and traced paths, the
force arrow), thinned to at most :data:`MAX_FPS` frames per second of simulated time, and
written as ``videos/<env>/<controller>_epNNNN.mp4`` (H.264 through the ffmpeg that the
``imageio-ffmpeg`` package ships), atomically, by the process that ran the episode.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ortho_gym.files import publish

from .results import env_slug

#: Most frames per second of simulated time in a video (policy rates above it are thinned).
MAX_FPS = 50.0
VIDEOS_DIR = "videos"
#: Wall time of one video frame (s): the 640×480 frame rendered, captioned and encoded, as
#: measured by ``benchmarks/render_cost.py`` and ``evaluate --video`` on a 2-core EPYC.
SECONDS_PER_FRAME = 0.05
#: The duration (s) assumed for an env whose registration gives none.
FALLBACK_DURATION = 10.0


def require_video() -> None:
    """``ValueError`` saying how to install the ``video`` extra when it is missing."""
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError as exc:
        raise ValueError(
            f"videos need the 'video' extra ({exc}); install it with "
            'pip install -e ".[video]" -c constraints.txt'
        ) from exc


def frame_stride(policy_rate: float) -> int:
    """Every how many policy steps a frame is kept (at most :data:`MAX_FPS` per second)."""
    return max(1, math.ceil(policy_rate / MAX_FPS - 1e-9))


def frames_per_episode(duration: float, policy_rate: float) -> int:
    """Frames of a filmed episode: the reset's and one every :func:`frame_stride` steps."""
    steps = math.ceil(duration * policy_rate - 1e-9)
    return 1 + math.ceil(steps / frame_stride(policy_rate))


def video_cost_line(
    env_ids: Sequence[str], env_kwargs: Mapping[str, object], videos: int, contenders: int
) -> str:
    """One line announcing the rendering: ``videos`` episodes × frames and the seconds it
    should take at :data:`SECONDS_PER_FRAME` (the duration and policy rate of each env's
    registration, overridden by ``env_kwargs``)."""
    import gymnasium as gym

    total_frames = 0
    per_episode = []
    for env_id in env_ids:
        kwargs = {**gym.spec(env_id).kwargs, **env_kwargs}
        duration = float(kwargs.get("duration") or FALLBACK_DURATION)  # type: ignore[arg-type]
        rate = float(kwargs.get("policy_rate") or 50.0)  # type: ignore[arg-type]
        frames = frames_per_episode(duration, rate)
        per_episode.append(frames)
        total_frames += frames * videos * contenders
    episodes = videos * contenders * len(env_ids)
    shape = (
        str(per_episode[0])
        if len(set(per_episode)) == 1
        else f"{min(per_episode)}-{max(per_episode)}"
    )
    seconds = total_frames * SECONDS_PER_FRAME
    return (
        f"rendering {episodes} episode(s) x {shape} frames, about {seconds:.0f} s "
        f"({1e3 * SECONDS_PER_FRAME:.0f} ms a frame) on top of the evaluation"
    )


def video_path(out_dir: Path, env_id: str, controller: str, episode: int) -> Path:
    """Where the video of an episode goes."""
    return Path(out_dir) / VIDEOS_DIR / env_slug(env_id) / f"{controller}_ep{episode:04d}.mp4"


def write_video(path: Path, frames: Sequence[np.ndarray], fps: float) -> Path:
    """Encode ``frames`` (each (H, W, 3) uint8) as an mp4 at ``fps``, atomically."""
    import imageio_ffmpeg

    if not frames:
        raise ValueError("no frames to write")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    height, width = frames[0].shape[:2]
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.stem}.", suffix=".mp4")
    os.close(fd)
    try:
        writer = imageio_ffmpeg.write_frames(
            tmp, (width, height), fps=fps, macro_block_size=8, quality=7, output_params=["-y"]
        )
        writer.send(None)  # start the encoder
        for frame in frames:
            writer.send(np.ascontiguousarray(frame, dtype=np.uint8))
        writer.close()
        publish(Path(tmp), path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path

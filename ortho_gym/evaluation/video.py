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
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ortho_gym.files import publish

from .results import env_slug

#: Most frames per second of simulated time in a video (policy rates above it are thinned).
MAX_FPS = 50.0
VIDEOS_DIR = "videos"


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

"""Cost of one rendered video frame, for each option of PyBullet's renderer.

Prints milliseconds per frame (median of ``--repeats`` frames) of ``getCameraImage`` on an
env's world after a few policy steps, for:

* the renderer: ``ER_TINY_RENDERER`` (software, headless) against
  ``ER_BULLET_HARDWARE_OPENGL`` (needs an OpenGL context: in DIRECT mode without a display it
  falls back to the software renderer, so its figure is the same; the row says so);
* image size (320×240, 640×480, 1280×960: 2× supersampling of 640×480);
* shadows on/off, the segmentation mask computed or not (``ER_NO_SEGMENTATION_MASK``);
* the 2× supersampled frame reduced to 640×480 by a 2×2 box mean (the anti-aliasing cost);
* the overlay drawn with PIL;
* the full ``env.render()`` of the package (what ``--video`` pays per frame: the default
  ``scale=0.5``, half the size enlarged bilinearly, and the caption), ``world.render`` at
  each scale, and the cost per policy step when only every k-th step is rendered (k = 1, 2,
  5).

Figures, never assertions. Run: ``.venv/bin/python benchmarks/render_cost.py [--env ID]
[--repeats N]``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from collections.abc import Callable

import gymnasium as gym
import numpy as np
import pybullet

import ortho_gym  # noqa: F401
from ortho_gym.evaluation import contact_env
from ortho_gym.sim.render import resample


def median_ms(call: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``call()`` over ``repeats`` calls (ms), after one warm-up call."""
    call()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def camera_call(
    env: gym.Env, width: int, height: int, renderer: int, shadow: int, flags: int
) -> Callable[[], np.ndarray]:
    """A ``getCameraImage`` call on the env's world with the default camera's matrices."""
    world = contact_env(env).world
    client = world._client
    tip = world.tip_position()
    view = client.computeViewMatrixFromYawPitchRoll(
        cameraTargetPosition=tip.tolist(), distance=0.6, yaw=35, pitch=-30, roll=0, upAxisIndex=2
    )
    proj = client.computeProjectionMatrixFOV(
        fov=50, aspect=width / height, nearVal=0.02, farVal=20.0
    )

    def call() -> np.ndarray:
        _, _, rgba, _, _ = client.getCameraImage(
            width,
            height,
            viewMatrix=view,
            projectionMatrix=proj,
            renderer=renderer,
            shadow=shadow,
            flags=flags,
        )
        image = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]
        return np.ascontiguousarray(image)

    return call


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="OrthoGym/PolishSphere-v2")
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    env = gym.make(args.env, render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(10):
        env.step(np.zeros(env.action_space.shape))
    tiny, opengl = pybullet.ER_TINY_RENDERER, pybullet.ER_BULLET_HARDWARE_OPENGL
    no_mask = pybullet.ER_NO_SEGMENTATION_MASK
    rows: list[tuple[str, float]] = []
    for label, args_ in (
        ("tiny 640x480 shadow, mask", (640, 480, tiny, 1, 0)),
        ("tiny 640x480 no shadow, mask", (640, 480, tiny, 0, 0)),
        ("tiny 640x480 no shadow, no mask", (640, 480, tiny, 0, no_mask)),
        ("opengl 640x480 (DIRECT: falls back to tiny)", (640, 480, opengl, 0, no_mask)),
        ("tiny 320x240 no shadow, no mask", (320, 240, tiny, 0, no_mask)),
        ("tiny 1280x960 no shadow, no mask (2x SSAA)", (1280, 960, tiny, 0, no_mask)),
    ):
        rows.append((label, median_ms(camera_call(env, *args_), args.repeats)))
    big = camera_call(env, 1280, 960, tiny, 0, no_mask)()
    rows.append(
        (
            "2x2 box mean 1280x960 -> 640x480",
            median_ms(lambda: resample(big, (640, 480)), args.repeats),
        )
    )
    small = camera_call(env, 320, 240, tiny, 0, no_mask)()
    rows.append(
        (
            "bilinear 320x240 -> 640x480",
            median_ms(lambda: resample(small, (640, 480)), args.repeats),
        )
    )
    inner = contact_env(env)
    rows.append(("env.render() (package, with overlay)", median_ms(env.render, args.repeats)))
    for scale in (0.5, 1.0, 2.0):
        rows.append(
            (
                f"world.render(scale={scale}) (package, no overlay)",
                median_ms(lambda scale=scale: inner.world.render(scale=scale), args.repeats),
            )
        )
    step = median_ms(lambda: env.step(np.zeros(env.action_space.shape)), args.repeats)
    frame = rows[-4][1]
    env.close()
    width = max(len(label) for label, _ in rows)
    print(f"{args.env}: ms per frame (median of {args.repeats})")
    for label, ms in rows:
        print(f"  {label:<{width}}  {ms:8.1f}")
    print(f"  {'env.step() (one policy step)':<{width}}  {step:8.1f}")
    for k in (1, 2, 5):
        print(f"  {f'render every {k}-th step: ms per policy step':<{width}}  {frame / k:8.1f}")


if __name__ == "__main__":
    main()

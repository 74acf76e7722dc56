"""Frames: the projection, the caption, the resampling, the size and dtype."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pybullet
import pytest

import ortho_gym  # noqa: F401
from ortho_gym.evaluation import contact_env
from ortho_gym.sim.render import (
    CAPTION_BOX,
    Overlay,
    caption,
    draw_overlay,
    project,
    raster_size,
    resample,
)

SIZE = (640, 480)
FOV = 50.0


def matrices(target: tuple[float, float, float], distance: float) -> tuple[list, list]:
    """A camera looking straight down the −x axis at ``target`` (z up), and its projection."""
    eye = (target[0] + distance, target[1], target[2])
    view = pybullet.computeViewMatrix(eye, target, (0.0, 0.0, 1.0))
    proj = pybullet.computeProjectionMatrixFOV(FOV, SIZE[0] / SIZE[1], 0.02, 20.0)
    return view, proj


def test_the_target_lands_on_the_centre_and_an_offset_point_where_the_pinhole_says() -> None:
    target, distance = (0.3, -0.1, 0.5), 0.8
    view, proj = matrices(target, distance)
    # the camera looks along −x: world +z is up in the image, world −y is to the right
    dz = 0.05
    points = np.array([target, (target[0], target[1], target[2] + dz), (2.0, 0.0, 0.0)])
    pixels, front = project(points, view, proj, SIZE)
    np.testing.assert_allclose(pixels[0], (320.0, 240.0), atol=1e-6)
    focal = 0.5 * SIZE[1] / math.tan(math.radians(FOV) / 2)  # pixels per unit of tan
    np.testing.assert_allclose(pixels[1], (320.0, 240.0 - focal * dz / distance), atol=1e-6)
    assert front.tolist() == [True, True, False]  # x = 2 m is behind the eye at x = 1.1 m


def test_the_caption_changes_its_corner_and_says_time_force_and_controller() -> None:
    image = np.full((480, 640, 3), 255, dtype=np.uint8)
    view, proj = matrices((0.0, 0.0, 0.0), 1.0)
    bare = Overlay(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(3), np.zeros(3), 0.0)
    assert caption(bare) == ""
    plain = draw_overlay(image, bare, view, proj)  # the tip's dot at the centre, no caption
    np.testing.assert_array_equal(plain[:40, :300], 255)
    told = Overlay(
        bare.desired, bare.traced, bare.tip, bare.force, 0.1,
        time=1.234, normal_force=10.06, desired_force=10.0, controller="hybrid",
    )  # fmt: skip
    assert caption(told) == "t = 1.23 s   f = 10.1 N  f_d = 10.0 N   hybrid"
    drawn = draw_overlay(image, told, view, proj)
    corner = drawn[:40, :300]
    assert np.any(np.all(corner == CAPTION_BOX, axis=-1))  # the box
    assert np.any(np.all(corner == 255, axis=-1))  # the white letters on it
    np.testing.assert_array_equal(drawn[60:], plain[60:])  # the rest is the same
    assert drawn.shape == image.shape and drawn.dtype == np.uint8


def test_resampling_is_a_box_mean_at_half_size_and_keeps_the_dtype() -> None:
    image = np.zeros((4, 6, 3), dtype=np.uint8)
    image[0, 0] = 255  # one lit pixel of the top-left 2x2 block: its mean is 63.75 -> 64
    small = resample(image, (3, 2))
    assert small.shape == (2, 3, 3) and small.dtype == np.uint8
    assert small[0, 0].tolist() == [64, 64, 64] and small[1:, 1:].max() == 0
    large = resample(image, (12, 8))
    assert large.shape == (8, 12, 3) and large.dtype == np.uint8
    assert resample(image, (6, 4)) is image
    assert raster_size(SIZE, 0.5) == (320, 240) and raster_size((1, 1), 0.5) == (1, 1)
    with pytest.raises(ValueError, match=r"render scale 3 is not one of \(0.5, 1.0, 2.0\)"):
        raster_size(SIZE, 3)


def test_a_frame_has_the_asked_size_at_every_scale_and_a_caption() -> None:
    env = gym.make("OrthoGym/PlanarCircle-v2", render_mode="rgb_array", duration=0.2)
    try:
        env.reset(seed=0)
        env.step(np.zeros(env.action_space.shape))
        world = contact_env(env).world
        for scale in (0.5, 1.0):
            frame = world.render(160, 120, scale=scale)
            assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
        with pytest.raises(ValueError, match="render scale"):
            world.render(160, 120, scale=0.25)
        frame = env.render()
        assert frame.shape == (480, 640, 3) and frame.dtype == np.uint8
        assert np.any(np.all(frame[:40, :300] == CAPTION_BOX, axis=-1))
    finally:
        env.close()

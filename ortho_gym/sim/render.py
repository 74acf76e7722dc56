"""Cameras and the overlay drawn on rendered frames (PyBullet's software renderer).

PyBullet's debug lines do not render in DIRECT mode, so the desired path, the traced path
and the force are drawn onto the image after rendering, projected with the same view and
projection matrices the camera used: a point x (world, m) goes to clip coordinates
c = P V [x; 1], to normalised device coordinates c_xyz / c_w, and to the pixel
((ndc_x + 1) W / 2, (1 − ndc_y) H / 2).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray


@dataclass(frozen=True)
class Camera:
    """A view of the scene: yaw and pitch (degrees) about the target, distance (m).

    target: ``"midpoint"`` (between the surface origin and the tool, raised 15 cm: arm and
    workpiece) or ``"tool"`` (the tool tip: the contact up close).
    """

    yaw: float
    pitch: float
    distance: float
    target: str = "midpoint"
    fov: float = 50.0


#: The named views of ``camera=``: ``default`` frames the tool on the surface from above at
#: an angle (the paths and the force arrow readable), ``scene`` the whole arm and workpiece,
#: ``side`` the tool from low on the side (the pressing), ``top`` straight down on the tool
#: (the arm may hide part of the path).
CAMERAS: dict[str, Camera] = {
    "default": Camera(yaw=35.0, pitch=-35.0, distance=0.30, target="tool"),
    "scene": Camera(yaw=50.0, pitch=-25.0, distance=0.0),  # 0: from the scene's size
    "side": Camera(yaw=90.0, pitch=-8.0, distance=0.30, target="tool"),
    "top": Camera(yaw=0.0, pitch=-89.0, distance=0.45, target="tool"),
}


def camera_named(name: str) -> Camera:
    """The camera ``name``; ``ValueError`` listing the valid names otherwise."""
    if not isinstance(name, str) or name not in CAMERAS:
        raise ValueError(f"unknown camera {name!r}; valid cameras: {', '.join(CAMERAS)}")
    return CAMERAS[name]


def project(
    points: NDArray[np.float64],
    view: Sequence[float],
    projection: Sequence[float],
    size: tuple[int, int],
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Pixel coordinates (N, 2) of world points (N, 3), and which lie in front of the camera."""
    v = np.asarray(view, dtype=float).reshape(4, 4).T  # PyBullet's matrices: column-major
    p = np.asarray(projection, dtype=float).reshape(4, 4).T
    homogeneous = np.hstack([np.asarray(points, dtype=float), np.ones((len(points), 1))])
    clip = homogeneous @ (p @ v).T
    front = clip[:, 3] > 1e-9
    w = np.where(front, clip[:, 3], 1.0)
    ndc = clip[:, :3] / w[:, None]
    width, height = size
    pixels = np.column_stack([(ndc[:, 0] + 1.0) * 0.5 * width, (1.0 - ndc[:, 1]) * 0.5 * height])
    return pixels, front


@dataclass(frozen=True)
class Overlay:
    """What to draw on a frame (world frame, m; N).

    desired: the desired tip path (N, 3); traced: the tip positions so far (M, 3); tip: the
    tip now; force: the contact force vector on the tool (drawn from the tip, 1 cm per N/2,
    coloured by the force error); force_error: f − f_d (N).
    """

    desired: NDArray[np.float64]
    traced: NDArray[np.float64]
    tip: NDArray[np.float64]
    force: NDArray[np.float64]
    force_error: float


#: Colours (RGB) of the overlay: desired path, traced path.
DESIRED_COLOUR = (40, 110, 220)
TRACED_COLOUR = (230, 120, 20)
#: Length of the force arrow per newton (m).
ARROW_PER_NEWTON = 0.005


def force_colour(error: float) -> tuple[int, int, int]:
    """Green at Δf = 0, through yellow to red at |Δf| ≥ 2 N."""
    x = min(1.0, abs(float(error)) / 2.0)
    return (int(255 * min(1.0, 2 * x)), int(200 * min(1.0, 2 * (1 - x))), 40)


def draw_overlay(
    image: NDArray[np.uint8],
    overlay: Overlay,
    view: Sequence[float],
    projection: Sequence[float],
) -> NDArray[np.uint8]:
    """``image`` (H, W, 3) with the paths and the force arrow drawn on it (a new array)."""
    from PIL import Image, ImageDraw

    height, width = image.shape[:2]
    canvas = Image.fromarray(np.ascontiguousarray(image))
    draw = ImageDraw.Draw(canvas)
    for points, colour, line in (
        (overlay.desired, DESIRED_COLOUR, 2),
        (overlay.traced, TRACED_COLOUR, 2),
    ):
        if len(points) >= 2:
            pixels, front = project(points, view, projection, (width, height))
            path = [tuple(p) for p, f in zip(pixels.tolist(), front, strict=True) if f]
            if len(path) >= 2:
                draw.line(path, fill=colour, width=line)
    end = overlay.tip + ARROW_PER_NEWTON * np.asarray(overlay.force, dtype=float)
    pixels, front = project(np.vstack([overlay.tip, end]), view, projection, (width, height))
    if front.all():
        draw.line(
            [tuple(pixels[0]), tuple(pixels[1])], fill=force_colour(overlay.force_error), width=4
        )
        x, y = pixels[0]
        draw.ellipse([x - 3, y - 3, x + 3, y + 3], fill=TRACED_COLOUR)
    return np.asarray(canvas, dtype=np.uint8)

"""Cameras and the overlay drawn on rendered frames (PyBullet's software renderer).

PyBullet's debug lines do not render in DIRECT mode, so the desired path, the traced path
and the force are drawn onto the image after rendering, projected with the same view and
projection matrices the camera used: a point x (world, m) goes to clip coordinates
c = P V [x; 1], to normalised device coordinates c_xyz / c_w, and to the pixel
((ndc_x + 1) W / 2, (1 − ndc_y) H / 2).

Cost and anti-aliasing: the software renderer's cost grows with the pixels it fills (about
100 ms for 640×480, 32 ms for 320×240, 15 ms for 160×120 on a 2-core EPYC; see
``benchmarks/render_cost.py``). A frame is rasterised at ``scale`` times the asked size and
resampled to it: ``scale = 0.5`` (the default of :data:`DEFAULT_SCALE`, what videos use)
renders a quarter of the pixels and enlarges bilinearly, which also smooths the staircase
edges; ``scale = 2`` is 2× supersampling reduced by a 2×2 box mean (sharper, four times the
cost, for still pictures). The overlay is drawn afterwards at the asked size.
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


#: The named views of ``camera=``: ``default`` the arm, the tool and the surface from above at
#: an angle (what a video shows), ``scene`` the whole arm and workpiece a little lower,
#: ``tool`` the tool on the surface up close (the paths and the force arrow readable),
#: ``side`` the tool from low on the side (the pressing), ``top`` straight down on the tool
#: (the arm may hide part of the path).
CAMERAS: dict[str, Camera] = {
    "default": Camera(yaw=50.0, pitch=-30.0, distance=0.0),  # 0: from the scene's size
    "scene": Camera(yaw=50.0, pitch=-25.0, distance=0.0),
    "tool": Camera(yaw=35.0, pitch=-35.0, distance=0.30, target="tool"),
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


#: The raster scale of a frame by default (see the module's docstring).
DEFAULT_SCALE = 0.5
#: The scales a frame may be rasterised at: half size (enlarged), native, 2× supersampled.
SCALES = (0.5, 1.0, 2.0)


def raster_size(size: tuple[int, int], scale: float) -> tuple[int, int]:
    """The (width, height) the renderer rasterises for an output ``size`` at ``scale``.

    At least 1 × 1; ``ValueError`` naming the valid scales for another ``scale``.
    """
    if scale not in SCALES:
        raise ValueError(f"render scale {scale!r} is not one of {SCALES}")
    width, height = size
    return max(1, round(width * scale)), max(1, round(height * scale))


def resample(image: NDArray[np.uint8], size: tuple[int, int]) -> NDArray[np.uint8]:
    """``image`` (h, w, 3) uint8 brought to ``size`` = (W, H): unchanged at the same size, a
    2×2 box mean (integer, rounded) at W = w/2 and H = h/2, PIL's bilinear filter otherwise."""
    from PIL import Image

    width, height = size
    h, w = image.shape[:2]
    if (w, h) == (width, height):
        return image
    if (w, h) == (2 * width, 2 * height):
        blocks = image.reshape(height, 2, width, 2, 3).astype(np.uint16)
        total = blocks[:, 0, :, 0] + blocks[:, 0, :, 1] + blocks[:, 1, :, 0] + blocks[:, 1, :, 1]
        return ((total + 2) // 4).astype(np.uint8)
    enlarged = Image.fromarray(np.ascontiguousarray(image)).resize(
        (width, height), Image.Resampling.BILINEAR
    )
    return np.asarray(enlarged, dtype=np.uint8)


@dataclass(frozen=True)
class Overlay:
    """What to draw on a frame (world frame, m; N; s).

    desired: the desired tip path (N, 3); traced: the tip positions so far (M, 3); tip: the
    tip now; force: the contact force vector on the tool (drawn from the tip, 1 cm per N/2,
    coloured by the force error); force_error: f − f_d (N). The caption in the top-left
    corner: time (s since the reset), normal_force f and desired_force f_d (N), the
    controller's name; a field left at None (or "") is left out of it.
    """

    desired: NDArray[np.float64]
    traced: NDArray[np.float64]
    tip: NDArray[np.float64]
    force: NDArray[np.float64]
    force_error: float
    time: float | None = None
    normal_force: float | None = None
    desired_force: float | None = None
    controller: str = ""


#: Colours (RGB) of the overlay: desired path, traced path, the caption's text and box.
DESIRED_COLOUR = (40, 110, 220)
TRACED_COLOUR = (230, 120, 20)
CAPTION_TEXT = (255, 255, 255)
CAPTION_BOX = (20, 20, 20)
#: Length of the force arrow per newton (m).
ARROW_PER_NEWTON = 0.005
#: Height of the caption's letters (px) for a 480-pixel-high frame (scaled with the height).
CAPTION_PX = 16


def force_colour(error: float) -> tuple[int, int, int]:
    """Green at Δf = 0, through yellow to red at |Δf| ≥ 2 N."""
    x = min(1.0, abs(float(error)) / 2.0)
    return (int(255 * min(1.0, 2 * x)), int(200 * min(1.0, 2 * (1 - x))), 40)


def caption(overlay: Overlay) -> str:
    """The caption's text, e.g. ``"t = 1.24 s   f = 10.1 N  f_d = 10.0 N   hybrid"``."""
    parts = []
    if overlay.time is not None:
        parts.append(f"t = {overlay.time:.2f} s")
    if overlay.normal_force is not None:
        force = f"f = {overlay.normal_force:.1f} N"
        if overlay.desired_force is not None:
            force += f"  f_d = {overlay.desired_force:.1f} N"
        parts.append(force)
    if overlay.controller:
        parts.append(overlay.controller)
    return "   ".join(parts)


def _draw_caption(canvas: object, text: str, height: int) -> None:
    """Write ``text`` in white on a dark box in the top-left corner of the PIL ``canvas``."""
    from PIL import ImageDraw, ImageFont

    draw = ImageDraw.Draw(canvas)  # type: ignore[arg-type]
    size = max(8, round(CAPTION_PX * height / 480))
    font = ImageFont.load_default(size=size)
    margin = max(2, size // 3)
    *_, right, bottom = draw.textbbox((2 * margin, 2 * margin), text, font=font)
    draw.rectangle([margin, margin, right + margin, bottom + margin], fill=CAPTION_BOX)
    draw.text((2 * margin, 2 * margin), text, fill=CAPTION_TEXT, font=font)


def draw_overlay(
    image: NDArray[np.uint8],
    overlay: Overlay,
    view: Sequence[float],
    projection: Sequence[float],
) -> NDArray[np.uint8]:
    """``image`` (H, W, 3) with the paths, the force arrow and the caption (a new array)."""
    from PIL import Image, ImageDraw

    height, width = image.shape[:2]
    canvas = Image.fromarray(np.ascontiguousarray(image))
    draw = ImageDraw.Draw(canvas)
    line = max(1, round(2 * height / 480))
    for points, colour in ((overlay.desired, DESIRED_COLOUR), (overlay.traced, TRACED_COLOUR)):
        if len(points) >= 2:
            pixels, front = project(points, view, projection, (width, height))
            path = [tuple(p) for p, f in zip(pixels.tolist(), front, strict=True) if f]
            if len(path) >= 2:
                draw.line(path, fill=colour, width=line, joint="curve")
    end = overlay.tip + ARROW_PER_NEWTON * np.asarray(overlay.force, dtype=float)
    pixels, front = project(np.vstack([overlay.tip, end]), view, projection, (width, height))
    if front.all():
        draw.line(
            [tuple(pixels[0]), tuple(pixels[1])],
            fill=force_colour(overlay.force_error),
            width=2 * line,
        )
        x, y = pixels[0]
        r = 1.5 * line
        draw.ellipse([x - r, y - r, x + r, y + r], fill=TRACED_COLOUR)
    text = caption(overlay)
    if text:
        _draw_caption(canvas, text, height)
    return np.asarray(canvas, dtype=np.uint8)

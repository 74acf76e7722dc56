"""From env arguments to a :class:`~ortho_gym.reference.task.TaskSpec`: names, defaults, placement.

Named surfaces are placed in the robot's workspace by :func:`place_surface`: the chart origin
(u, v) = (0, 0) of the surface goes to the contact point under the tool tip at the robot's home
posture, with the surface normal there along ``normal`` and the chart's u direction along
``u_direction``. A ``Surface`` object passed by the user is used where it is.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from ortho_gym.reference.force import ConstantForce, ForceProfile, make_force
from ortho_gym.reference.paths import Path2D, make_path
from ortho_gym.reference.task import TaskSpec
from ortho_gym.reference.timing import SmoothTrapezoid
from ortho_gym.robot.spec import RobotSpec, make_robot_spec
from ortho_gym.surfaces.base import Pose, Surface
from ortho_gym.surfaces.registry import make_surface

from .placement import Placement

#: What a task argument may be: a registered name, an object, or (force) a number of newtons.
TaskChoice = str | float | RobotSpec | Surface | Path2D | ForceProfile

#: Default task length (s) when ``duration`` is not given.
DEFAULT_DURATION = 8.0
#: Speed ramp at the start and end of every default time scaling (s).
DEFAULT_RAMP = 1.0


def _unit(v: np.ndarray, name: str) -> np.ndarray:
    norm = float(np.linalg.norm(v))
    if not norm > 1e-12:
        raise ValueError(f"{name} must be a non-zero vector, got {v.tolist()}")
    return v / norm


def place_surface(surface: Surface, point: np.ndarray, placement: Placement) -> Surface:
    """``surface`` moved so that its chart origin is at ``point`` with the given orientation."""
    base = surface.with_pose(Pose())
    c0 = np.asarray(base.chart(0.0, 0.0), dtype=float)
    n0 = _unit(np.asarray(base.grad(c0), dtype=float), "surface normal")
    h = 1e-6
    t0 = (np.asarray(base.chart(h, 0.0)) - np.asarray(base.chart(-h, 0.0))) / (2 * h)
    t0 = _unit(t0 - n0 * (t0 @ n0), "chart u direction")
    n1 = _unit(np.asarray(placement.normal, dtype=float), "placement normal")
    t1 = np.asarray(placement.u_direction, dtype=float)
    t1 = _unit(t1 - n1 * (t1 @ n1), "placement u_direction (orthogonal to the normal)")
    frame0 = np.column_stack([t0, np.cross(n0, t0), n0])
    frame1 = np.column_stack([t1, np.cross(n1, t1), n1])
    rotation = frame1 @ frame0.T
    position = np.asarray(point, dtype=float) + np.asarray(placement.shift) - rotation @ c0
    quat = Rotation.from_matrix(rotation).as_quat()  # x, y, z, w
    return surface.with_pose(
        Pose(tuple(float(v) for v in position), tuple(float(v) for v in quat))  # type: ignore[arg-type]
    )


#: Default placement of each named surface (any robot): normal up, u along +x.
DEFAULT_PLACEMENT = Placement()

#: Default path per named surface, for ``Contact-v2`` when ``path`` is not given.
DEFAULT_PATHS: dict[str, str] = {
    "plane": "raster",
    "sphere": "spiral",
    "cylinder": "lissajous",
    "panel": "lissajous",
}


def resolve_robot(robot: object) -> RobotSpec:
    if isinstance(robot, RobotSpec):
        return robot
    if isinstance(robot, str):
        return make_robot_spec(robot)
    raise ValueError(f"robot must be a robot name or a RobotSpec, got {type(robot).__name__}")


def place_under_home_tip(surface: Surface, robot: RobotSpec, placement: Placement) -> Surface:
    """``surface`` placed so that its chart origin touches the tool tip at the home posture."""
    from ortho_gym.robot.model import RobotModel

    model = RobotModel(robot)
    tip = model.tip_position(model.home)
    normal = np.asarray(placement.normal, dtype=float)
    normal = normal / np.linalg.norm(normal)
    return place_surface(surface, tip - robot.tool_radius * normal, placement)


def resolve_surface(
    surface: object, robot: RobotSpec, surface_pose: Pose | None, placement: Placement | None
) -> Surface:
    """A surface name or object, placed (see the module docstring).

    A name is placed under the home tip with ``placement`` (default: normal up), or put at
    ``surface_pose``. An object is used where it is, unless ``placement`` is given.
    """
    if surface_pose is not None and placement is not None:
        raise ValueError("give surface_pose or placement, not both")
    if isinstance(surface, str):
        named = make_surface(surface)
        if surface_pose is not None:
            return named.with_pose(surface_pose)
        return place_under_home_tip(named, robot, placement or DEFAULT_PLACEMENT)
    if not isinstance(surface, Surface):
        raise ValueError(
            f"surface must be a surface name or an object following the Surface protocol, "
            f"got {type(surface).__name__}"
        )
    if surface_pose is not None:
        return surface.with_pose(surface_pose)
    if placement is not None:
        return place_under_home_tip(surface, robot, placement)
    return surface


def resolve_path(path: object) -> Path2D:
    if isinstance(path, str):
        return make_path(path)
    if hasattr(path, "evaluate") and hasattr(path, "length"):
        return path  # type: ignore[return-value]
    raise ValueError(f"path must be a path name or a Path2D, got {type(path).__name__}")


def resolve_force(force: object) -> ForceProfile:
    if isinstance(force, bool):
        raise ValueError(f"force must be a number of newtons, a name or a profile, got {force!r}")
    if isinstance(force, int | float):
        if not (np.isfinite(force) and force > 0):
            raise ValueError(f"force must be > 0 N, got {force!r}")
        return ConstantForce(value=float(force))
    if isinstance(force, str):
        return make_force(force)
    if hasattr(force, "evaluate"):
        return force  # type: ignore[return-value]
    raise ValueError(
        f"force must be a number of newtons, a force-profile name or a profile, "
        f"got {type(force).__name__}"
    )


def resolve_task(
    robot: object,
    surface: object,
    path: object,
    force: object,
    duration: float | None,
    surface_pose: Pose | None,
    time_step: float,
    placement: Placement | None = None,
) -> TaskSpec:
    """The :class:`TaskSpec` the env arguments describe (validated, with defaults)."""
    spec = resolve_robot(robot)
    if path is None:
        if not isinstance(surface, str):
            raise ValueError("path must be given when surface is a Surface object")
        path = DEFAULT_PATHS.get(surface, "circle")
    path_obj = resolve_path(path)
    force_obj = resolve_force(force)
    surface_obj = resolve_surface(surface, spec, surface_pose, placement)
    total = DEFAULT_DURATION if duration is None else float(duration)
    if not (np.isfinite(total) and total >= 2 * 0.1):
        raise ValueError(f"duration must be a number of seconds ≥ 0.2, got {duration!r}")
    ramp = min(DEFAULT_RAMP, 0.25 * total)
    return TaskSpec(
        robot=spec,
        surface=surface_obj,
        path=path_obj,
        timing=SmoothTrapezoid(duration=total, ramp_time=ramp),
        force=force_obj,
        time_step=float(time_step),
    )

"""References stay on the tip-centre surface, for every path type, surface and robot."""

from __future__ import annotations

import numpy as np
import pytest

from ortho_gym.constraint import normal_row
from ortho_gym.envs.tasks import Placement, place_under_home_tip
from ortho_gym.reference.force import ConstantForce, PenForce
from ortho_gym.reference.paths import PolylinePath, make_path
from ortho_gym.reference.task import (
    TaskSpec,
    build_reference,
    cached_reference_count,
    clear_reference_cache,
)
from ortho_gym.reference.text import TextPath
from ortho_gym.reference.timing import SmoothTrapezoid
from ortho_gym.robot.model import RobotModel
from ortho_gym.robot.spec import make_robot_spec
from ortho_gym.surfaces.registry import make_surface

SPATIAL_PATHS = ("circle", "raster", "spiral", "lissajous", "text")
SURFACES = ("plane", "sphere", "cylinder", "panel")
#: The planar arm's paths run along the chart's u axis, which the placement puts in its plane.
PLANAR_LINE = PolylinePath(points=((-0.05, 0.0), (0.05, 0.0)))

_MODELS: dict[str, RobotModel] = {}


def _model(robot: str) -> RobotModel:
    if robot not in _MODELS:
        _MODELS[robot] = RobotModel(make_robot_spec(robot))
    return _MODELS[robot]


def _task(robot: str, surface: str, path: object, duration: float = 2.0) -> TaskSpec:
    spec = make_robot_spec(robot)
    placed = place_under_home_tip(make_surface(surface), spec, Placement())
    force = PenForce() if isinstance(path, TextPath) else ConstantForce(value=10.0)
    return TaskSpec(
        robot=spec,
        surface=placed,
        path=path,  # type: ignore[arg-type]
        timing=SmoothTrapezoid(duration=duration, ramp_time=0.4),
        force=force,
    )


def _check_on_surface(task: TaskSpec) -> None:
    model = _model(task.robot.name)  # type: ignore[attr-defined]
    reference = build_reference(task, model, use_cache=False)
    tip_surface = task.surface.offset(model.tool_radius)
    worst_phi = 0.0
    worst_normal_velocity = 0.0
    for k in range(0, reference.n_ticks, 7):
        q, dq = reference.q[k], reference.dq[k]
        x = model.tip_position(q)
        worst_phi = max(worst_phi, abs(tip_surface.phi(x)))
        normal, _ = normal_row(tip_surface.grad(x), model.tip_jacobian(q))
        worst_normal_velocity = max(worst_normal_velocity, abs(normal @ dq))
        np.testing.assert_allclose(x, reference.position[k], atol=1e-9)
    assert worst_phi < 1e-6, f"|φ(x(q_d))| = {worst_phi:.2e} m"
    # ẋ_d is tangent to the surface up to its finite-difference error
    assert worst_normal_velocity < 1e-6, f"|J_φ q̇_d| = {worst_normal_velocity:.2e} rad/s"
    # q̈_d is the derivative of q̇_d
    fd = np.gradient(reference.dq, reference.time_step, axis=0)
    np.testing.assert_allclose(reference.ddq[2:-2], fd[2:-2], atol=1e-6)
    assert reference.force[0] == 0.0 and reference.impulse[0] == 0.0
    assert np.all(reference.joint_force >= 0)


@pytest.mark.parametrize("surface", SURFACES)
@pytest.mark.parametrize("path", SPATIAL_PATHS)
@pytest.mark.parametrize("robot", ["iiwa7", "panda"])
def test_reference_stays_on_the_surface(robot: str, path: str, surface: str) -> None:
    _check_on_surface(_task(robot, surface, make_path(path)))


@pytest.mark.parametrize("surface", SURFACES)
def test_planar_reference_stays_on_the_surface(surface: str) -> None:
    _check_on_surface(_task("planar2", surface, PLANAR_LINE))


def test_same_task_is_not_recomputed() -> None:
    clear_reference_cache()
    task = _task("planar2", "cylinder", PLANAR_LINE, duration=1.0)
    first = build_reference(task, _model("planar2"))
    assert cached_reference_count() == 1
    again = build_reference(task, _model("planar2"))
    assert again is first
    equal_task = _task("planar2", "cylinder", PLANAR_LINE, duration=1.0)
    assert build_reference(equal_task, _model("planar2")) is first


def test_disk_cache_round_trip(tmp_path, monkeypatch) -> None:
    monkeypatch.setenv("ORTHO_GYM_CACHE", str(tmp_path))
    clear_reference_cache()
    task = _task("planar2", "plane", PLANAR_LINE, duration=1.0)
    built = build_reference(task, _model("planar2"))
    assert len(list((tmp_path / "references").glob("*.npz"))) == 1
    clear_reference_cache()
    loaded = build_reference(task, _model("planar2"))
    assert loaded is not built
    for name, value in built.arrays().items():
        np.testing.assert_array_equal(value, loaded.arrays()[name])


def test_unreachable_path_is_a_clear_error() -> None:
    task = _task("planar2", "plane", PolylinePath(points=((0.0, 0.0), (3.0, 0.0))))
    with pytest.raises(ValueError, match=r"not reached|singular|limits"):
        build_reference(task, _model("planar2"), use_cache=False)

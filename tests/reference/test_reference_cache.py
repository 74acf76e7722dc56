"""The reference caches: keyed by content, self-healing, bounded, and avoidable."""

from __future__ import annotations

import importlib.util
import logging
import sys
from pathlib import Path

import numpy as np
import pytest

from ortho_gym.envs.tasks import Placement, place_under_home_tip
from ortho_gym.reference import task as task_module
from ortho_gym.reference.force import ConstantForce
from ortho_gym.reference.paths import PolylinePath
from ortho_gym.reference.task import (
    TaskSpec,
    build_reference,
    cached_reference_count,
    clear_reference_cache,
)
from ortho_gym.reference.timing import SmoothTrapezoid
from ortho_gym.robot.model import RobotModel
from ortho_gym.robot.spec import _PLANAR2_URDF, make_robot_spec, robot_from_urdf
from ortho_gym.surfaces.registry import make_surface

LINE = PolylinePath(points=((-0.03, 0.0), (0.03, 0.0)))


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("ORTHO_GYM_CACHE", str(tmp_path / "cache"))
    clear_reference_cache()
    yield tmp_path / "cache" / "references"
    clear_reference_cache()


def _user_robot(path: Path, forearm: float):
    """planar2 written to a user's file, with the elbow→tip link ``forearm`` m long."""
    path.write_text(_PLANAR2_URDF.replace('<origin xyz="0.5 0 0"', f'<origin xyz="{forearm} 0 0"'))
    return robot_from_urdf(
        path, tool_link="link2", tool_offset=(0.42, 0.0, 0.0), tool_radius=0.02, home=(-0.4, 1.4)
    )


def _task(robot, surface, duration: float = 1.0) -> TaskSpec:
    return TaskSpec(
        robot=robot,
        surface=surface,
        path=LINE,
        timing=SmoothTrapezoid(duration=duration, ramp_time=0.25),
        force=ConstantForce(value=10.0),
    )


def _tip_error(task: TaskSpec, reference) -> float:
    """|x(q_d(0)) − x_d(0)| (m) under the task's *current* robot."""
    model = RobotModel(task.robot)  # type: ignore[arg-type]
    return float(np.linalg.norm(model.tip_position(reference.q[0]) - reference.position[0]))


@pytest.mark.parametrize("through_disk", [False, True])
def test_editing_a_user_urdf_is_never_served_a_stale_reference(
    cache: Path, tmp_path: Path, through_disk: bool
) -> None:
    urdf = tmp_path / "arm.urdf"
    before = _user_robot(urdf, 0.5)
    surface = place_under_home_tip(make_surface("plane"), before, Placement())
    first = build_reference(_task(before, surface))
    assert _tip_error(_task(before, surface), first) < 1e-9
    if through_disk:
        clear_reference_cache()  # a new process: only the disk cache is left
    after = _user_robot(urdf, 0.55)  # the upper arm 5 cm longer; every field of the spec equal
    assert after == before
    task = _task(after, surface)
    second = build_reference(task)
    # before the fix: the old q_d, whose tip is ~50 mm from x_d(0) on the edited arm
    assert _tip_error(task, second) < 1e-9


def test_editing_a_mesh_the_urdf_names_changes_the_key(cache: Path, tmp_path: Path) -> None:
    mesh = tmp_path / "forearm.obj"
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    urdf = tmp_path / "arm.urdf"
    text = _PLANAR2_URDF.replace(
        '<geometry><box size="0.4 0.03 0.03"/></geometry>',
        f'<geometry><mesh filename="{mesh.name}"/></geometry>',
        1,
    )
    urdf.write_text(text)
    robot = robot_from_urdf(urdf, tool_link="link2", tool_offset=(0.42, 0.0, 0.0), home=(-0.4, 1.4))
    surface = place_under_home_tip(make_surface("plane"), robot, Placement())
    key = task_module.task_content_key(_task(robot, surface))
    assert key == task_module.task_content_key(_task(robot, surface))
    mesh.write_text("v 0 0 0\nv 2 0 0\nv 0 2 0\nf 1 2 3\n")
    assert task_module.task_content_key(_task(robot, surface)) != key


_USER_SURFACE = '''
from dataclasses import dataclass
import numpy as np
from ortho_gym.surfaces.primitives import Plane


@dataclass(frozen=True)
class ShiftedPlane(Plane):
    """A plane whose chart origin is shifted along local x."""

    def _chart_local(self, u, v):
        return np.array([u + SHIFT, v, 0.0])

    def offset(self, distance):
        return ShiftedPlane(
            pose=self.pose.compose(type(self.pose)((0.0, 0.0, distance))),
            half_size=self.half_size,
            thickness=self.thickness,
        )
'''


def _user_surface_class(tmp_path: Path, shift: float, name: str) -> type:
    path = tmp_path / f"{name}.py"
    path.write_text(_USER_SURFACE.replace("SHIFT", repr(shift)))
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    sys.modules[name] = module
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    return module.ShiftedPlane


def test_editing_a_user_surface_class_is_never_served_a_stale_reference(
    cache: Path, tmp_path: Path
) -> None:
    robot = make_robot_spec("planar2")
    pose = place_under_home_tip(make_surface("plane"), robot, Placement()).pose
    before = _user_surface_class(tmp_path, 0.0, "user_surface")(pose=pose)
    build_reference(_task(robot, before))
    clear_reference_cache()
    # the same module, class name and repr, its chart edited by 2 cm (the user's next session)
    after = _user_surface_class(tmp_path, 0.02, "user_surface")(pose=pose)
    assert repr(after) == repr(before)
    reference = build_reference(_task(robot, after))
    x0 = after.offset(robot.tool_radius).chart(-0.03, 0.0)
    # before the fix: x_d(0) of the old chart, 20 mm away
    np.testing.assert_allclose(reference.position[0], x0, atol=1e-9)


def test_a_user_cache_key_is_used_and_a_class_without_source_is_not_cached_on_disk(
    cache: Path,
) -> None:
    robot = make_robot_spec("planar2")
    pose = place_under_home_tip(make_surface("plane"), robot, Placement()).pose
    namespace: dict[str, object] = {"__name__": "an_interactive_session"}
    exec(_USER_SURFACE.replace("SHIFT", "0.0"), namespace)  # no source file to read
    nameless = namespace["ShiftedPlane"](pose=pose)  # type: ignore[operator]
    assert task_module.task_content_key(_task(robot, nameless)) is None
    build_reference(_task(robot, nameless))
    assert not list(cache.glob("*.npz"))

    class Keyed(namespace["ShiftedPlane"]):  # type: ignore[misc, valid-type]
        def cache_key(self) -> str:
            return "shifted plane, version 1"

    keyed = Keyed(pose=pose)
    assert task_module.task_content_key(_task(robot, keyed)) is not None
    build_reference(_task(robot, keyed))
    assert len(list(cache.glob("*.npz"))) == 1


@pytest.mark.parametrize("damage", ["garbage", "truncated", "wrong_shape"])
def test_a_corrupted_cache_file_is_discarded_recomputed_and_logged_once(
    cache: Path, damage: str, caplog: pytest.LogCaptureFixture
) -> None:
    robot = make_robot_spec("planar2")
    surface = place_under_home_tip(make_surface("plane"), robot, Placement())
    task = _task(robot, surface)
    good = build_reference(task)
    (file,) = cache.glob("*.npz")
    if damage == "garbage":
        file.write_bytes(b"not a zip file")
    elif damage == "truncated":
        file.write_bytes(file.read_bytes()[:200])
    else:
        np.savez(file, **{**good.arrays(), "q": good.q[:10]})
    for _ in range(2):
        clear_reference_cache()
        with caplog.at_level(logging.WARNING, logger="ortho_gym.reference.task"):
            again = build_reference(task)
        np.testing.assert_array_equal(again.q, good.q)
    warnings = [r for r in caplog.records if "reference cache" in r.getMessage()]
    assert len(warnings) == 1 and str(file) in warnings[0].getMessage()
    # the entry was rewritten whole: a fresh process reads it
    clear_reference_cache()
    np.testing.assert_array_equal(build_reference(task).q, good.q)


def test_both_caches_are_bounded(cache: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    robot = make_robot_spec("planar2")
    surface = place_under_home_tip(make_surface("plane"), robot, Placement())
    # one 1 s planar2 reference is 1001 ticks × 25 floats ≈ 0.2 MB (measured 200 kB)
    monkeypatch.setenv("ORTHO_GYM_CACHE_MEMORY_MB", "0.5")
    monkeypatch.setenv("ORTHO_GYM_CACHE_DISK_MB", "0.7")
    tasks = [_task(robot, surface, duration=1.0 + 0.01 * k) for k in range(8)]
    for task in tasks:
        build_reference(task)
        assert task_module.cached_reference_bytes() <= 0.5e6
        assert sum(f.stat().st_size for f in cache.glob("*.npz")) <= 0.7e6
    assert 1 <= cached_reference_count() < len(tasks)
    # the most recent entries are kept (least recently used evicted first)
    assert build_reference(tasks[-1]) is build_reference(tasks[-1])
    monkeypatch.setenv("ORTHO_GYM_CACHE_MEMORY_MB", "lots")
    with pytest.raises(ValueError, match="ORTHO_GYM_CACHE_MEMORY_MB"):
        build_reference(tasks[0])


def test_use_cache_false_at_make_touches_no_cache(cache: Path) -> None:
    import gymnasium as gym

    import ortho_gym  # noqa: F401  (registers the ids)

    env = gym.make("OrthoGym/PlanarCircle-v2", duration=0.5, use_cache=False)
    env.close()
    assert cached_reference_count() == 0
    assert not cache.exists() or not list(cache.glob("*.npz"))
    env = gym.make("OrthoGym/PlanarCircle-v2", duration=0.5)
    env.close()
    assert cached_reference_count() == 1 and len(list(cache.glob("*.npz"))) == 1

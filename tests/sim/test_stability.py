"""Plant stability at make time, the velocity clamp as a failure, URDF inertials validated."""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import ortho_gym  # noqa: F401  (registers the ids)
from ortho_gym.robot.spec import _PLANAR2_URDF, robot_from_urdf

#: A light wrist on planar2's forearm: it spins about the forearm's axis, through the tip.
_WRIST = """
  <joint name="wrist" type="continuous">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.4 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
  </joint>
  <link name="link3">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.05"/>
      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{iyy}" iyz="0" izz="1e-4"/>
    </inertial>
  </link>
</robot>"""


def _wrist_robot(tmp_path: Path, damping: float, ixx: str = "1e-5", iyy: str = "1e-4"):
    urdf = tmp_path / "wrist.urdf"
    urdf.write_text(_PLANAR2_URDF.replace("</robot>", _WRIST.format(ixx=ixx, iyy=iyy)))
    return robot_from_urdf(
        urdf,
        tool_link="link3",
        tool_offset=(0.02, 0.0, 0.0),
        tool_radius=0.02,
        joint_damping=damping,
        home=(-0.4, 1.4, 0.0),
        name="wrist_arm",
    )


def _make(robot, **kwargs) -> gym.Env:
    from ortho_gym.reference.paths import PolylinePath

    args = {"duration": 1.0, "settle_time": 0.1, **kwargs}
    path = PolylinePath(points=((-0.03, 0.0), (0.03, 0.0)))
    return gym.make("OrthoGym/Contact-v2", robot=robot, surface="plane", path=path, **args)


def test_a_damped_light_wrist_is_refused_at_make_time(tmp_path: Path) -> None:
    # B₀Δt/H_jj = 0.5·1e-3/(1e-5 + 0.4·0.1·0.02²) ≈ 19 (the wrist: ≈ 6)
    with pytest.raises(ValueError, match=r"joint 'wrist'.*time_step ≤") as caught:
        _make(_wrist_robot(tmp_path, 0.5)).close()
    assert "numerically unstable at time_step=0.001" in str(caught.value)
    # the same arm without damping, or at a small enough tick, is accepted
    _make(_wrist_robot(tmp_path, 0.0)).close()
    _make(_wrist_robot(tmp_path, 0.5), time_step=2e-5, policy_rate=50.0, duration=0.2).close()


def test_a_joint_at_the_velocity_clamp_ends_the_episode(tmp_path: Path) -> None:
    # 5 N·m on a 2.6e-5 kg·m² wrist: the clamp (100 rad/s) is reached within one policy step;
    # the spin leaves the tip where it is, so nothing else fails (before the fix: no failure)
    env = _make(_wrist_robot(tmp_path, 0.0), action_scale=(1.0, 1.0, 5.0), randomize=False)
    try:
        env.reset(seed=0)
        done, info, steps = False, {}, 0
        while not done:
            _, _, terminated, truncated, info = env.step(np.array([0.0, 0.0, 1.0]))
            done, steps = terminated or truncated, steps + 1
        assert info["metrics"]["failure"] == "velocity_limit"
        assert steps <= 2
    finally:
        env.close()


@pytest.mark.parametrize(
    ("ixx", "iyy", "mass", "match"),
    [
        ("1e-5", "1e-4", "0.0", "'link3'.*moved by joint 'wrist', has no mass"),
        ("1e-5", "1e-4", "-0.05", "'link3'.*mass -0.05"),
        ("1e-5", "-1e-4", "0.05", "'link3'.*not positive definite"),
        ("1e-5", "1e-5", "0.05", "'link3'.*triangle inequality"),
    ],
)
def test_bad_inertials_are_refused_naming_the_link(
    tmp_path: Path, ixx: str, iyy: str, mass: str, match: str
) -> None:
    urdf = tmp_path / "bad.urdf"
    text = _PLANAR2_URDF.replace("</robot>", _WRIST.format(ixx=ixx, iyy=iyy))
    urdf.write_text(text.replace('<mass value="0.05"/>', f'<mass value="{mass}"/>'))
    with pytest.raises(ValueError, match=match):
        robot_from_urdf(urdf, tool_link="link3", tool_offset=(0.02, 0.0, 0.0))


def test_a_urdf_with_a_missing_mesh_names_the_users_file(tmp_path: Path) -> None:
    urdf = tmp_path / "arm.urdf"
    head, tail = _PLANAR2_URDF.rsplit('<box size="0.4 0.03 0.03"/>', 1)  # link2's collision
    urdf.write_text(head + '<mesh filename="meshes/gone.stl"/>' + tail)
    assert "gone.stl" in urdf.read_text()
    robot = robot_from_urdf(urdf, tool_link="link2", tool_offset=(0.42, 0.0, 0.0), home=(-0.4, 1.4))
    # before the fix: "Cannot load URDF file" naming the generated file in the cache
    with pytest.raises(ValueError, match=rf"cannot load the URDF file '{urdf}'.*gone\.stl"):
        _make(robot).close()


def test_the_check_is_on_the_plant_with_its_inertia_scaling(tmp_path: Path) -> None:
    # planar2's own ratio is 0.012 (measured); a plant with 1/200 of its inertias has 2.4
    with pytest.raises(ValueError, match="numerically unstable"):
        gym.make("OrthoGym/PlanarCircle-v2", inertia_scale=0.005, duration=0.5).close()
    gym.make("OrthoGym/PlanarCircle-v2", inertia_scale=0.5, duration=0.5).close()

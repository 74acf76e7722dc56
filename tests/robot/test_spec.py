"""Robot specs: named robots, the generated URDF, validation of user URDFs."""

from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from ortho_gym.robot import (
    ROBOT_NAMES,
    TOOL_JOINT,
    TOOL_LINK,
    RobotModel,
    RobotSpec,
    make_robot_spec,
    robot_from_urdf,
)

_LINK = """
  <link name="{name}">
    <inertial>
      <origin xyz="{com} 0 0" rpy="0 0 0"/>
      <mass value="{mass}"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/>
    </inertial>
    <visual><geometry><mesh filename="meshes/{name}.obj"/></geometry></visual>
  </link>"""
_JOINT = """
  <joint name="{name}" type="{kind}">
    <parent link="{parent}"/>
    <child link="{child}"/>
    <origin xyz="{x} 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    {limit}
  </joint>"""
_LIMIT = '<limit lower="-2" upper="2" effort="50" velocity="3"/>'


def _three_link_urdf(kinds: tuple[str, str, str] = ("revolute", "continuous", "revolute")) -> str:
    parts = ['<?xml version="1.0"?>\n<robot name="three">']
    parts.append(_LINK.format(name="base", com=0.0, mass=1.0))
    for k in range(1, 4):
        parts.append(_LINK.format(name=f"l{k}", com=0.15, mass=1.0 / k))
        parent = "base" if k == 1 else f"l{k - 1}"
        limit = "" if kinds[k - 1] == "continuous" else _LIMIT
        parts.append(
            _JOINT.format(
                name=f"j{k}",
                kind=kinds[k - 1],
                parent=parent,
                child=f"l{k}",
                x=0.0 if k == 1 else 0.3,
                limit=limit,
            )
        )
    parts.append("</robot>\n")
    return "".join(parts)


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    return tmp_path / "cache" / "ortho_gym" / "urdf"


@pytest.fixture
def three_link(tmp_path: Path) -> Path:
    path = tmp_path / "robots" / "three.urdf"
    path.parent.mkdir()
    path.write_text(_three_link_urdf())
    return path


# ------------------------------------------------------------------ named robots


def test_named_robots() -> None:
    assert ROBOT_NAMES == ("planar2", "iiwa7", "panda")
    expected_n = {"planar2": 2, "iiwa7": 7, "panda": 7}
    for name in ROBOT_NAMES:
        spec = make_robot_spec(name)
        assert isinstance(spec, RobotSpec) and spec.name == name
        assert len(spec.joint_names()) == expected_n[name]
        assert len(spec.home_vector()) == expected_n[name]
        assert spec.damping_vector() == (0.5,) * expected_n[name]


def test_unknown_robot_lists_the_choices() -> None:
    with pytest.raises(ValueError, match=r"'ur5'.*planar2, iiwa7, panda"):
        make_robot_spec("ur5")


def test_planar2_moves_in_the_xz_plane(cache: Path) -> None:
    model = RobotModel(make_robot_spec("planar2"))
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 2)
        assert abs(model.tip_position(q)[1]) < 1e-12
        np.testing.assert_allclose(model.tip_jacobian(q)[1], 0.0, atol=1e-12)
    x = model.tip_position(model.home)
    assert x[0] > 0.5 and x[2] < 0.5  # in front of and below the shoulder at z = 0.5


# ------------------------------------------------------------------ generated URDF


def test_build_urdf_is_cached_by_content(cache: Path) -> None:
    spec = make_robot_spec("iiwa7")
    path = spec.build_urdf()
    assert path.parent == cache and path.name.startswith("iiwa7-")
    stamp = path.stat().st_mtime_ns
    assert spec.build_urdf() == path
    assert path.stat().st_mtime_ns == stamp  # not rewritten
    assert [p.name for p in cache.iterdir()] == [path.name]  # no temporary file left
    other = RobotSpec(
        name="iiwa7",
        urdf=spec.urdf,
        tool_link=spec.tool_link,
        tool_offset=spec.tool_offset,
        tool_radius=0.02,
        joint_damping=spec.joint_damping,
        home=spec.home,
    )
    assert other.build_urdf() != path


def test_generated_urdf_contents(cache: Path) -> None:
    spec = make_robot_spec("panda")
    root = ET.parse(spec.build_urdf()).getroot()
    joints = {j.get("name"): j for j in root.findall("joint")}
    tool = joints[TOOL_JOINT]
    assert tool.get("type") == "fixed"
    assert tool.find("parent").get("link") == "panda_hand"
    assert [float(v) for v in tool.find("origin").get("xyz").split()] == [0.0, 0.0, 0.135]
    tip = next(link for link in root.findall("link") if link.get("name") == TOOL_LINK)
    assert float(tip.find("collision/geometry/sphere").get("radius")) == 0.01
    assert float(tip.find("inertial/mass").get("value")) == 0.1
    # locked fingers: fixed joints moved 0.02 m along their axes
    for name, sign in (("panda_finger_joint1", 1.0), ("panda_finger_joint2", -1.0)):
        finger = joints[name]
        assert finger.get("type") == "fixed" and finger.find("mimic") is None
        xyz = [float(v) for v in finger.find("origin").get("xyz").split()]
        np.testing.assert_allclose(xyz, [0.0, sign * 0.02, 0.0584])
    movable = [j for j in root.findall("joint") if j.get("type") != "fixed"]
    assert tuple(j.get("name") for j in movable) == spec.joint_names()
    for joint in movable:
        assert float(joint.find("dynamics").get("damping")) == 0.5
    for mesh in root.iter("mesh"):
        filename = mesh.get("filename", "")
        assert os.path.isabs(filename) and os.path.isfile(filename), filename


def test_per_joint_damping(cache: Path) -> None:
    spec = RobotSpec(
        name="p2",
        urdf=make_robot_spec("planar2").urdf,
        tool_link="link2",
        tool_offset=(0.4, 0.0, 0.0),
        joint_damping=(0.1, 0.2),
    )
    assert RobotModel(spec).damping.tolist() == [0.1, 0.2]
    assert spec.home_vector() == (0.0, 0.0)


# ------------------------------------------------------------------ user URDFs


def test_robot_from_urdf_three_links(cache: Path, three_link: Path) -> None:
    spec = robot_from_urdf(
        three_link,
        tool_link="l3",
        tool_offset=(0.25, 0.0, 0.0),
        joint_damping=0.2,
        home=(0.1, 0.2, 0.3),
        name="three",
    )
    assert spec.joint_names() == ("j1", "j2", "j3")
    model = RobotModel(spec)
    assert model.n == 3 and model.parameters().shape == (33,)
    # the continuous joint became revolute with a wide range
    assert model.lower[1] <= -100.0 and model.upper[1] >= 100.0
    np.testing.assert_allclose(model.damping, 0.2)
    np.testing.assert_allclose(model.home, [0.1, 0.2, 0.3])
    x = model.tip_position(np.zeros(3))
    np.testing.assert_allclose(x, [0.85, 0.0, 0.0], atol=1e-12)
    # relative mesh paths were made absolute against the URDF's directory
    root = ET.parse(spec.build_urdf()).getroot()
    mesh = next(root.iter("mesh")).get("filename", "")
    assert mesh == str((three_link.parent / "meshes" / "base.obj").resolve())
    q, dq, dq_r, ddq_r = (np.full(3, v) for v in (0.3, -0.5, 0.7, 1.1))
    terms = model.dynamics(q, dq)
    expected = terms.mass_matrix @ ddq_r + terms.coriolis_matrix @ dq_r + terms.gravity
    np.testing.assert_allclose(
        model.regressor(q, dq, dq_r, ddq_r) @ model.parameters(),
        expected + 0.2 * dq_r,
        atol=1e-12,
    )


def test_robot_from_urdf_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match=r"nope\.urdf.*does not exist"):
        robot_from_urdf(tmp_path / "nope.urdf", tool_link="l3", tool_offset=(0.0, 0.0, 0.0))


def test_robot_from_urdf_bad_tool_link(three_link: Path) -> None:
    with pytest.raises(ValueError, match=r"tool_link 'hand'.*valid choices: base, l1, l2, l3"):
        robot_from_urdf(three_link, tool_link="hand", tool_offset=(0.0, 0.0, 0.0))


@pytest.mark.parametrize("kind", ["prismatic", "floating", "planar"])
def test_robot_from_urdf_bad_joint_type(tmp_path: Path, kind: str) -> None:
    path = tmp_path / "bad.urdf"
    path.write_text(_three_link_urdf(("revolute", kind, "revolute")))
    with pytest.raises(ValueError, match=rf"'j2'.*'{kind}'.*revolute, continuous, fixed"):
        robot_from_urdf(path, tool_link="l3", tool_offset=(0.0, 0.0, 0.0))


def test_robot_from_urdf_movable_joint_off_the_chain(three_link: Path) -> None:
    with pytest.raises(ValueError, match=r"\['j3'\].*not on the chain"):
        robot_from_urdf(three_link, tool_link="l2", tool_offset=(0.0, 0.0, 0.0))


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("tool_radius", 0.0, "tool_radius"),
        ("tool_radius", float("nan"), "tool_radius"),
        ("tool_mass", -0.1, "tool_mass"),
        ("joint_damping", (0.1, 0.2), r"joint_damping .* 2 values.* 3 movable joints"),
        ("joint_damping", -1.0, "joint_damping"),
        ("home", (0.0, 0.0), r"home .* 2 values.* 3 movable joints"),
        ("tool_offset", (0.0, 0.0), "tool_offset"),
    ],
)
def test_robot_from_urdf_bad_values(
    three_link: Path, field: str, value: object, message: str
) -> None:
    args: dict[str, object] = {"tool_link": "l3", "tool_offset": (0.1, 0.0, 0.0), field: value}
    with pytest.raises(ValueError, match=message):
        robot_from_urdf(three_link, **args)


def test_locked_joint_errors() -> None:
    spec = RobotSpec(
        name="locked",
        urdf=_three_link_urdf(),
        tool_link="l3",
        tool_offset=(0.0, 0.0, 0.0),
        locked_joints=(("j9", 0.0),),
    )
    with pytest.raises(ValueError, match=r"locked joint 'j9'.*valid choices: j1, j2, j3"):
        spec.joint_names()


def test_locked_revolute_joint(cache: Path) -> None:
    spec = RobotSpec(
        name="locked",
        urdf=_three_link_urdf(),
        tool_link="l3",
        tool_offset=(0.2, 0.0, 0.0),
        locked_joints=(("j2", 0.5),),
    )
    assert spec.joint_names() == ("j1", "j3")
    full = RobotModel(
        RobotSpec(name="full", urdf=_three_link_urdf(), tool_link="l3", tool_offset=(0.2, 0, 0))
    )
    locked = RobotModel(spec)
    np.testing.assert_allclose(
        locked.tip_position(np.array([0.3, -0.4])),
        full.tip_position(np.array([0.3, 0.5, -0.4])),
        atol=1e-12,
    )

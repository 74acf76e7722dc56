"""Robot specs: a fixed-base URDF of revolute joints plus a spherical tool tip.

INTERFACE SKELETON — to be completed. Keep every public name and signature below.

A :class:`RobotSpec` names a source URDF, the link that carries the tool, the tool offset in
that link's frame, the tool-tip radius and mass, the joint damping B₀ and a home posture.
:meth:`RobotSpec.build_urdf` writes (once, cached by content) the URDF that *both* the
simulator and the Pinocchio model load: the source URDF with

* a fixed joint ``ortho_tool_joint`` and a link ``ortho_tool_tip`` (a sphere of ``tool_radius``,
  visual + collision, with ``tool_mass`` and the inertia of a solid sphere), attached to
  ``tool_link`` at ``tool_offset``;
* every joint listed in ``locked_joints`` turned into a fixed joint at the given angle (the
  Panda's fingers), its child links kept as rigid bodies;
* ``<dynamics damping>`` of each movable joint set to ``joint_damping`` (B₀, N·m·s/rad);
* mesh file names made absolute so the file loads from any directory.

The robot base is always at the world origin with identity orientation; tasks place the
surfaces in the robot's workspace.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

#: Name of the tool-tip link (and Pinocchio frame) that every generated URDF carries.
TOOL_LINK = "ortho_tool_tip"
#: Name of the fixed joint that attaches the tool tip.
TOOL_JOINT = "ortho_tool_joint"


@dataclass(frozen=True)
class RobotSpec:
    """A robot arm with a spherical tool tip.

    Parameters
    ----------
    name: short identifier (``"iiwa7"``).
    urdf: path of the source URDF (absolute, or relative to ``pybullet_data``), or the URDF
        text itself when it starts with ``"<"`` (used by ``planar2``).
    tool_link: name of the link that carries the tool.
    tool_offset: position (m) of the tool-tip centre in ``tool_link``'s frame.
    tool_radius: radius r (m) of the spherical tip.
    tool_mass: mass (kg) of the tip.
    joint_damping: B₀ (N·m·s/rad), one value for all joints or one per movable joint.
    home: home posture (rad), one per movable joint; ``None`` means all zeros.
    locked_joints: ``(joint_name, angle)`` pairs turned into fixed joints.
    """

    name: str
    urdf: str
    tool_link: str
    tool_offset: tuple[float, float, float]
    tool_radius: float = 0.01
    tool_mass: float = 0.1
    joint_damping: float | tuple[float, ...] = 0.0
    home: tuple[float, ...] | None = None
    locked_joints: tuple[tuple[str, float], ...] = ()

    def build_urdf(self) -> Path:
        """Write the generated URDF (cached by content hash) and return its path."""
        raise NotImplementedError

    def joint_names(self) -> tuple[str, ...]:
        """Names of the movable (revolute) joints of the generated URDF, in chain order."""
        raise NotImplementedError


#: Names accepted by :func:`make_robot_spec`.
ROBOT_NAMES: tuple[str, ...] = ("planar2", "iiwa7", "panda")


def make_robot_spec(name: str) -> RobotSpec:
    """The named robot spec; ``ValueError`` listing :data:`ROBOT_NAMES` for an unknown name."""
    raise NotImplementedError


def robot_from_urdf(
    urdf: str | Path,
    tool_link: str,
    tool_offset: tuple[float, float, float],
    tool_radius: float = 0.01,
    tool_mass: float = 0.1,
    joint_damping: float | tuple[float, ...] = 0.0,
    home: tuple[float, ...] | None = None,
    name: str = "custom",
) -> RobotSpec:
    """A spec for a user's own fixed-base arm of revolute joints (validated)."""
    raise NotImplementedError

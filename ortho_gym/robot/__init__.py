"""Robot specs (URDF + spherical tool tip) and their Pinocchio rigid-body models."""

from ortho_gym.robot.model import GRAVITY, RigidBodyTerms, RobotModel, TickTerms, TipKinematics
from ortho_gym.robot.spec import (
    ROBOT_NAMES,
    TOOL_JOINT,
    TOOL_LINK,
    RobotSpec,
    make_robot_spec,
    robot_from_urdf,
)

__all__ = [
    "GRAVITY",
    "ROBOT_NAMES",
    "TOOL_JOINT",
    "TOOL_LINK",
    "RigidBodyTerms",
    "RobotModel",
    "RobotSpec",
    "TickTerms",
    "TipKinematics",
    "make_robot_spec",
    "robot_from_urdf",
]

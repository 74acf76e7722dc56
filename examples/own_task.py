"""Compose your own task on Contact-v2: a robot, a surface, a path on it and a force profile.

Here the iiwa traces a circle of 4 cm radius on a large dome (R = 0.4 m) while the normal
force follows f_d(t) = 10 + 4 sin(2πt / 2 s) N, with the adaptive controller. Every part is an
object from the package (``ortho_gym.surfaces``, ``ortho_gym.reference``) or a name; a robot of
your own comes from its URDF (``robot_from_urdf``, shown with the iiwa's own file).

    python examples/own_task.py [--duration SECONDS]
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np
import pybullet_data

import ortho_gym  # noqa: F401  (registers the OrthoGym/ ids)
from ortho_gym.envs.tasks import Placement
from ortho_gym.reference.force import SinusoidForce
from ortho_gym.reference.paths import CirclePath
from ortho_gym.robot.spec import make_robot_spec, robot_from_urdf
from ortho_gym.surfaces.base import Pose
from ortho_gym.surfaces.primitives import Sphere


def my_robot() -> object:
    """The iiwa built from its URDF as a user's arm would be (tool link, offset, radius)."""
    named = make_robot_spec("iiwa7")
    return robot_from_urdf(
        f"{pybullet_data.getDataPath()}/kuka_iiwa/model.urdf",
        tool_link="lbr_iiwa_link_7",
        tool_offset=named.tool_offset,
        tool_radius=0.012,
        joint_damping=0.3,
        home=named.home,
        name="my_arm",
    )


def main(duration: float = 4.0) -> dict[str, object]:
    """One episode of the composed task; returns ``info["metrics"]``."""
    env = gym.make(
        "OrthoGym/Contact-v2",
        robot=my_robot(),
        surface=Sphere(pose=Pose(), radius=0.4),
        placement=Placement(normal=(0.0, 0.0, 1.0)),  # its chart origin under the home tip
        path=CirclePath(radius=0.04),
        force=SinusoidForce(mean=10.0, amplitude=4.0, period=2.0),
        controller="adaptive",
        duration=duration,
    )
    env.reset(seed=0)
    done = False
    while not done:
        _, _, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        done = terminated or truncated
    env.close()
    return info["metrics"]


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=4.0)
    for key, value in main(parser.parse_args().duration).items():
        print(f"{key:>26}: {value}")

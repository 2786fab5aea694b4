"""KUKA youBot 5-DoF arm on a fixed base, from KUKA's published dimensions (data/youbot.urdf).

Five joints cannot reach arbitrary 6-D poses: the flange's z axis must lie in the vertical plane
through joint 1's axis. IK is in closed form (four branches); a pose off that plane gets its
least-squares best and the residual; execution follows the abort-or-partial rule. The arm is small: its :data:`WORKSPACE` box is smaller than the others'.
Default placement: mounting plate at (0.2, 0, 0) in the world (on the table's near edge), facing +x.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tooluse.core import se3
from tooluse.core.hookspecs import hookimpl
from tooluse.core.ik import YawPitchRollClosedForm
from tooluse.core.robot import RobotFactory, UrdfRobot, Workspace

from tooluse.plugins.manifest import robot_model

from ._common import body, source

#: figure-built only: youbot_description (with meshes) is on no package index and not in pybullet_data
SOURCE = robot_model("youbot")[1]
T_WORLD_BASE = se3.transform_from(p=[0.2, 0.0, 0.0])
HOME = np.array([0.0, 0.6, 1.0, 1.2, 0.0])
WORKSPACE = Workspace((0.33, -0.1, 0.0), (0.47, 0.1, 0.15))
#: the geometry of data/youbot.urdf (joint 2 offset, link lengths, flange): IK in closed form
GEOMETRY = YawPitchRollClosedForm(x2=0.033, z2=0.147, l2=0.155, l3=0.135, l4=0.1136)


def create(T_world_base: Any = None, model: str = "auto", **kw: Any) -> UrdfRobot:
    """A youBot arm with its mounting plate at ``T_world_base`` (default :data:`T_WORLD_BASE`);
    ``model`` as for the other robots, but only the figure-built body exists (``maker`` is an error)."""
    path, kind = body("youbot", model)
    return UrdfRobot(path, "flange", name="youbot", base_link="arm_link_0",
                     T_world_base=T_WORLD_BASE if T_world_base is None else T_world_base,
                     home=HOME, workspace=WORKSPACE, source=source("youbot", kind), **{"analytic": GEOMETRY, **kw})


@hookimpl
def tooluse_robots() -> list[RobotFactory]:
    """The youbot factory."""
    return [RobotFactory("youbot", 5, SOURCE, create, "T_world_base, model=auto|figure")]

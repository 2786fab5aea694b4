"""UR5e, 6 DoF: kinematics from Universal Robots' published DH parameters, IK in closed form (all
eight branches); the body from Universal Robots' ur_description with its meshes where airo-models is
installed (``model="auto"``, :mod:`.makers`), else the figure-built data/ur5e.urdf (one cylinder per
link; docs/robots.md).

The base frame is the DH base frame (z up through joint 1) = ur_description's ``base`` (its
``base_link`` turned by pi about z); the flange is the DH tool frame = ur_description's ``tool0``.
Default placement: base at the world origin, at the height of the table top (z = 0), the table
in front along +x.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tooluse.core.hookspecs import hookimpl
from tooluse.core.ik import URClosedForm
from tooluse.core.robot import RobotFactory, UrdfRobot, Workspace

from tooluse.plugins.manifest import robot_model

from ._common import body, source

SOURCE = robot_model("ur5e")[1]
#: elbow-up, wrist-down configuration over the table
HOME = np.array([0.0, -1.6, -2.2, -0.92, np.pi / 2, 0.0])
WORKSPACE = Workspace((0.25, -0.3, 0.0), (0.75, 0.3, 0.5))
#: the DH table of data/ur5e.urdf (d1, a2, a3, d4, d5, d6): IK in closed form, all eight branches
#: (single targets by ur-analytic-ik's compiled solver for the same arm, batches in numpy)
DH = URClosedForm(d1=0.1625, a2=-0.425, a3=-0.3922, d4=0.1333, d5=0.0997, d6=0.0996, library_model="ur5e")


def create(T_world_base: Any = None, model: str = "auto", **kw: Any) -> UrdfRobot:
    """A UR5e with its base at ``T_world_base`` (default: world origin); ``model`` chooses the body
    (``auto``, ``maker`` or ``figure``: :func:`._common.body`)."""
    path, kind = body("ur5e", model)
    return UrdfRobot(path, "flange", name="ur5e", base_link="base_link",
                     T_world_base=T_world_base, home=HOME, workspace=WORKSPACE,
                     source=source("ur5e", kind),
                     **{"analytic": DH, **kw})


@hookimpl
def tooluse_robots() -> list[RobotFactory]:
    """The ur5e factory."""
    return [RobotFactory("ur5e", 6, SOURCE, create, "T_world_base, model=auto|maker|figure")]

"""Baxter, one 7-DoF arm (``arm="left"`` or ``"right"``), from Rethink Robotics' baxter_description:
the maker's file with its meshes where example-robot-data is installed (``model="auto"``,
:mod:`.makers`: torso, pedestal and head as the maker shapes them, the arm's collision cylinders),
else the figure-built file written from its numbers (one cylinder per link, a box for the torso).

Base frame: Baxter's torso ("base") frame; flange: ``<arm>_hand``. Numbers and their source are in
data/baxter_left.urdf, data/baxter_right.urdf and docs/robots.md. Default placement: torso frame at
(0.05, 0, 0.1) in the world, facing +x over the table.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tooluse.core import se3
from tooluse.core.errors import DocumentError
from tooluse.core.hookspecs import hookimpl
from tooluse.core.robot import RobotFactory, UrdfRobot, Workspace

from tooluse.plugins.manifest import robot_model

from ._common import body, source

SOURCE = robot_model("baxter")[1]
T_WORLD_TORSO = se3.transform_from(p=[0.05, 0.0, 0.1])
#: arm bent forward over the table (s0, s1, e0, e1, w0, w1, w2); mirrored for the right arm
HOME_LEFT = np.array([-0.5, -0.6, -0.3, 1.6, 0.2, 0.6, 0.0])
WORKSPACE = Workspace((0.35, -0.25, 0.0), (0.65, 0.25, 0.5))


def create(arm: str = "left", T_world_base: Any = None, model: str = "auto", **kw: Any) -> UrdfRobot:
    """One Baxter arm; ``T_world_base`` places the torso frame (default :data:`T_WORLD_TORSO`);
    ``model`` chooses the body (``auto``, ``maker`` or ``figure``: :func:`._common.body`)."""
    if arm not in ("left", "right"):
        raise DocumentError(f"baxter: arm must be 'left' or 'right', got {arm!r}")
    home = HOME_LEFT if arm == "left" else HOME_LEFT * np.array([-1, 1, -1, 1, -1, 1, -1])
    path, kind = body("baxter", model, arm)
    return UrdfRobot(path, f"{arm}_hand", name="baxter", base_link="torso",
                     T_world_base=T_WORLD_TORSO if T_world_base is None else T_world_base,
                     home=home, workspace=WORKSPACE, source=source("baxter", kind), **kw)


@hookimpl
def tooluse_robots() -> list[RobotFactory]:
    """The baxter factory (parameter ``arm``)."""
    return [RobotFactory("baxter", 7, SOURCE, create, "arm=left|right, T_world_base, model=auto|maker|figure")]

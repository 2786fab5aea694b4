"""What ``robot_state_publisher`` publishes for an arm: every joint of its description as a tf
transform from the joint's parent link to its child link, the fixed joints once on ``/tf_static``
and the moving ones on ``/tf`` with joint states (ROS 1's at most ``publish_frequency``, 50 Hz, times a
second), stamped with the joint state's stamp.

A moving joint's transform is its URDF origin (``T_parent_joint``) times the joint's motion: a turn
by the joint's position about its axis (revolute, continuous) or a slide along it (prismatic).
Joints without a position in the joint state are not published (robot_state_publisher does the
same). The stand-ins use it; the back-end never does (it reads tf like any other listener).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from tooluse.core import se3
from tooluse.core.kinematics import parse_urdf


def joint_motion(joint: Any, q: float) -> np.ndarray:
    """``T_joint_child`` (4, 4) of a URDF joint at position ``q`` (rad or m)."""
    if joint.type in ("revolute", "continuous"):
        return se3.transform_from(se3.so3_exp(np.asarray(joint.axis, float) * float(q)), [0.0, 0.0, 0.0])
    if joint.type == "prismatic":
        return se3.transform_from(np.eye(3), np.asarray(joint.axis, float) * float(q))
    return np.eye(4)


class LinkTransforms:
    """The transforms of a URDF's joints, its links named as the robot's tf names them
    (``rename``: e.g. the model's base link to the driver's base frame)."""

    def __init__(self, urdf: str | Path, rename: dict[str, str] | None = None) -> None:
        self.joints = list(parse_urdf(urdf).values())
        self.rename = dict(rename or {})

    def _name(self, link: str) -> str:
        return self.rename.get(link, link)

    def fixed(self) -> list[tuple[str, str, np.ndarray]]:
        """``[(parent, child, T_parent_child)]`` of the fixed joints (for ``/tf_static``)."""
        return [(self._name(j.parent), self._name(j.child), np.asarray(j.T_parent_joint, float))
                for j in self.joints if j.type == "fixed"]

    def moving(self, positions: dict[str, float]) -> list[tuple[str, str, np.ndarray]]:
        """``[(parent, child, T_parent_child)]`` of the moving joints named in ``positions``
        (joint name -> position) (for ``/tf``)."""
        return [(self._name(j.parent), self._name(j.child), j.T_parent_joint @ joint_motion(j, positions[j.name]))
                for j in self.joints if j.type != "fixed" and j.name in positions]

"""The drivers' standard interfaces per robot, and the ``ros1:*`` / ``ros2:*`` robot factories.

A back-end robot is a simulated robot plugin's kinematic model (``ur5e``, ``baxter``, ``youbot``,
``urdf`` or any other robot plugin) plus a :class:`~.backend.DriverConfig`. Defaults follow the
drivers named in docs/real-robots.md; every field can be overridden by a parameter
(``joint_states``, ``action``, ``joint_names``, ``joint_offsets``, ``joint_signs``, ``acceleration_limits``,
``tf_base`` (the tf frame of the model's base link: ``base`` on Baxter and the UR5e, whose
descriptions name the frames so (the UR's ``base``, not its ``base_link``, is the DH base frame
the model's base link is), ``arm_link_0`` on the youBot, else the model's base link name), and
``master_uri`` for ROS 1; ``domain_id`` and ``interface``, "action" (default) or "topic", for ROS 2). Other parameters go to the model's factory
(``arm`` for Baxter; ``path``, ``flange_link`` for ``urdf``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from tooluse.core.errors import DocumentError
from tooluse.core.robot import RobotFactory

from .backend import DriverConfig, RosRobot

MIDDLEWARES = ("ros1", "ros2")
#: acceleration limits (rad/s^2) the drivers do not publish: our conservative choice (docs/real-robots.md)
DEFAULT_ACCELERATION = 4.0


@dataclass(frozen=True)
class Profile:
    """A driver's defaults: topics (``{arm}`` is replaced by the arm parameter), the model plugin and
    the tf frame of the model's base link (empty: the model's base link name)."""

    model: str
    joint_states: str
    action: str
    driver: str
    tf_base: str = ""
    #: how the driver counts the joints, ``driver = joint_signs * model + joint_offsets`` (empty: as the model)
    joint_signs: tuple[float, ...] = ()
    joint_offsets: tuple[float, ...] = ()


#: the youBot driver's joints (youbot_driver_ros_interface) against the model's, from the published
#: youbot_description (arm.urdf.xacro): there each joint's zero is its mechanical stop, and joints 1
#: and 5 turn about -z; the joint origins put the model's zero (the arm upright, docs/robots.md) at
#: 170, 65, -146, 102.5 and 167.5 degrees. tests/test_ros_youbot_joints.py checks them against the
#: description's kinematics written out from the file.
YOUBOT_SIGNS = (-1.0, 1.0, 1.0, 1.0, -1.0)
YOUBOT_OFFSETS = tuple(float(np.deg2rad(a)) for a in (170.0, 65.0, -146.0, 102.5, 167.5))

PROFILES: dict[tuple[str, str], Profile] = {
    ("ros1", "baxter"): Profile("baxter", "/robot/joint_states", "/robot/limb/{arm}/follow_joint_trajectory",
                                "Rethink baxter_interface joint_trajectory_action_server.py", "base"),
    ("ros1", "youbot"): Profile("youbot", "/joint_states", "/arm_1/arm_controller/follow_joint_trajectory",
                                "youbot_driver_ros_interface", "arm_link_0", YOUBOT_SIGNS, YOUBOT_OFFSETS),
    ("ros1", "ur5e"): Profile("ur5e", "/joint_states", "/scaled_pos_joint_traj_controller/follow_joint_trajectory",
                              "Universal Robots ur_robot_driver (ROS 1)", "base"),
    ("ros2", "ur5e"): Profile("ur5e", "/joint_states", "/scaled_joint_trajectory_controller/follow_joint_trajectory",
                              "Universal Robots ur_robot_driver (ROS 2)", "base"),
}
GENERIC = Profile("urdf", "/joint_states", "/arm_controller/follow_joint_trajectory",
                  "any joint_trajectory_controller (ros_control / ros2_control)")
DRIVER_KEYS = ("joint_states", "action", "joint_names", "joint_offsets", "joint_signs", "acceleration_limits", "master_uri",
               "domain_id", "interface", "tf_base")


def _names(value: Any) -> tuple[str, ...]:
    if isinstance(value, str):
        return tuple(n.strip() for n in value.split(",") if n.strip())
    return tuple(str(n) for n in value)


def _floats(value: Any, what: str) -> np.ndarray:
    try:
        arr = np.array([float(x) for x in (value.split(",") if isinstance(value, str) else np.atleast_1d(value))])
    except (TypeError, ValueError):
        raise DocumentError(f"{what}: expected numbers, got {value!r}") from None
    if not np.all(np.isfinite(arr)):
        raise DocumentError(f"{what}: expected finite numbers, got {value!r}")
    return arr


def transport_factory(middleware: str, params: dict[str, Any]) -> Any:
    """``DriverConfig -> Transport`` for ``middleware``; imports the middleware only when called."""
    if middleware == "ros1":
        def make(cfg: DriverConfig) -> Any:
            from ._ros1 import Ros1Transport

            return Ros1Transport(cfg, params.get("master_uri"))
    else:
        def make(cfg: DriverConfig) -> Any:
            from ._ros2 import Ros2Transport

            import os

            return Ros2Transport(cfg, int(params.get("domain_id", os.environ.get("ROS_DOMAIN_ID", 0))),
                                 interface=str(params.get("interface", "action")))
    return make


def create(middleware: str, model_name: str, profile: Profile | None = None, **params: Any) -> RosRobot:
    """A :class:`RosRobot` named ``middleware:model_name`` (see the module docstring)."""
    from tooluse.core.plugins import get_plugin_manager

    if middleware not in MIDDLEWARES:
        raise DocumentError(f"unknown middleware {middleware!r}; expected one of {', '.join(MIDDLEWARES)}")
    prof = profile or PROFILES.get((middleware, model_name)) or Profile(model_name, GENERIC.joint_states, GENERIC.action, GENERIC.driver)
    driver = {k: params.pop(k) for k in DRIVER_KEYS if k in params}
    model = get_plugin_manager().get("robots", prof.model).create(**params)
    arm = params.get("arm", "left")
    names = _names(driver["joint_names"]) if "joint_names" in driver else tuple(model.joint_names)
    if len(names) != model.dof:
        raise DocumentError(f"joint_names: expected {model.dof} names (the model's joint order), got {len(names)}")
    offsets = tuple(_floats(driver["joint_offsets"], "joint_offsets")) if "joint_offsets" in driver else prof.joint_offsets or None
    if offsets is not None and len(offsets) != model.dof:
        raise DocumentError(f"joint_offsets: expected {model.dof} values, got {len(offsets)}")
    signs = tuple(_floats(driver["joint_signs"], "joint_signs")) if "joint_signs" in driver else prof.joint_signs or None
    if signs is not None and (len(signs) != model.dof or any(abs(x) != 1.0 for x in signs)):
        raise DocumentError(f"joint_signs: expected {model.dof} values, each 1 or -1, got {signs}")
    acc = _floats(driver.get("acceleration_limits", DEFAULT_ACCELERATION), "acceleration_limits")
    if acc.size not in (1, model.dof) or np.any(acc <= 0):
        raise DocumentError(f"acceleration_limits: expected 1 or {model.dof} positive values")
    cfg = DriverConfig(str(driver.get("joint_states", prof.joint_states)).format(arm=arm),
                       str(driver.get("action", prof.action)).format(arm=arm), names, offsets,
                       str(driver.get("tf_base", prof.tf_base or model.base_link)), signs)
    return RosRobot(f"{middleware}:{model_name}", model, cfg, transport_factory(middleware, driver), acc, middleware)


def factories() -> list[RobotFactory]:
    """The built-in back-ends: ros1:baxter, ros1:youbot, ros1:ur5e, ros1:urdf, ros2:ur5e, ros2:urdf."""
    out = []
    dofs = {"baxter": 7, "youbot": 5, "ur5e": 6}
    for (mw, model), prof in PROFILES.items():
        out.append(RobotFactory(f"{mw}:{model}", dofs[model], f"{prof.driver} over {mw.upper()}; kinematics of {model}",
                                lambda mw=mw, model=model, **kw: create(mw, model, **kw),
                                "joint_states, action, joint_names, joint_offsets, joint_signs, acceleration_limits, tf_base, "
                                + ("master_uri" if mw == "ros1" else "domain_id, interface (action or topic)")
                                + ", and the model's parameters"))
    for mw in MIDDLEWARES:
        out.append(RobotFactory(f"{mw}:urdf", 0, f"{GENERIC.driver} over {mw.upper()}; kinematics from a URDF",
                                lambda mw=mw, **kw: create(mw, "urdf", GENERIC, **kw),
                                "path, flange_link, joint_names, joint_states, action, ..."))
    return out


def resolve(name: str, **params: Any) -> RosRobot:
    """``ros1:NAME`` / ``ros2:NAME`` for a built-in profile or any robot plugin NAME (generic topics)."""
    mw, sep, model = name.partition(":")
    if not sep or mw not in MIDDLEWARES or not model:
        raise DocumentError(f"--robot {name!r}: expected ros1:NAME or ros2:NAME (e.g. ros1:baxter)")
    return create(mw, model, GENERIC if model == "urdf" else None, **params)

"""The test set of section 6.3, the robots' handover places, and the task configurations.

Levels (figure 6.2): I, a tool's usual use; II, an improvised use; III, a use that depends on the
manipulandum's pose (the screwdriver knocking a xylophone bar, the xylophone flat on the table or
standing on its side). Both tools are new to the robot, which learned every task with the task
plugin's own source tool.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tooluse.core import se3
from tooluse.core.documents import Pose, TaskConfig

from .source import SourceSkill
from .tools import T_XYLO_BAR, xylophone_pose

__all__ = ["Case", "TEST_SET", "SETUPS", "Setup", "case_config", "xylophone_config", "receiver_config",
           "receiver_task_xy", "CONFIG_SEED"]

CONFIG_SEED = 7


@dataclass(frozen=True)
class Case:
    """One row of the test set: a tool, a task, its level, and the xylophone's orientation (level III)."""

    tool: str
    task: str
    level: str
    xylophone: str | None = None

    @property
    def label(self) -> str:
        """A short name, e.g. ``screwdriver/knock (xylophone upright)``."""
        return f"{self.tool}/{self.task}" + (f" (xylophone {self.xylophone})" if self.xylophone else "")


TEST_SET = (
    Case("spoon", "stir", "I"),
    Case("spoon", "push", "II"),
    Case("spoon", "cut", "II"),
    Case("screwdriver", "screw", "I"),
    Case("screwdriver", "push", "II"),
    Case("screwdriver", "knock", "II"),
    Case("screwdriver", "knock", "III", "flat"),
    Case("screwdriver", "knock", "III", "upright"),
)


@dataclass(frozen=True)
class Setup:
    """A robot's handover place: the fixed handover point, the receiver's eye, and where the tool
    lies on the table (x, y) with its primary axis at ``tool_yaw`` (rad)."""

    handover: tuple[float, float, float]
    eye: tuple[float, float, float]
    tool_xy: tuple[float, float]
    tool_yaw: float = 0.0


#: the person stands across the table (+x) in front of the handover point, eyes above it
SETUPS = {
    "ur5e": Setup((0.50, 0.0, 0.35), (1.00, 0.12, 0.50), (0.45, 0.20), np.pi / 2),
    "baxter": Setup((0.60, 0.30, 0.30), (1.10, 0.42, 0.45), (0.50, 0.15), np.pi / 2),
    "youbot": Setup((0.40, 0.0, 0.22), (0.90, 0.12, 0.37), (0.40, 0.0), np.pi / 2),
}
DEFAULT_SETUP = SETUPS["ur5e"]


#: where the receiver does the next task: this far in front of their right shoulder's plane and this far
#: from it towards their midline (m), on the table (a person's normal working area: within the
#: forearm's sweep with the upper arm near the body: R. M. Barnes, *Motion and Time Study*, 1968)
TASK_FORWARD_M = 0.30
TASK_INWARD_M = 0.12


def receiver_task_xy(setup: Setup) -> tuple[float, float]:
    """Where the receiver does the next task (x, y on the table, m): :data:`TASK_FORWARD_M` in front of
    their right shoulder and :data:`TASK_INWARD_M` towards their midline (see
    :func:`.human.shoulder_position`)."""
    from .human import shoulder_position

    s = shoulder_position(np.asarray(setup.handover, dtype=float))
    return float(s[0] - TASK_FORWARD_M), float(s[1] - TASK_INWARD_M)


def receiver_config(source: SourceSkill, setup: Setup, seed: int = CONFIG_SEED) -> TaskConfig:
    """The plugin's configuration (seeded), its manipulandum (and goal) moved in front of the receiver
    and turned half a turn about z, so the task faces the person as it faced the robot."""
    cfg = source.sample_config(seed)
    T = cfg.manipulandum_start.matrix()
    x, y = receiver_task_xy(setup)
    T_move = se3.transform_from(se3.so3_exp([0.0, 0.0, np.pi]), [x, y, 0.0]) @ se3.transform_from(p=[-T[0, 3], -T[1, 3], 0.0])
    return case_config(source, T_move @ T, seed)


#: how far a trial's seed moves the xylophone from its place (m, each of x and y) and turns it about the
#: vertical (rad): without it every trial of a level-III case was the same configuration
XYLO_SHIFT_M = 0.02
XYLO_YAW_RAD = np.deg2rad(15.0)


def xylophone_config(source: SourceSkill, orientation: str, xy: tuple[float, float] | None = None,
                     seed: int | None = None) -> tuple[TaskConfig, np.ndarray]:
    """The knock configuration for the xylophone's struck bar, and ``T_world_xylophone``.

    The xylophone stands in for the source manipulandum: the bar's top face takes the place of the
    source manipulandum's top (its highest point along its own z), so the manipulandum frame the
    skill expects is ``T_world_xylophone @ T_XYLO_BAR @ Tr(0, 0, -top)``. With ``seed`` the xylophone
    is moved up to :data:`XYLO_SHIFT_M` in x and y and turned up to :data:`XYLO_YAW_RAD` about the
    vertical through its frame (uniform, seeded), as the plugin's seed moves the other tasks'
    manipulanda."""
    top = float(np.asarray(source.man_mesh.vertices)[:, 2].max())
    T_world_xylo = xylophone_pose(orientation) if xy is None else xylophone_pose(orientation, xy)
    if seed is not None:
        rng = np.random.default_rng(seed)
        d = rng.uniform(-XYLO_SHIFT_M, XYLO_SHIFT_M, 2)
        yaw = rng.uniform(-XYLO_YAW_RAD, XYLO_YAW_RAD)
        p = T_world_xylo[:3, 3]
        T_world_xylo = (se3.transform_from(se3.so3_exp([0.0, 0.0, yaw]), p + [d[0], d[1], 0.0])
                        @ se3.transform_from(p=-p) @ T_world_xylo)
    T_world_man = T_world_xylo @ T_XYLO_BAR @ se3.transform_from(p=[0.0, 0.0, -top])
    pose = Pose.from_matrix(T_world_man)
    return TaskConfig(manipulandum_start=pose, manipulandum_goal=pose), T_world_xylo


def case_config(source: SourceSkill, T_world_man: np.ndarray | None = None, seed: int = CONFIG_SEED) -> TaskConfig:
    """A configuration of the task from its plugin (seeded); ``T_world_man`` (4, 4) moves the
    manipulandum there, the goal moving with it (same relative motion)."""
    cfg = source.sample_config(seed)
    if T_world_man is None:
        return cfg
    T_start = cfg.manipulandum_start.matrix()
    goal = None
    if cfg.manipulandum_goal is not None:
        goal = Pose.from_matrix(T_world_man @ se3.inv(T_start) @ cfg.manipulandum_goal.matrix())
    return TaskConfig(manipulandum_start=Pose.from_matrix(T_world_man), manipulandum_goal=goal, params=cfg.params)

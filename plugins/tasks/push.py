"""push: a rake pushes a block along the table to a goal (infinite effects, section 3.3.1).

Scene: a 4 cm block (0.2 kg) on the table; the rake is a 10 cm handle with an 8 cm wide bar at
its end whose flat face pushes the block's face. Goals lie along one of the block's faces
(a flat pusher on a flat face is stable), 6 to 18 cm away (less where the robot's workspace is
small). Metric: the block's final translation error to the goal (cm), success below 1 cm.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tooluse.core import se3
from tooluse.core.documents import Demonstrations, Pose, TaskConfig
from tooluse.core.hookspecs import hookimpl
from tooluse.core.interfaces import TrialResult
from tooluse.core.tristar.frames import goal_directed_frame

from ._common import Part, TaskBase, ToolModel, Rz, Tr, flange_box, grasp, noisy_demo, on_table, sample_xy

BLOCK_M = 0.04
BLOCK_MASS_KG = 0.2
HANDLE_M = 0.10
BAR = (0.015, 0.08, 0.03)  # thickness (push direction), width, height
#: the bar's lower edge stays this far above the table
CLEARANCE_M = 0.004
#: the rake in the goal-directed frame (x towards the goal, z down) at contact: bar face on the
#: block's back face, tool z along the frame's z (down)
T_GD_TOOL = Tr(-(BLOCK_M / 2 + BAR[0] / 2), 0.0, -(HANDLE_M + BAR[2] + CLEARANCE_M - BLOCK_M / 2))
SUCCESS_CM = 1.0

RAKE = ToolModel("rake", (
    Part("cylinder", (0.008, HANDLE_M), Tr(0, 0, HANDLE_M / 2), (0.55, 0.35, 0.2, 1.0)),
    Part("box", BAR, Tr(0, 0, HANDLE_M + BAR[2] / 2), (0.9, 0.6, 0.1, 1.0)),
), mass=0.15, friction=0.4)


def _box_pose(xy: np.ndarray, yaw: float) -> np.ndarray:
    return Tr(xy[0], xy[1], BLOCK_M / 2) @ Rz(yaw)


class Push(TaskBase):
    """The push task plugin (see the module docstring)."""

    name = "push"
    metric = "final translation error"
    unit = "cm"
    higher_is_better = False
    tool_model = RAKE
    manipulandum_name = "block"
    _grasps = (grasp(0.0, 0.0), grasp(-0.03, 90.0, 0.01), grasp(0.015, -45.0, -0.01))
    #: slow pushing (about 7 cm/s) so the block barely slides on after the rake stops
    sim_params = {"dt": 0.12, "solver_iterations": 50, "settle_s": 0.5}

    # ------------------------------------------------------------------ configurations
    def _place(self, rng: np.random.Generator, lower: np.ndarray, upper: np.ndarray,
               dist: tuple[float, float]) -> tuple[np.ndarray, np.ndarray]:
        """A start and a goal with the whole block on the table, the rake path inside the x-y box."""
        back = BLOCK_M / 2 + BAR[0] / 2
        for shrink in (1.0, 0.7, 0.5, 0.3):
            for _ in range(200):
                xy = sample_xy(rng, lower, upper, 0.02)
                yaw = rng.uniform(-np.pi, np.pi)
                ang = yaw + np.pi / 2 * int(rng.integers(4))
                d = rng.uniform(dist[0], dist[1]) * shrink
                u = np.array([np.cos(ang), np.sin(ang)])
                ends = [xy - back * u, xy + (d - back) * u]
                # the block itself, at the start and at the goal, wholly on the table: a goal past
                # the table's edge is one no push can reach (the block falls)
                c, s_ = np.cos(yaw), np.sin(yaw)
                feet = [q + BLOCK_M / 2 * np.array([[c, s_], [-s_, c]]) @ np.array([a, b])
                        for q in (xy, xy + d * u) for a in (-1, 1) for b in (-1, 1)]
                if on_table(np.array(feet)) and all(np.all(e >= lower + 0.01) and np.all(e <= upper - 0.01) for e in ends):
                    return _box_pose(xy, yaw), _box_pose(xy + d * u, yaw)
        xy = (lower + upper) / 2
        return _box_pose(xy - [0.02, 0], 0.0), _box_pose(xy + [0.02, 0], 0.0)

    def sample_config(self, rng: np.random.Generator, workspace: Any | None = None) -> TaskConfig:
        """A block start and a goal 6-18 cm away along one of its faces, the path inside ``workspace``."""
        lo, hi = flange_box(workspace, ((0.40, 0.65), (-0.2, 0.2)))
        T_start, T_goal = self._place(rng, lo, hi, (0.06, 0.18))
        return TaskConfig(manipulandum_start=Pose.from_matrix(T_start), manipulandum_goal=Pose.from_matrix(T_goal))

    # ------------------------------------------------------------------ demonstrations
    def keyframes(self, T_start: np.ndarray, T_goal: np.ndarray) -> list[np.ndarray]:
        """The taught rake keyframes: above and behind, behind, pushing in 4 cm steps, lifted off."""
        fs = goal_directed_frame(T_start, T_goal) @ T_GD_TOOL
        fe = T_goal @ se3.inv(T_start) @ fs
        d = fe[:3, 3] - fs[:3, 3]
        back = -d / np.linalg.norm(d)
        prep_start = Tr(*(0.05 * back + [0.0, 0.0, 0.05])) @ fs
        prep_end = Tr(*(0.03 * back)) @ fs
        n = max(2, int(np.ceil(np.linalg.norm(d) / 0.04)))
        func = [se3.transform_from(fs[:3, :3], fs[:3, 3] + (fe[:3, 3] - fs[:3, 3]) * k / n) for k in range(n + 1)]
        fin_end = Tr(0.0, 0.0, 0.05) @ fe
        return [prep_start, prep_end] + func + [fin_end]

    def demonstrate(self, n: int = 20, seed: int = 0) -> Demonstrations:
        """``n`` pushes of blocks at varied poses to varied goals, with 1 mm / 0.5 degree noise."""
        rng = np.random.default_rng(seed)
        demos = []
        for _ in range(n):
            T_start, T_goal = self._place(rng, np.array([0.40, -0.2]), np.array([0.65, 0.2]), (0.06, 0.18))
            demos.append(noisy_demo(rng, T_start, T_goal, self.keyframes(T_start, T_goal)))
        return self._document(demos)

    # ------------------------------------------------------------------ simulation
    def build_scene(self, world: Any, config: TaskConfig) -> dict[str, Any]:
        """The table and the block at its start pose."""
        world.add_table()
        world.add_box("block", (BLOCK_M / 2,) * 3, config.manipulandum_start.matrix(), mass=BLOCK_MASS_KG,
                      rgba=(0.2, 0.4, 0.9, 1.0), friction=0.8)
        return {"block": "block"}

    def manipulandum_body(self, scene: dict[str, Any]) -> tuple[str, Any]:
        """The block's body and its model (a 4 cm cube centred on its frame), for perception."""
        import trimesh

        return "block", trimesh.creation.box((BLOCK_M,) * 3)

    def evaluate(self, world: Any, config: TaskConfig, log: dict[str, Any]) -> TrialResult:
        """The block's final translation error to the goal (cm); success below 1 cm, block upright."""
        T_end = world.pose("block")
        goal = config.manipulandum_goal.matrix()
        err_cm = float(np.linalg.norm(T_end[:3, 3] - goal[:3, 3]) * 100.0)
        tilt = float(np.degrees(np.arccos(np.clip(T_end[2, 2], -1, 1))))
        moved = float(np.linalg.norm(T_end[:3, 3] - config.manipulandum_start.position) * 100.0)
        yaw_err = abs(float(np.degrees(se3.rotation_angle(goal[:3, :3].T @ T_end[:3, :3]))))
        return TrialResult(err_cm, bool(err_cm < SUCCESS_CM and tilt < 10.0), True,
                           {"moved_cm": moved, "tilt_deg": tilt, "rotation_error_deg": yaw_err})


TASK = Push()


@hookimpl
def tooluse_tasks() -> list[Any]:
    """The push task."""
    return [TASK]

"""The floor under the table: what leaves the table lands on it (it does not fall without end), in a
bare world and in a trial's physics world (``run_trajectory`` adds it to every task's scene)."""

import numpy as np

from tooluse.core import se3
from tooluse.core.documents import Pose, TaskConfig
from tooluse.core.evaluation import run_trajectory
from tooluse.core.sim import FLOOR_Z, World
from tooluse.plugins.robots import ur5e
from tooluse.plugins.tasks.push import BLOCK_M, TASK


def test_a_box_dropped_past_the_tables_edge_rests_on_the_floor():
    w = World(kinematic=False)
    try:
        w.add_table()
        w.add_floor()
        w.add_box("b", (0.02,) * 3, se3.transform_from(p=[1.1, 0.0, 0.1]))  # beyond the edge at x = 0.95
        for _ in range(720):  # 3 s
            w.step()
        assert abs(w.pose("b")[2, 3] - (FLOOR_Z + 0.02)) < 2e-3
    finally:
        w.close()


def test_a_trial_world_has_the_floor_a_block_off_the_table_lands_on():
    """A block started 10 cm past the table's edge: the push's error is its distance on the floor
    (under a metre), not a fall's (metres after a few seconds)."""
    robot = ur5e.create()
    start = se3.transform_from(p=[1.05, 0.0, BLOCK_M / 2 + 0.05])
    goal = se3.transform_from(p=[0.6, 0.0, BLOCK_M / 2])
    cfg = TaskConfig(manipulandum_start=Pose.from_matrix(start), manipulandum_goal=Pose.from_matrix(goal))
    q = np.asarray(robot.home, float)
    res = run_trajectory(TASK, robot, cfg, TASK.grasps()[0], [q, q, q], ["preparation"] * 3)
    assert 80.0 < res.value < 100.0, res.value  # ~0.76 m down and 0.45 m along: 88 cm
    assert not res.success

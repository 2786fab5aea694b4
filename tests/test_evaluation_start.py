"""Where a trial starts (core/evaluation/start.py): the held tool clear of the scene, so a trial whose
approach is out of reach moves in to its first reachable pose in physics instead of being placed there."""

import numpy as np
import pytest

from tooluse.core import se3
from tooluse.core.errors import TaskFailed
from tooluse.core.evaluation import start as start_rule
from tooluse.core.evaluation.baselines import plan_method
from tooluse.core.evaluation.physics import run_trajectory
from tooluse.core.evaluation.start import START_CLEARANCE_M, clear_start, tool_clearance
from tooluse.core.evaluation.trials import trial_rng, trial_seed
from tooluse.core.sim import World
from tooluse.core.tristar import learn_skill
from tooluse.plugins.robots import ur5e, youbot
from tooluse.plugins.tasks.knock import TASK as KNOCK
from tooluse.plugins.tasks.scoop import TASK as SCOOP


def _plan(task, robot, seed=0, index=1):
    """Trial ``index`` of ``seed`` as :func:`~tooluse.core.evaluation.evaluate_task` plans it (method)."""
    robot.reseed(trial_seed(seed, task.name, index))
    cfg = task.sample_config(trial_rng(seed, task.name, index), robot.workspace)
    grasp = task.grasps()[index % len(task.grasps())]
    joints, labels, commanded, rep, _ = plan_method(learn_skill(task.demonstrate(20, seed)), robot, cfg, grasp)
    return cfg, grasp, joints, labels, commanded, rep


@pytest.fixture(scope="module")
def youbot_scoop():
    return (youbot.create(),) + _plan(SCOOP, youbot.create())


def test_a_skipped_approach_starts_clear_and_moves_in_in_physics(youbot_scoop, monkeypatch):
    robot, cfg, grasp, joints, labels, commanded, rep = youbot_scoop
    assert not rep.executed[0]  # the youBot cannot reach the scoop's approach: the plan starts in the filler
    res = run_trajectory(SCOOP, robot, cfg, grasp, joints, labels, commanded, rep)
    d = res.details
    assert d["plan_start_clearance_mm"] < 0.0  # where the plan starts, the scoop is inside the scene
    assert d["moved_in"] == 1.0 and d["start_clearance_mm"] > START_CLEARANCE_M * 1000.0
    assert d["moved_in_raise_mm"] > 0.0 or d["moved_in_from_home"] == 1.0
    # the physics moved it in, through the filler, to within millimetres of the plan's first pose (0.57 mm here)
    assert d["moved_in_miss_mm"] < 5.0
    # the rule off: the old start, the scoop placed in the filler under the toy by a reset
    monkeypatch.setattr(start_rule, "ENFORCED", False)
    old = run_trajectory(SCOOP, robot, cfg, grasp, joints, labels, commanded, rep).details
    assert old["moved_in"] == 0.0 and old["start_clearance_mm"] < 0.0


def test_a_clear_planned_start_is_kept_and_the_trial_runs_as_before(monkeypatch):
    robot = ur5e.create()
    cfg, grasp, joints, labels, commanded, rep = _plan(KNOCK, robot)
    assert rep.executed[0]
    new = run_trajectory(KNOCK, robot, cfg, grasp, joints, labels, commanded, rep)
    monkeypatch.setattr(start_rule, "ENFORCED", False)
    old = run_trajectory(KNOCK, robot, cfg, grasp, joints, labels, commanded, rep)
    assert new.details["moved_in"] == 0.0 and new.details["start_clearance_mm"] > START_CLEARANCE_M * 1000.0
    assert new.value == old.value and new.success == old.success
    assert {k: v for k, v in new.details.items() if "clearance" not in k and k != "moved_in"} == \
           {k: v for k, v in old.details.items() if "clearance" not in k and k != "moved_in"}


def _arm_holding_a_box():
    """A UR5e at home holding a 4 cm box as its tool (welded to the flange)."""
    w = World(kinematic=False)
    robot = ur5e.create()
    arm = w.add_robot(robot)
    G = se3.transform_from(p=[0.0, 0.0, 0.05])
    w.add_box("tool", (0.02, 0.02, 0.02), arm.flange_pose() @ G, mass=0.1)
    arm.attach_tool("tool", G)
    return w, arm, robot


def test_a_start_inside_a_body_moves_in_and_no_clear_start_is_unreachable():
    w, arm, robot = _arm_holding_a_box()
    try:
        q0 = np.array([0.4, -1.4, -2.0, -1.3, 1.57, 0.3])  # away from home (a shoulder singularity)
        arm.set_joints(q0)
        w.add_box("block", (0.025, 0.025, 0.025), w.pose("tool"), mass=0.0)  # the tool starts inside a block
        s = clear_start(w, arm, [q0], first_skipped=False)
        assert s.moved_in_from == "raised" and s.raise_m == pytest.approx(0.06, abs=1e-6)
        assert s.plan_clearance_m < 0.0 and s.start_clearance_m > START_CLEARANCE_M
        assert tool_clearance(w)[0] > START_CLEARANCE_M  # the arm is left at the clear start
        assert np.allclose(s.waypoints[0], arm.joints(), atol=1e-9)
        w.remove("block")
        w.add_box("room", (3.0, 3.0, 3.0), np.eye(4), mass=0.0)  # every configuration inside a body
        with pytest.raises(TaskFailed, match="no clear start"):
            clear_start(w, arm, [q0], first_skipped=True)
    finally:
        w.close()


def test_the_run_summary_counts_the_trials_that_moved_in():
    from tooluse.core.evaluation import RunResult, Trial
    from tooluse.core.evaluation.spread import aggregate
    from tooluse.core.interfaces import TrialResult

    trials = [Trial(i, 0, TrialResult(1.0, True, True, {"moved_in": float(m)}), 0.0) for i, m in enumerate([1, 0, 1])]
    run = RunResult("scoop", "youbot", "method", "rating", "rating", True, 0, trials)
    assert run.summary()["moved_in"] == 2 and aggregate([run, run])["moved_in"] == 4

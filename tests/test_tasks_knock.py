"""knock plugin: demonstrations valid, the evaluator fails on a wrong trajectory, one trial on UR5e."""

import pytest

from tooluse.core.documents import Demonstrations, Pose, TaskConfig, loads_document
from tooluse.core.evaluation import evaluate_task, plan_method, run_trajectory, trial_rng
from tooluse.core.interfaces import Task
from tooluse.core.tristar import learn_skill
from tooluse.plugins.robots import ur5e
from tooluse.plugins.tasks.knock import TASK


@pytest.fixture(scope="module")
def learned():
    demos = TASK.demonstrate(20, seed=0)
    return demos, learn_skill(demos)


def test_demonstrations_validate_against_the_schema(learned):
    demos, skill = learned
    assert isinstance(TASK, Task) and len(TASK.grasps()) >= 3
    again = loads_document(demos.model_dump_json(), Demonstrations)
    assert again.task == "knock" and len(again.demonstrations) == 20
    # the target does not move; it is struck from any side
    assert skill.task_type == "non_pose_based" and skill.contact.kind == "range"


def test_evaluator_fails_when_the_strike_misses_the_target(learned):
    _, skill = learned
    robot = ur5e.create()
    cfg = TASK.sample_config(trial_rng(0, "knock", 0), robot.workspace)
    T = cfg.manipulandum_start.matrix()
    T[:3, 3] += [0.06, 0.0, 0.0]  # plan for a target 6 cm away from the real one
    wrong = TaskConfig(manipulandum_start=Pose.from_matrix(T), manipulandum_goal=Pose.from_matrix(T))
    g = TASK.grasps()[0]
    good = run_trajectory(TASK, robot, cfg, g, *plan_method(skill, robot, cfg, g)[:4])
    bad = run_trajectory(TASK, robot, cfg, g, *plan_method(skill, robot, wrong, g)[:4])
    assert good.success and good.value > 0.05 and good.details["landed"] == 1.0
    assert not bad.success and bad.value < good.value / 10


def test_one_trial_end_to_end_on_ur5e(learned):
    demos, skill = learned
    run = evaluate_task(TASK, ur5e.create(), skill, trials=1, seed=5, demos=demos)
    assert run.trials[0].result.success, run.trials[0].reason
    assert run.summary()["success_rate"] == 1.0


def _through(robot, cfg, keys, g, **kw):
    """Run keyframes (tool poses) densified, labelled preparation, functional ..., finishing
    (``kw`` to run_trajectory, e.g. ``gripper=None`` for a welded tool)."""
    import numpy as np

    from tooluse.core.evaluation import densify
    from tooluse.core.robot import execute_trajectory

    poses, labels = densify(list(keys), ["preparation"] + ["functional"] * (len(keys) - 2) + ["finishing"])
    rep = execute_trajectory(robot, list(poses), labels, g)
    assert not rep.aborted, rep.reason
    lab = [lb for lb, e in zip(labels, rep.executed) if e]
    return run_trajectory(TASK, robot, cfg, g, rep.joints, lab, np.asarray(poses)[rep.executed], rep, **kw)


def test_a_glancing_touch_is_not_a_knock():
    """The face slid across the top 0.5 mm deep, or lowered onto it at about 1 cm/s: the face
    touches the target (and the stiff arm presses hard) but never runs into it: no strike. The
    taught strike on the same target is one."""
    import numpy as np

    from tooluse.core import se3
    from tooluse.plugins.tasks import knock as K

    robot = ur5e.create()
    cfg = TASK.sample_config(trial_rng(0, "knock", 0), robot.workspace)
    T = cfg.manipulandum_start.matrix()
    g = TASK.grasps()[0]
    ang = float(np.arctan2(-T[1, 3], -T[0, 3]))

    def face_in(depth_m, dx=0.0):  # the face `depth_m` into the top, shifted dx along the approach
        return T @ K.Rz(ang) @ K.Tr(dx, 0, 0) @ se3.inv(K.Rz(ang)) @ K._contact(ang) @ K.Tr(0, 0, depth_m - K.PRESS_M)

    taught = _through(robot, cfg, TASK.keyframes(T, ang), g)
    assert taught.success and taught.details["approach_speed_m_s"] >= K.STRIKE_SPEED_M_S
    skim = [K.Tr(0, 0, 0.03) @ face_in(0.0005, -0.06), face_in(0.0005, -0.06), face_in(0.0005, 0.06),
            K.Tr(0, 0, 0.03) @ face_in(0.0005, 0.06)]
    # the slow press first slows down above the top (30, 20, 12, 7, 3 mm), so the stiff arm does not
    # overshoot onto it whatever the densification's step count; then 0.3 mm per waypoint
    slow = ([K.Tr(0, 0, h) @ face_in(0.0005) for h in (0.03, 0.02, 0.012, 0.007, 0.003)]
            + [K.Tr(0, 0, 0.003 * (1 - k / 10)) @ face_in(0.0005) for k in range(1, 11)] + [K.Tr(0, 0, 0.03) @ face_in(0.0005)])
    # This test is about the evaluator's classification of a motion, so the skim and the slow press
    # hold the hammer welded to the flange: the stiff arm presses the face 0.5 mm into the top with
    # 200-650 N, more than a friction grip holds (in the 2F-85 the hammer slips ~90 mm up the hand
    # and the face never stays on the top). The taught strike above keeps the gripper.
    for keys in (skim, slow):
        r = _through(robot, cfg, keys, g, gripper=None)
        assert r.details["landed"] == 1.0 and r.details["face_touches"] >= 1.0, r  # it did touch
        assert not r.success and r.details["strikes"] == 0.0, r


def _on_its_side():
    """A bell lying on its side in the air in front of the UR5e (its axis, and so its top's normal,
    towards the robot: target z = world -x) and its configuration."""
    import numpy as np

    from tooluse.core import se3
    from tooluse.plugins.tasks import knock as K

    T = K.Tr(0.5, 0.1, 0.25) @ se3.transform_from(se3.so3_exp([0.0, -np.pi / 2, 0.0]))
    return T, TaskConfig(manipulandum_start=Pose.from_matrix(T), manipulandum_goal=Pose.from_matrix(T))


def test_a_target_on_its_side_struck_on_its_top_is_a_knock():
    """The top is judged in the target's own frame: the taught strike carried rigidly with a bell
    turned onto its side (the face moving horizontally onto the top) is a knock. Judged by the top
    in world z (the rule before), every contact is 4-6 cm below the bell's "top" and none counts."""
    import numpy as np

    from tooluse.plugins.tasks import knock as K

    T, cfg = _on_its_side()
    keys = [T @ k for k in TASK.keyframes(np.eye(4), np.pi)]   # the strike in the bell's frame
    r = _through(ur5e.create(), cfg, keys, TASK.grasps()[0])
    assert r.success and r.details["strikes"] >= 1.0, r
    assert r.details["approach_speed_m_s"] >= K.STRIKE_SPEED_M_S and r.details["other_impulse_Ns"] < 0.01, r


def test_a_target_on_its_side_struck_on_another_face_is_not_a_knock():
    """The same bell on its side, struck as briskly but on its curved side from above (the taught
    strike for an upright bell whose top would be that side's highest line), or on its bottom (the
    bell turned the other way): the hammer's face runs into it square (the impulse is there, as
    'other'), but not on the face the skill strikes: no knock."""
    import numpy as np

    from tooluse.core import se3
    from tooluse.plugins.tasks import knock as K

    robot, g = ur5e.create(), TASK.grasps()[0]
    T, cfg = _on_its_side()
    j_min = TASK.tool_model.mass * K.STRIKE_SPEED_M_S
    T_up = K.Tr(T[0, 3] - K.TARGET_H / 2, T[1, 3], T[2, 3] + K.TARGET_R - K.TARGET_H)
    side = _through(robot, cfg, TASK.keyframes(T_up, np.pi), g)
    T_back = K.Tr(T[0, 3] - K.TARGET_H, T[1, 3], T[2, 3]) @ se3.transform_from(se3.so3_exp([0.0, np.pi / 2, 0.0]))
    cfg_back = TaskConfig(manipulandum_start=Pose.from_matrix(T_back), manipulandum_goal=Pose.from_matrix(T_back))
    bottom = _through(robot, cfg_back, [T @ k for k in TASK.keyframes(np.eye(4), np.pi)], g)
    for r in (side, bottom):
        assert r.details["other_impulse_Ns"] >= j_min, r      # it was struck, hard
        assert not r.success and r.details["strikes"] == 0.0 and r.details["landed"] == 0.0, r

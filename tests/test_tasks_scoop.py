"""The scoop task plugin: demonstrations, what TRI-STAR learns from them, the evaluator, one run."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tooluse.core import evaluation as ev
from tooluse.core import se3
from tooluse.core.documents import Demonstrations, loads_document
from tooluse.core.interfaces import Task
from tooluse.core.plugins import get_plugin_manager
from tooluse.core.robot import execute_trajectory
from tooluse.core.tristar import apply_skill, learn_skill
from tooluse.plugins.tasks import scoop as S


@pytest.fixture(scope="module")
def demos() -> Demonstrations:
    return S.TASK.demonstrate(20, seed=0)


@pytest.fixture(scope="module")
def skill(demos):
    return learn_skill(demos)


@pytest.fixture(scope="module")
def ur5e():
    return get_plugin_manager().get("robots", "ur5e").create()


def test_plugin_found_and_satisfies_protocol():
    task = get_plugin_manager().get("tasks", "scoop")
    assert isinstance(task, Task)
    assert len(task.grasps()) >= 3 and task.higher_is_better


def test_demonstrations_validate_against_the_schema(demos):
    doc = loads_document(json.dumps(demos.model_dump(mode="json")), Demonstrations)
    assert doc.format == "tooluse.demonstrations/1" and doc.task == "scoop"
    assert len(doc.demonstrations) == 20
    for d in doc.demonstrations:  # the toy is lifted
        assert d.manipulandum_goal.position[2] - d.manipulandum_start.position[2] > 0.08
    assert S.TASK.demonstrate(20, seed=0) == demos


def test_learned_as_pose_based_with_world_frame_affordance(skill):
    """The taxonomy (Table 4.1): many effect axes in the toy's frame (it lies at any yaw), one in
    the world's (it is always lifted the same way): infinite effects, affordances in the world frame."""
    assert skill.task_type == "infinite_effects"
    assert skill.report.effect_clusters > 1
    aff = skill.affordances
    assert aff.frame == "world" and aff.clusters_world == 1 and len(aff.axes) == 1
    assert aff.clusters_manipulandum > 5
    assert np.allclose(np.array(aff.axes[0].screw)[3:], S.LIFT_DIR, atol=0.02)
    assert skill.contact.kind == "unique" and skill.contact.frame == "goal_directed"


def test_bowl_contents():
    fs = S.lift_start(S.toy_pose(np.array([0.5, 0.0]), 0.3))
    toy = np.array([0.5, 0.0, S.TOY_Z_M])
    assert S.bowl_contents(fs, toy[None])[0]
    assert not S.bowl_contents(fs, (toy + [0.08, 0.0, 0.0])[None])[0]  # ahead of the open front
    assert not S.bowl_contents(fs, (toy - [0.0, 0.0, 0.03])[None])[0]  # under the floor


def _run(task, robot, cfg, poses, comps, grasp):
    rep = execute_trajectory(robot, list(poses), comps, grasp)
    assert not rep.aborted, rep.reason
    mask = rep.executed
    labels = [c for c, e in zip(comps, mask) if e]
    return ev.run_trajectory(task, robot, cfg, grasp, rep.joints, labels, np.asarray(poses)[mask], rep)


def test_evaluator_fails_wrong_scoops(skill, ur5e):
    """The method's trajectory 7 cm to the side (the bowl passes beside the toy) and one that stops
    before lifting: the rating drops below 1."""
    cfg = S.TASK.sample_config(np.random.default_rng(4), ur5e.workspace)
    cand = apply_skill(skill, cfg).candidates[0]
    grasp = S.TASK.training_grasp()
    aside = _run(S.TASK, ur5e, cfg, S.Tr(0.0, 0.07, 0.0) @ cand.poses, cand.components, grasp)
    assert aside.value <= 0.5 and not aside.success
    n = cand.components.index("functional") + 1
    low = _run(S.TASK, ur5e, cfg, cand.poses[:n], cand.components[:n], grasp)
    assert low.value == 0.0 and not low.success


def test_end_to_end_ur5e_method_beats_baseline(skill, demos, ur5e):
    """Two method trials (two grasps) scoop the toy; the baseline's two do not."""
    m = ev.evaluate_task(S.TASK, ur5e, skill, trials=2, seed=0, condition="method")
    assert all(t.result.value == 1.0 for t in m.trials), [t.result for t in m.trials]
    b = ev.evaluate_task(S.TASK, ur5e, skill, trials=2, seed=0, condition="baseline", demos=demos)
    assert np.mean([t.result.value if t.result.reachable else 0.0 for t in b.trials]) < 1.0


def test_trials_turn_the_tray_and_move_the_toy_in_it(skill, ur5e):
    """Trial trays are turned (demonstrations: never) and hold the toy at new places, so the lift
    goes a new way; the method's scoop follows: at the start of the lift it faces the turned tray."""
    rng = np.random.default_rng(11)
    cfgs = [S.TASK.sample_config(rng, ur5e.workspace) for _ in range(12)]
    yaws = np.array([c.params.model_extra["tray_yaw_deg"] for c in cfgs])
    offs = np.array([c.params.model_extra["toy_in_tray_m"] for c in cfgs])
    assert np.ptp(yaws) > 40.0 and np.ptp(offs[:, 0]) > 0.01 and np.ptp(offs[:, 1]) > 0.02
    for c in cfgs[:3]:
        T_tray = S.tray_pose(c)
        toy = np.array(c.manipulandum_start.position)
        assert np.allclose(se3.inv(T_tray)[:2] @ np.append(toy, 1.0), [*c.params.model_extra["toy_in_tray_m"], 0.0][:2])
        cand = apply_skill(skill, c).candidates[0]
        fs = cand.poses[cand.components.index("functional")]
        heading = np.degrees(np.arctan2(fs[1, 0], fs[0, 0]))
        assert abs(heading - c.params.model_extra["tray_yaw_deg"]) < 3.0, (heading, c.params)


@pytest.mark.parametrize("name", ["ur5e", "baxter", "youbot"])
def test_sampled_configs_lie_in_the_workspace(name):
    """The handle at the start of the lift is inside the box, and the lift keeps it below the top."""
    ws = get_plugin_manager().get("robots", name).create().workspace
    rng = np.random.default_rng(6)
    for _ in range(20):
        cfg = S.TASK.sample_config(rng, ws)
        T, G = cfg.manipulandum_start.matrix(), cfg.manipulandum_goal.matrix()
        yaw = np.deg2rad(cfg.params.model_extra["tray_yaw_deg"])
        fs = S.lift_start(T)
        assert ws.contains([fs[0, 3], fs[1, 3], ws.lower[2]])
        lift = G[:3, 3] - T[:3, 3]
        assert np.allclose(lift / np.linalg.norm(lift), S.Rz(yaw)[:3, :3] @ S.LIFT_DIR, atol=1e-9)
        assert fs[2, 3] + lift[2] <= ws.upper[2] + 1e-9 or np.linalg.norm(lift) <= 0.06 + 1e-9


def _taught(keys, fs_index):
    """Dense poses and labels of noise-free taught keyframes whose functional part starts at
    keyframe ``fs_index``: preparation up to the keyframe before it, contact into it."""
    poses, labels = [keys[0]], ["preparation"]
    for i, (a, b) in enumerate(zip(keys[:-1], keys[1:])):
        seg = se3.interpolate_poses(a, b, 0.009, np.deg2rad(4.5), include_start=False)
        if i + 1 < fs_index:
            lab = "preparation"
        elif i + 1 == fs_index:
            lab = "contact" if fs_index > 1 else "preparation"
        else:
            lab = "finishing" if i + 1 == len(keys) - 1 else "functional"
        poses += seg
        labels += [lab] * (len(seg) - 1) + ["functional" if i + 1 == fs_index else lab]
    return np.array(poses), labels


def test_taught_motion_scoops_the_toy(ur5e):
    """The demonstrator's noise-free motion, run by the UR5e with the training grasp, does the task."""
    cfg = S.TASK.sample_config(np.random.default_rng(7), ur5e.workspace)
    yaw = np.deg2rad(cfg.params.model_extra["tray_yaw_deg"])
    keys = S.TASK.keyframes(cfg.manipulandum_start.matrix(), cfg.manipulandum_goal.matrix(), yaw)
    poses, labels = _taught(keys, 2)
    r = _run(S.TASK, ur5e, cfg, poses, labels, S.TASK.training_grasp())
    assert r.value == 1.0, r


@pytest.mark.slow
def test_ten_trials_ur5e_meet_the_target(skill):
    """The issue's figure: a mean rating of at least 0.95 over 10 UR5e trials (seed 0)."""
    m = ev.evaluate_task(S.TASK, get_plugin_manager().get("robots", "ur5e").create(), skill, trials=10, seed=0)
    assert m.summary()["mean"] >= 0.95 and m.summary()["unreachable"] == 0


def test_the_youbot_plans_the_paper_taught_scoop_at_the_true_poses():
    """A skill taught with the paper profile's noise is tilted a few tenths of a degree, so on seed 0's
    configurations its flange poses leave the youBot's plane by 0.04-0.44 degree (the ideal skill's:
    up to 0.25). The 5-DoF arm reaches them within IK's 0.5 degree and plans 9 of 10 (as the ideal
    skill: trial 0 is out of reach for both); when its closed form refused more than 0.25 degree it
    planned 4 of 10. Planning only, no physics, no perception."""
    from tooluse.core.errors import TaskFailed
    from tooluse.core.evaluation.baselines import plan_method
    from tooluse.core.evaluation.realism import PAPER, teach
    from tooluse.core.evaluation.trials import trial_rng

    robot = get_plugin_manager().get("robots", "youbot").create()
    sk = learn_skill(teach(S.TASK.demonstrate(20, seed=0), PAPER, 0))
    grasps = S.TASK.grasps()
    planned = 0
    for i in range(10):
        cfg = S.TASK.sample_config(trial_rng(0, "scoop", i), robot.workspace)
        try:
            plan_method(sk, robot, cfg, grasps[i % len(grasps)])
            planned += 1
        except TaskFailed:
            pass
    assert planned >= 8, planned

"""The grasp perceived on the robot (issue 16): the held tool shown to the cameras from wrist views,
each move checked like any motion before the arm goes there (fast, no middleware), and end to end
through a stand-in (slow; benchmarks/bench_ros.py --perceive --tf --grasp): the grasp seen from
the stand-in's camera within a few mm of the one it holds, a given grasp 15 mm off corrected."""

from __future__ import annotations

import numpy as np
import pytest

from tooluse.core.evaluation.perception import GRASP_VIEWS


def _setup(name="ros1:ur5e"):
    from tooluse.core.plugins import get_plugin_manager
    from tooluse.plugins.robots.ros.profiles import resolve
    from tooluse.plugins.robots.ros.testing import clear_start

    task = get_plugin_manager().get("tasks", "push")
    robot = resolve(name)
    cfg = task.sample_config(np.random.default_rng(1), workspace=robot.workspace)
    q0 = np.array(clear_start(robot.model, cfg.manipulandum_start.position))
    return task, robot, cfg, task.training_grasp(), q0


def test_the_views_are_the_evaluations_offsets_within_the_limits():
    from tooluse.plugins.robots.ros.grasp import view_joints

    _, robot, _, _, q0 = _setup()
    views = view_joints(robot, q0)
    assert len(views) == len(GRASP_VIEWS)
    for q, view in zip(views, GRASP_VIEWS):
        d = q - q0
        assert all(np.isclose(d[j], v) for j, v in view.items()) and np.count_nonzero(d) == sum(v != 0 for v in view.values())
    q_edge = q0.copy()
    q_edge[-1] = robot.upper[-1] - 0.1  # +90 degrees would pass the last joint's limit
    assert len(view_joints(robot, q_edge)) == len(GRASP_VIEWS) - 2


def test_a_view_move_into_the_table_is_left_out_before_anything_moves():
    """The move out to a view and back is checked like the run's motions: from above the block it
    passes; the same view with the arm lowered until the rake is in the block or the table is
    refused with the collision, and one past a joint limit with the limit."""
    from tooluse.plugins.robots.ros.grasp import view_joints, view_move
    from tooluse.plugins.robots.ros.run import RunOptions, sweep_collision
    from tooluse.plugins.robots.ros.motion import joint_move

    task, robot, cfg, G, q0 = _setup()
    opts = RunOptions(start_speed=0.2)
    out, back, why = view_move(robot, q0, view_joints(robot, q0)[1], opts, task, cfg, G)
    assert out is not None and why == "" and np.allclose(out.q[-1], back.q[0]) and np.allclose(back.q[-1], q0)
    from tooluse.core.robot import top_down

    p = cfg.manipulandum_start.position
    low = robot.model.ik_world(top_down([p[0] + 0.12, p[1], 0.02], np.pi / 2), q0)
    assert low.success
    hit = sweep_collision(robot, task, cfg, G, joint_move(q0, low.q, robot.limits, 0.2))
    assert hit is not None and "collides at t = " in hit and ("table" in hit or "block" in hit), hit
    out, back, why = view_move(robot, low.q, view_joints(robot, low.q)[1], opts, task, cfg, G)
    assert out is None and ("table" in why or "block" in why), why
    q_bad = q0.copy()
    q_bad[0] = robot.upper[0] + 0.2
    out, _, why = view_move(robot, q0, q_bad, opts, task, cfg, G)
    assert out is None and "shoulder_pan_joint" in why, why


def test_perceive_grasp_needs_a_camera(tmp_path):
    import subprocess
    import sys

    skill = tmp_path / "s.json"
    skill.write_text("{}")
    r = subprocess.run([sys.executable, "-m", "tooluse.core", "run", str(skill), "--robot", "ros1:youbot",
                        "--perceive-grasp", "--robot-param", "master_uri=http://127.0.0.1:9"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.strip() == "error: --perceive-grasp needs a --camera to see the tool", r.stderr


# ----------------------------------------------------------------------------- end to end (slow)


@pytest.mark.slow
def test_the_grasp_perceived_on_the_robot(tmp_path):
    """ros1:baxter, the camera's pose from tf, ``--perceive-grasp`` with the given grasp 15 mm off
    the held one: the perceived grasp, and the fit of every view seen (at least two), within 5 mm /
    3 degrees of the held one, and the push with it within 1 cm of the goal."""
    from _ros import ros1_core

    from tooluse.plugins.robots.ros.testing import Perceive, push_trial

    r = push_trial("ros1", "baxter", 1, tmp_path, ros1_core().env, arm="left",
                   perceive=Perceive(tf=True, grasp=True, grasp_offset_m=-0.015))
    assert r["given_grasp_error_mm"] > 14.0
    assert r["grasp_error_mm"] < 5.0 and r["grasp_error_deg"] < 3.0, r
    # every view's own fit, not only the voted one: each turned view fitted with its measured joints
    views = r["grasp_view_errors"]
    assert len(views) >= 2 and all(mm < 5.0 and deg < 3.0 for mm, deg in views), views
    assert r["returncode"] == 0 and r["error_cm"] < 1.0, r

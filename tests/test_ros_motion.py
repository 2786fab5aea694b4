"""Timing, safety checks and message definitions of the ROS back-ends, without middleware."""

from __future__ import annotations

import numpy as np
import pytest

from tooluse.core.errors import DocumentError
from tooluse.core.plugins import PluginManager
from tooluse.core.robot import Robot
from tooluse.plugins.robots.ros import profiles
from tooluse.plugins.robots.ros.motion import Limits, Timed, check_motion, joint_move, sample, time_trajectory


def limits(dof=2):
    return Limits(tuple(f"j{i}" for i in range(dof)), np.full(dof, -2.0), np.full(dof, 2.0), np.linspace(1.0, 2.0, dof),
                  np.linspace(2.0, 4.0, dof))


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("speed", [0.1, 0.5, 1.0])
def test_timed_trajectories_pass_their_own_checks(seed, speed):
    rng = np.random.default_rng(seed)
    q = np.clip(np.cumsum(rng.normal(0, 0.05, (40, 2)), axis=0), -1.9, 1.9)
    T = time_trajectory(q, limits(), speed)
    assert np.all(np.diff(T.t) > 0) and T.t[0] == 0.0
    assert check_motion(T, limits(), speed) == []
    # the spline goes through the points and rests at both ends
    pos, vel = sample(T, T.t)
    assert np.allclose(pos, q) and np.allclose(vel[[0, -1]], 0.0)
    # and the same motion is refused at a lower speed than it was timed for
    if speed > 0.1:
        kinds = {v.check for v in check_motion(T, limits(), speed / 2)}
        assert kinds & {"velocity", "acceleration"}


def test_speed_scales_the_duration_and_flange_cap():
    q = np.linspace([0.0, 0.0], [1.0, -0.5], 30)
    slow, fast = time_trajectory(q, limits(), 0.1), time_trajectory(q, limits(), 1.0)
    assert slow.duration > 5 * fast.duration
    p = np.c_[np.linspace(0, 0.3, 30), np.zeros((30, 2))]  # 30 cm of flange motion
    capped = time_trajectory(q, limits(), 1.0, p, max_flange_speed=0.05)
    assert capped.duration >= 0.3 / 0.05 - 1e-9
    with pytest.raises(ValueError, match="speed must lie in"):
        time_trajectory(q, limits(), 1.5)


def test_joint_limit_velocity_acceleration_and_workspace_are_refused():
    L = limits()
    q = np.linspace([0.0, 0.0], [2.3, 0.0], 20)  # past j0's upper limit 2.0
    bad = check_motion(time_trajectory(q, L, 0.5), L, 0.5)
    assert [v.check for v in bad] == ["joint_limit"] and "joint j0 reaches 2.3000 rad" in bad[0].message
    fast = Timed(np.array([0.0, 0.1]), np.array([[0.0, 0.0], [0.5, 0.0]]), np.zeros((2, 2)))
    kinds = {v.check: v for v in check_motion(fast, L, 0.1)}
    assert {"velocity", "acceleration"} <= set(kinds) and kinds["velocity"].where == "j0"
    ok = time_trajectory(np.linspace([0.0, 0.0], [0.5, 0.0], 10), L, 0.1)
    fn = lambda qs: np.c_[qs[:, 0], np.zeros((len(qs), 2))]  # noqa: E731 - "flange" x = joint 0
    assert check_motion(ok, L, 0.1, fn, ([-1, -1, -1], [1, 1, 1])) == []
    ws = check_motion(ok, L, 0.1, fn, ([-1, -1, -1], [0.3, 1, 1]))
    assert [v.check for v in ws] == ["workspace"] and "outside the workspace box" in ws[0].message


def test_joint_move_rests_at_both_ends():
    L = limits(3)
    m = joint_move([0, 0, 0], [1.0, -0.5, 0.2], L, 0.2)
    assert np.allclose(m.q[0], 0) and np.allclose(m.q[-1], [1.0, -0.5, 0.2])
    assert np.allclose(m.qd[[0, -1]], 0) and check_motion(m, L, 0.2) == []


def test_back_ends_are_robot_plugins_and_satisfy_the_contract_while_disconnected():
    robots = PluginManager().objects("robots")
    assert {"ros1:baxter", "ros1:youbot", "ros1:ur5e", "ros1:urdf", "ros2:ur5e", "ros2:urdf"} <= set(robots)
    for name, sim_name, kw in [("ros1:baxter", "baxter", {"arm": "right"}), ("ros1:youbot", "youbot", {}),
                               ("ros2:ur5e", "ur5e", {})]:
        r, sim = robots[name].create(**kw), robots[sim_name].create(**kw)
        assert isinstance(r, Robot) and r.name == name and r.dof == robots[name].dof == sim.dof
        assert not r.connected and r.joint_names == sim.joint_names
        assert np.allclose(r.fk(sim.home), sim.fk(sim.home)) and r.within_limits(r.home)
        assert r.ik(sim.fk(sim.home), sim.home).success
    assert robots["ros1:baxter"].create(arm="right").config.action == "/robot/limb/right/follow_joint_trajectory"
    assert robots["ros1:baxter"].create().config.joint_states == "/robot/joint_states"
    assert robots["ros1:youbot"].create().config.action == "/arm_1/arm_controller/follow_joint_trajectory"
    assert robots["ros2:ur5e"].create().config.action == "/scaled_joint_trajectory_controller/follow_joint_trajectory"


def test_back_end_parameters():
    r = profiles.resolve("ros1:youbot", joint_states="/arm/js", joint_names="a,b,c,d,e", acceleration_limits=2.0)
    assert r.config.joint_states == "/arm/js" and r.config.joint_names == ("a", "b", "c", "d", "e")
    assert np.allclose(r.limits.acceleration, 2.0)
    with pytest.raises(DocumentError, match="expected 5 names"):
        profiles.resolve("ros1:youbot", joint_names="a,b")
    with pytest.raises(DocumentError, match="expected ros1:NAME or ros2:NAME"):
        profiles.resolve("baxter")
    with pytest.raises(DocumentError, match="give path=URDF file"):
        profiles.resolve("ros1:urdf")
    from tooluse.plugins.robots._common import urdf

    g = profiles.resolve("ros2:urdf", path=str(urdf("ur5e")), flange_link="flange")
    assert g.config.action == "/arm_controller/follow_joint_trajectory" and g.dof == 6


def test_control_msgs_generated_from_the_action_match_the_published_md5_sums():
    from tooluse.plugins.robots.ros._ros1_env import RosUnavailable, control_msgs

    try:
        cm = control_msgs()
    except RosUnavailable as exc:
        pytest.skip(f"ROS 1 client library absent: {exc}")
    # MD5 sums of ROS 1 control_msgs 1.5 (what Baxter's and the youBot's action servers check)
    assert cm.FollowJointTrajectoryGoal._md5sum == "69636787b6ecbde4d61d711979bc7ecb"
    assert cm.FollowJointTrajectoryActionGoal._md5sum == "cff5c1d533bf2f82dd0138d57f4304bb"
    assert cm.FollowJointTrajectoryResult._md5sum == "493383b18409bfb604b4e26c676401d2"
    assert cm.FollowJointTrajectoryActionResult._md5sum == "c4fb3b000dc9da4fd99699380efcc5d9"
    assert cm.FollowJointTrajectoryFeedback._md5sum == "10817c60c2486ef6b33e97dcd87f4474"
    assert cm.FollowJointTrajectoryActionFeedback._md5sum == "d8920dc4eae9fc107e00999cce4be641"
    assert cm.FollowJointTrajectoryResult.PATH_TOLERANCE_VIOLATED == -4
    g = cm.FollowJointTrajectoryActionGoal()
    assert type(g.goal) is cm.FollowJointTrajectoryGoal


def test_expand_action_rejects_a_malformed_action():
    from tooluse.plugins.robots.ros._ros1_env import expand_action

    with pytest.raises(ValueError, match="separated by '---'"):
        expand_action("p", "A", "int32 x\n---\nint32 y\n")


def test_run_command_bad_input_exits_2_with_one_line(tmp_path):
    from typer.testing import CliRunner

    from tooluse.plugins.robots.ros.cli import run_app

    skill = tmp_path / "s.json"
    skill.write_text("{}")
    for args, msg in [(["--robot", "baxter"], "expected ros1:NAME or ros2:NAME"),
                      (["--robot", "ros1:baxter", "--speed", "1.5"], "--speed must lie in (0, 1]"),
                      (["--robot", "ros1:baxter", "--robot-param", "arm"], "expected KEY=VALUE"),
                      (["--robot", "ros1:baxter", "--robot-param", "arm=middle"], "arm must be 'left' or 'right'")]:
        res = CliRunner().invoke(run_app, [str(skill), *args])
        assert res.exit_code == 2, (args, res.output)
        lines = res.output.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("error: ") and msg in lines[0], (args, res.output)


def test_a_stand_in_refuses_and_reorders_goals_as_a_controller_does():
    """plan_from_goal (both stand-ins' drivers): wrong joint names and non-increasing times or a joint past
    its limit are refused with the kind a controller reports; the driver's joint order is put into the
    model's; a first point later than 0 starts from where the arm is."""
    from types import SimpleNamespace

    from tooluse.plugins.robots import ur5e
    from tooluse.plugins.robots.ros.standin import GoalRefused, plan_from_goal

    model = ur5e.create()
    names = tuple(model.joint_names)
    here = np.asarray(model.home, dtype=float)
    ctl = SimpleNamespace(state=lambda: (here, np.zeros(6)), driver=None)  # a driver counting as the model
    q1 = here + 0.05
    rev = list(reversed(names))
    traj, start = plan_from_goal(rev, [(1.0, list(reversed(q1)), [])], 0.0, names, model, ctl)
    assert start is None and np.allclose(traj.t, [0.0, 1.0])
    assert np.allclose(traj.q[0], here) and np.allclose(traj.q[1], q1) and np.allclose(traj.qd, 0.0)
    with pytest.raises(GoalRefused) as e:
        plan_from_goal(["a"] * 6, [(1.0, q1, [])], 0.0, names, model, ctl)
    assert e.value.kind == "joints"
    with pytest.raises(GoalRefused) as e:
        plan_from_goal(names, [(1.0, q1, []), (1.0, q1, [])], 0.0, names, model, ctl)
    assert e.value.kind == "goal"
    past = q1.copy()
    past[2] = model.upper[2] + 0.1
    with pytest.raises(GoalRefused, match="outside the joint limits"):
        plan_from_goal(names, [(1.0, past, [])], 0.0, names, model, ctl)
    assert plan_from_goal(names, [(0.0, here, []), (1.0, q1, [])], 12.5, names, model, ctl)[1] == 12.5
    # a driver that counts the joints otherwise (the youBot's): its goal is read back into the model's
    from tooluse.plugins.robots.ros.backend import DriverConfig

    ctl.driver = DriverConfig("/j", "/a", names, (0.1,) * 6, "", (-1.0, 1.0, 1.0, 1.0, 1.0, -1.0))
    traj, _ = plan_from_goal(names, [(0.0, ctl.driver.to_driver(here), []), (1.0, ctl.driver.to_driver(q1), [0.2] * 6)],
                             0.0, names, model, ctl)
    assert np.allclose(traj.q, [here, q1]) and np.allclose(traj.qd[1], [-0.2, 0.2, 0.2, 0.2, 0.2, -0.2])

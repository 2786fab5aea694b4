"""The ROS 1 back-ends against a real roscore on loopback and stand-in drivers (the project's
pybullet arm behind the drivers' topics and action): the robot contract through the middleware,
and ``tooluse run``'s safety (refusal before motion, dry run, confirmation, lost driver, tracking
fault). The learned pushes end to end are slow (``-m slow``; benchmarks/bench_ros.py)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from tooluse.plugins.robots.ros._ros1_env import available

REASON = available()
if REASON is not None:
    pytest.skip(f"ROS 1 middleware absent: {REASON}", allow_module_level=True)

from tooluse.core.documents import Pose  # noqa: E402
from tooluse.plugins.robots.ros.backend import MotionStopped, RobotConnectionError  # noqa: E402
from tooluse.plugins.robots.ros.motion import joint_move  # noqa: E402
from tooluse.plugins.robots.ros.profiles import resolve  # noqa: E402
from tooluse.plugins.robots.ros.testing import StandIn, free_port, shared_roscore  # noqa: E402

TOOLUSE = [sys.executable, "-m", "tooluse.core"]


def NS(ns):
    """Driver names under a namespace, so stand-ins of the same robot never share a topic."""
    return {"joint_states": f"/{ns}/joint_states", "action": f"/{ns}/arm_controller/follow_joint_trajectory"}


@pytest.fixture(scope="module")
def core():
    return shared_roscore()  # one master per test process (rospy's one node per process)


@pytest.fixture(scope="module")
def youbot(core, tmp_path_factory):
    with StandIn("ros1", "youbot", env=core.env, workdir=tmp_path_factory.mktemp("youbot"), camera=True,
                 **NS("shared")) as s:
        yield s


def _move(r, q0, delta):
    return joint_move(q0, np.clip(q0 + delta, r.lower, r.upper), r.limits, 0.5)


@pytest.mark.parametrize("name, arm", [("baxter", "left"), pytest.param("ur5e", None, marks=pytest.mark.slow)])
def test_contract_through_roscore(core, tmp_path, name, arm):
    """Joint states in, a FollowJointTrajectory out, through roscore and the driver's own names."""
    with StandIn("ros1", name, env=core.env, arm=arm, workdir=tmp_path) as s:
        _contract(s, resolve(f"ros1:{name}", master_uri=core.uri, **({"arm": arm} if arm else {})).connect(10))


def test_contract_through_roscore_youbot(core, youbot):
    _contract(youbot, resolve("ros1:youbot", master_uri=core.uri, **NS("shared")).connect(10))


def test_the_youbot_stand_in_counts_its_joints_as_the_driver_does(core, youbot):
    """Its joint states are in the driver's counting (zero at each stop, joints 1 and 5 about -z), not
    the model's: read raw, the arm (near home, wherever the tests before left it) is at the driver's
    numbers, which only the back-end's map (tests/test_ros_youbot_joints.py) turns back into the model's."""
    r = resolve("ros1:youbot", master_uri=core.uri, **NS("shared")).connect(10)
    try:
        raw, _ = r.transport.latest()
        q = r.joint_state()
        np.testing.assert_allclose(raw, r.config.to_driver(q), atol=1e-9)
        assert np.abs(q - r.home).max() < 0.2 and np.abs(raw - q).max() > 1.0
        assert np.all(raw[[0, 1, 3, 4]] >= 0.0) and raw[2] <= 0.0  # joints 1, 2, 4, 5 count up from a stop, 3 down
    finally:
        r.disconnect()


def _contract(s, r):
    """The arm's joints from its joint states, one trajectory through its action, read back."""
    before = len(s.events())
    try:
        q0 = r.joint_state()
        assert q0.shape == (r.dof,) and np.abs(q0 - r.home).max() < 0.02  # every stand-in starts at home
        traj = _move(r, q0, np.full(r.dof, 0.05) * np.where(np.arange(r.dof) % 2, 1, -1))
        rep = r.follow(traj)
        q1 = r.joint_state()
        assert np.abs(q1 - traj.q[-1]).max() < 0.02, (q1, traj.q[-1])
        assert rep.first_motion_at is not None and rep.first_motion_at - rep.sent_at < 0.5
        assert rep.max_tracking_error_rad < np.deg2rad(2.0) and len(rep.samples) > 10
        ts = [t for t, _ in rep.samples]
        assert np.all(np.diff(ts) > 0)
        kinds = [e["event"] for e in s.events()[before:]]
        assert kinds[:3] == ["goal", "first_motion", "done"]
    finally:
        r.disconnect()


def test_contract_through_roscore_with_a_stock_ros_description(core, tmp_path):
    """``ros1:urdf`` as a user takes it with a vendor's ROS description (UFactory's xArm 6 as
    pybullet_data ships it: package:// meshes, a <transmission> per joint): the model loads,
    and its joints go through the driver's topics and action (a stand-in on the same file)."""
    import pybullet_data

    path = os.path.join(pybullet_data.getDataPath(), "xarm", "xarm6_robot.urdf")
    if not os.path.exists(path):
        pytest.skip("pybullet_data without xarm/xarm6_robot.urdf")
    params = {"path": path, "flange_link": "link6"}
    extra = [x for k, v in params.items() for x in ("--robot-param", f"{k}={v}")]
    with StandIn("ros1", "urdf", env=core.env, workdir=tmp_path, extra=extra, **NS("xarm")) as s:
        r = resolve("ros1:urdf", master_uri=core.uri, **params, **NS("xarm"))
        assert r.joint_names == tuple(f"joint{i}" for i in range(1, 7)) and r.config.joint_names == r.joint_names
        _contract(s, r.connect(10))


def test_driver_without_the_arms_joints_is_reported(core, youbot):
    r = resolve("ros1:youbot", master_uri=core.uri, joint_names="a1,a2,a3,a4,a5", joint_states="/shared/joint_states")
    with pytest.raises(RobotConnectionError, match=r"no joint states with joints \['a1'.* on /shared/joint_states within 1 s"):
        r.connect(1.0)
    r = resolve("ros1:youbot", master_uri=core.uri, joint_states="/shared/joint_states",
                action="/shared/nothing/follow_joint_trajectory")
    with pytest.raises(RobotConnectionError, match="no FollowJointTrajectory action server at /shared/nothing"):
        r.connect(1.0)


def test_follow_refuses_when_the_arm_is_not_at_the_start(core, youbot):
    r = resolve("ros1:youbot", master_uri=core.uri, **NS("shared")).connect(10)
    try:
        q0 = r.joint_state()
        traj = _move(r, q0 + [0.0, 0.2, 0.0, 0.0, 0.0], np.full(r.dof, 0.05))
        with pytest.raises(MotionStopped, match="not at the trajectory's start: joint arm_joint_2 is 11.5 deg away"):
            r.follow(traj)
    finally:
        r.disconnect()


# ----------------------------------------------------------------------------- tooluse run (a subprocess)


def _trajectory_file(path: Path, robot_name: str, joints: np.ndarray) -> Path:
    r = resolve(robot_name)
    poses = [dict(Pose.from_matrix(T).model_dump(mode="json"), component="functional")
             for T in r.T_world_base @ r.model.fk(np.clip(joints, r.lower, r.upper))]
    path.write_text(json.dumps({"format": "tooluse.trajectory/1", "frame": "world", "poses": poses,
                                "robot": robot_name, "joints": joints.tolist(), "joint_names": list(r.joint_names)}))
    return path


def PARAMS(ns):
    return [x for k, v in NS(ns).items() for x in ("--robot-param", f"{k}={v}")]


def _run(core, *args, stdin=subprocess.DEVNULL, background=False):
    cmd = TOOLUSE + ["run", *map(str, args)]
    if background:
        return subprocess.Popen(cmd, env=core.env, stdin=stdin, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return subprocess.run(cmd, env=core.env, stdin=stdin, capture_output=True, text=True, timeout=120)


def _line(joints_from, j, to, n=30):
    q = np.repeat(np.asarray(joints_from, float)[None], n, axis=0)
    q[:, j] = np.linspace(joints_from[j], to, n)
    return q


def test_run_refuses_a_joint_past_its_limit_before_anything_moves(core, youbot, tmp_path):
    r = resolve("ros1:youbot")
    q = _line(r.home, 1, r.upper[1] + 0.1)
    traj = _trajectory_file(tmp_path / "t.json", "ros1:youbot", q)
    before = len(youbot.events())
    res = _run(core, traj, "--robot", "ros1:youbot", "--yes", "--preview-dir", tmp_path / "p", *PARAMS("shared"))
    assert res.returncode == 1, res.stderr
    err = res.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: refused (") and "joint_limit" in err[0].split(")")[0]
    assert "joint arm_joint_2 reaches 1.6708 rad" in err[0] and "nothing moved" in err[0]
    assert [e["event"] for e in youbot.events()[before:]] == []  # no goal reached the driver
    assert (tmp_path / "p" / "preview.png").is_file()


def test_dry_run_previews_and_moves_nothing(core, youbot, tmp_path):
    r = resolve("ros1:youbot")
    traj = _trajectory_file(tmp_path / "t.json", "ros1:youbot", _line(r.home, 0, r.home[0] + 0.3))
    before = len(youbot.events())
    res = _run(core, traj, "--robot", "ros1:youbot", "--dry-run", "--preview-dir", tmp_path / "p", *PARAMS("shared"))
    assert res.returncode == 0, res.stderr
    assert "dry run: all checks passed; nothing moved" in res.stdout
    for f in ("preview.png", "joints.png", "preview.json"):
        assert (tmp_path / "p" / f).stat().st_size > 0
    prev = json.loads((tmp_path / "p" / "preview.json").read_text())
    assert prev["joint_names"][0] == "arm_joint_1" and prev["violations"] == [] and prev["motion_s"] > 1.0
    # unconfirmed (no terminal to answer): nothing moves either
    res = _run(core, traj, "--robot", "ros1:youbot", "--preview-dir", tmp_path / "p", *PARAMS("shared"))
    assert res.returncode == 1 and res.stderr.strip() == "error: not confirmed: nothing moved"
    assert [e["event"] for e in youbot.events()[before:]] == []


def _line_move(r, j, by, speed=0.1):
    from tooluse.plugins.robots.ros.motion import time_trajectory

    q0 = r.joint_state()
    return time_trajectory(_line(q0, j, q0[j] + by), r.limits, speed)


def test_killing_the_driver_mid_motion_stops_follow_with_a_clear_error(core, tmp_path):
    import threading

    with StandIn("ros1", "youbot", env=core.env, workdir=tmp_path, **NS("kill")) as s:
        r = resolve("ros1:youbot", master_uri=core.uri, **NS("kill")).connect(10)
        try:
            traj = _line_move(r, 0, 0.3)
            stops = []

            def killer():
                s.wait_for("first_motion", 30)
                time.sleep(0.3)
                stops.append(time.time())
                s.kill()

            threading.Thread(target=killer, daemon=True).start()
            with pytest.raises(RobotConnectionError, match=r"joint states stopped arriving on /kill/joint_states .* sent the stop command"):
                rep = r.follow(traj, on_stop=lambda reason, at: stops.append(at))
                print("follow returned", rep)
            assert 0.0 < stops[1] - stops[0] < 1.0  # the stop command within a second of the driver's death
        finally:
            r.disconnect()


def test_tracking_fault_stops_follow(core, tmp_path):
    with StandIn("ros1", "youbot", env=core.env, workdir=tmp_path, jolt_at=0.8, **NS("jolt")) as s:
        r = resolve("ros1:youbot", master_uri=core.uri, **NS("jolt")).connect(10)
        try:
            stops = []
            with pytest.raises(MotionStopped, match="tracking error of joint arm_joint_1 reached .* stopped the arm"):
                r.follow(_line_move(r, 0, 0.3), on_stop=lambda reason, at: stops.append(at))
            time.sleep(0.3)
            ev = {e["event"]: e for e in s.events()}
            assert 0.0 < stops[0] - ev["jolt"]["time"] < 0.2 and ev["cancel"]["time"] >= stops[0]
            assert "done" not in ev
        finally:
            r.disconnect()


@pytest.mark.slow
def test_killing_the_driver_mid_motion_ends_the_run_with_a_clear_error(core, tmp_path):
    r = resolve("ros1:youbot")
    traj = _trajectory_file(tmp_path / "t.json", "ros1:youbot", _line(r.home, 0, r.home[0] + 0.3))
    with StandIn("ros1", "youbot", env=core.env, workdir=tmp_path, **NS("clikill")) as s:
        proc = _run(core, traj, "--robot", "ros1:youbot", "--yes", "--preview-dir", tmp_path / "p", *PARAMS("clikill"),
                    background=True)
        first = s.wait_for("goal", 60, proc)
        deadline = time.monotonic() + 10
        while len([e for e in s.events() if e["event"] == "goal"]) < 2 and time.monotonic() < deadline:
            time.sleep(0.02)  # the second goal is the skill's motion (the first moved to its start)
        time.sleep(0.5)
        killed = time.time()
        s.kill()
        out, err = proc.communicate(timeout=30)
        ended = time.time()
    assert first and proc.returncode == 1, (out, err, s.events())
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: joint states stopped arriving on /clikill/joint_states")
    assert "sent the stop command" in lines[0]
    assert ended - killed < 5.0
    run = json.loads((tmp_path / "p" / "run.json").read_text())
    assert run["stop_reason"].startswith("joint states stopped arriving") and run["stopped_at"] - killed < 1.0


@pytest.mark.slow
def test_tracking_fault_stops_the_arm(core, tmp_path):
    r = resolve("ros1:youbot")
    traj = _trajectory_file(tmp_path / "t.json", "ros1:youbot", _line(r.home, 0, r.home[0] + 0.3))
    with StandIn("ros1", "youbot", env=core.env, workdir=tmp_path, jolt_at=1.0, **NS("clijolt")) as s:
        res = _run(core, traj, "--robot", "ros1:youbot", "--yes", "--preview-dir", tmp_path / "p", *PARAMS("clijolt"))
        time.sleep(0.3)
        events = s.events()
    assert res.returncode == 1, res.stderr
    assert res.stderr.startswith("error: tracking error of joint arm_joint_1 reached "), res.stderr
    jolt = next(e for e in events if e["event"] == "jolt")
    run = json.loads((tmp_path / "p" / "run.json").read_text())
    assert 0.0 < run["stopped_at"] - jolt["time"] < 0.2  # fault to stop command
    cancel = next(e for e in events if e["event"] == "cancel")
    assert cancel["time"] >= run["stopped_at"]


@pytest.mark.slow
def test_no_master_is_a_clear_error(tmp_path):
    env = {**os.environ, "ROS_MASTER_URI": f"http://127.0.0.1:{free_port()}", "ROS_IP": "127.0.0.1"}
    res = subprocess.run(TOOLUSE + ["run", str(tmp_path / "x.json"), "--robot", "ros1:youbot", "--yes"], env=env,
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 1
    assert res.stderr.strip().startswith("error: no ROS master answers at http://127.0.0.1:")


# ----------------------------------------------------------------------------- tooluse record


def test_record_with_scripted_key_presses_writes_keyframes_from_forward_kinematics(core, youbot, tmp_path):
    from tooluse.core import se3
    from tooluse.core.documents import Demonstrations
    from tooluse.plugins.robots.ros.record import Recorder, scripted

    r = resolve("ros1:youbot", master_uri=core.uri, **NS("shared")).connect(10)
    G = se3.transform_from(p=[0.0, 0.0, 0.1])
    try:
        q0 = r.joint_state()
        targets = [q0, q0 + [0.15, 0, 0, 0, 0], q0 + [0.15, 0.1, 0, 0, 0]]
        moved = []

        def hand(q):  # the person's hand moving the arm: here a trajectory to the stand-in
            def move():
                now = r.joint_state()
                if np.abs(now - q).max() > 1e-3:
                    r.follow(joint_move(now, q, r.limits, 0.5))
                moved.append(r.joint_state())
            return move

        lines = ["", "0.40 0.02 0.02 30", "", "", "x", "", ".", "", "0.45 0.02 0.02 30", "q"]
        read = scripted(lines, {2: hand(targets[0]), 3: hand(targets[1]), 5: hand(targets[2])})
        said = []
        doc = Recorder(r, G).record("push", "rake", "block", 2, said.append, read)
    finally:
        r.disconnect()
    assert isinstance(doc, Demonstrations) and len(doc.demonstrations) == 1  # 'q' stopped before the second
    d = doc.demonstrations[0]
    assert len(d.tool_keyframes) == 4  # Enter, Enter, 'x' (any key but '.' and 'q' records), Enter
    for pose, q in zip([d.tool_keyframes[0], d.tool_keyframes[1], d.tool_keyframes[3]], moved):
        assert np.allclose(pose.matrix(), r.T_world_base @ r.fk(q) @ G, atol=1e-6)
    assert np.allclose(d.manipulandum_start.position, [0.40, 0.02, 0.02])
    assert np.isclose(np.rad2deg(se3.so3_log(d.manipulandum_goal.matrix()[:3, :3])[2]), 30.0)
    assert any("keyframe 4 recorded" in s for s in said)


# ----------------------------------------------------------------------------- cameras


def test_depth_camera_topics_from_the_stand_in(core, youbot):
    from tooluse.plugins.robots.ros.camera import subscribe_ros1, wait
    from tooluse.plugins.robots.ros.testing import assert_standin_depth_frame

    assert_standin_depth_frame(wait(subscribe_ros1(master_uri=core.uri), 30))

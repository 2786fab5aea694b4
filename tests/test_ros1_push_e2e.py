"""End to end through ROS 1 (slow; benchmarks/bench_ros.py runs it over several seeds): a learned
push through ros1:baxter and ros1:youbot leaves the block within 1 cm of the goal in the
stand-in's physics."""

from __future__ import annotations

import pytest

from tooluse.plugins.robots.ros._ros1_env import available

REASON = available()
if REASON is not None:
    pytest.skip(f"ROS 1 middleware absent: {REASON}", allow_module_level=True)

from tooluse.plugins.robots.ros.testing import push_trial, shared_roscore  # noqa: E402


@pytest.fixture(scope="module")
def core():
    return shared_roscore()


@pytest.mark.slow
@pytest.mark.parametrize("robot, arm", [("baxter", "left"), ("youbot", None)])
def test_learned_push_through_ros1_reaches_the_goal(core, tmp_path, robot, arm):
    r = push_trial("ros1", robot, 1, tmp_path, core.env, arm=arm)
    assert r["returncode"] == 0, r["stderr"]
    assert r["moved_cm"] > 5.0 and r["error_cm"] < 1.0, r
    assert r["latency_s"] < 1.0


@pytest.mark.slow
def test_a_run_through_ros1_is_recorded(core, tmp_path):
    """``tooluse run --record``: the recording holds the joint states the stand-in sent back, the
    scene and the goal, and the arm moves in it."""
    import numpy as np

    from tooluse.core.recording import load_recording

    path = tmp_path / "run.rec"
    r = push_trial("ros1", "youbot", 1, tmp_path, core.env, extra=["--record", str(path)])
    assert r["returncode"] == 0, r["stderr"]
    rec = load_recording(path)
    assert rec.kind == "run" and rec.figures["joint_state_samples"] > 10
    assert {"block", "tool"} <= {b.name for b in rec.bodies} and rec.markers
    moving = [b.poses.array() for b in rec.bodies if b.name.startswith("youbot/") and b.poses.shape[0] > 1]
    assert moving and max(np.linalg.norm(P[-1, :3] - P[0, :3]) for P in moving) > 0.05

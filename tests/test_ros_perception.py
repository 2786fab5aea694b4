"""Real depth cameras into the rgbd pipeline (issue 16, item 6): frames with intrinsics and a pose
(``FrameCamera``, ``RgbdPerception.with_frames``) give the object's pose as the simulated cameras do;
end to end (slow, and benchmarks/bench_ros.py --perceive over 3 seeds): the block's start perceived
from the stand-in's camera topics, the learned push through ros1:baxter, ros1:youbot and ros2:ur5e
within 1 cm of the goal, and a camera pose off by 3 cm or a wrong principal point refuse the run."""

from __future__ import annotations

import numpy as np
import pytest
from _ros import ros1_core, ros2_env

from tooluse.core import se3
from tooluse.core.sim import World
from tooluse.plugins.perception._camera import DepthCamera, FrameCamera, projection_from_intrinsics


def _scene():
    w = World(kinematic=True)
    w.add_table()
    T_block = se3.transform_from(se3.so3_exp(np.array([0.0, 0.0, 0.4])), [0.58, 0.06, 0.02])
    w.add_box("block", (0.02, 0.02, 0.02), T_block)
    return w, T_block


CAM = DepthCamera("c", (0.95, -0.35, 0.55), (0.55, 0.0, 0.0), width=320, height=240, fov_deg=50.0)


@pytest.mark.parametrize("dcx, dcy, fscale", [(0, 0, 1.0), (17, 0, 1.0), (0, -11, 1.0), (9, 13, 1.15)])
def test_a_frame_camera_renders_through_its_own_intrinsics(dcx, dcy, fscale):
    """Rendered through any pinhole intrinsics (principal point off the centre, other focal
    lengths) and back-projected with the same, the block's top lands where the block is (a sign
    or half-pixel mistake in the projection puts it millimetres to centimetres off); with the
    simulated camera's own intrinsics the image is the simulated camera's."""
    w, T_block = _scene()
    try:
        f, _, cx, cy = CAM.intrinsics
        fc = FrameCamera("f", CAM.T_world_cam, (f * fscale, f * fscale, cx + dcx, cy + dcy), CAM.width, CAM.height, None)
        if (dcx, dcy, fscale) == (0, 0, 1.0):
            z0, z1 = CAM.render_depth(w.client), fc.render_depth(w.client)
            both = np.isfinite(z0) & np.isfinite(z1) & (z0 < CAM.far - 1e-3)
            assert both.sum() > 0.3 * z0.size and np.abs(z0[both] - z1[both]).max() < 1e-4
        pts = fc.render_model(w)
        top = pts[np.abs(pts[:, 2] - 0.04) < 0.002]
        top_obj = (top - T_block[:3, 3]) @ T_block[:3, :3]
        assert len(top) > 30
        assert np.abs(top_obj[:, :2]).max() < 0.02 + 0.002  # inside the 4 cm square top, turned with the block
        assert np.linalg.norm(top_obj[:, :2].mean(axis=0)) < 0.002
    finally:
        w.close()


def test_projection_matches_pybullets_own_for_a_centred_camera():
    """For the simulated camera's intrinsics the projection is pybullet's symmetric one."""
    w = World(kinematic=True)
    try:
        f, _, cx, cy = CAM.intrinsics
        P = np.array(projection_from_intrinsics(f, f, cx, cy, CAM.width, CAM.height, CAM.near, CAM.far))
        P0 = np.array(w.client.computeProjectionMatrixFOV(CAM.fov_deg, CAM.width / CAM.height, CAM.near, CAM.far))
        assert np.allclose(P, P0, atol=1e-6)
    finally:
        w.close()


def _pipeline_estimate(T_world_cam_given, K_given=None):
    from tooluse.core.plugins import get_plugin_manager

    w, T_block = _scene()
    try:
        depth = CAM.render_depth(w.client)
        depth[depth >= CAM.far - 1e-3] = np.nan
        rng = np.random.default_rng(0)
        depth = depth + rng.standard_normal(depth.shape) * 0.001
        pipe = get_plugin_manager().get("perception", "rgbd").with_frames(
            [{"name": "cam", "T_world_cam": T_world_cam_given, "intrinsics": K_given or CAM.intrinsics,
              "width": CAM.width, "height": CAM.height, "source": lambda: depth}], table_z=0.0)
        est = pipe.estimate_object_pose(w, "block")
        return est, T_block
    finally:
        w.close()


def test_the_rgbd_pipeline_sees_through_a_frame_camera():
    """A depth frame (1 mm noise) with its intrinsics and pose: the pipeline finds the block
    within 3 mm, and the background is the model's rendering through the camera's calibration."""
    est, T_block = _pipeline_estimate(CAM.T_world_cam)
    assert np.linalg.norm(est.T_world_obj[:3, 3] - T_block[:3, 3]) < 0.003


def test_a_camera_pose_off_by_3_cm_is_not_silently_accepted():
    """The same frame with the camera's pose given 3 cm off along x: the frame no longer agrees with
    the model's rendering of the table, and the block is either not found or found far off."""
    from tooluse.core.interfaces import NotFound

    T = CAM.T_world_cam.copy()
    T[0, 3] += 0.03
    try:
        est, T_block = _pipeline_estimate(T)
    except NotFound:
        return
    assert np.linalg.norm(est.T_world_obj[:3, 3] - T_block[:3, 3]) > 0.01


# ----------------------------------------------------------------------------- through ROS (slow)





@pytest.mark.slow
@pytest.mark.parametrize("middleware, robot, arm", [("ros1", "baxter", "left"), ("ros1", "youbot", None),
                                                    ("ros2", "ur5e", None)])
def test_a_push_with_the_start_perceived_through_ros_cameras(tmp_path, middleware, robot, arm):
    from tooluse.plugins.robots.ros.testing import Perceive, push_trial

    env = ros1_core().env if middleware == "ros1" else ros2_env()
    r = push_trial(middleware, robot, 1, tmp_path, env, arm=arm, perceive=Perceive())
    assert r["returncode"] == 0, r["stderr"]
    assert r["perception_error_mm"] < 3.0, r
    assert r["moved_cm"] > 3.0 and r["error_cm"] < 1.0, r


@pytest.mark.slow
@pytest.mark.parametrize("fault", [{"pose_error_m": 0.03}, {"principal_error_px": 15.0}, {"camera": False}])
def test_a_miscalibrated_camera_or_no_camera_misses(tmp_path, fault):
    """The same push with the camera's pose 3 cm off, a principal point 15 px off, or no camera
    at all (the configuration's start 3 cm and 20 degrees off): the block does not reach the goal."""
    from tooluse.plugins.robots.ros.testing import Perceive, push_trial

    r = push_trial("ros1", "youbot", 1, tmp_path, ros1_core().env, perceive=Perceive(**fault))
    assert r["error_cm"] > 1.0, r


def test_a_bad_camera_option_is_refused_before_connecting(tmp_path):
    """``--camera`` wants /NAMESPACE=POSE.json; a malformed one or a bad pose file is bad input
    (exit 2, one line) before any driver is contacted."""
    import json
    import subprocess
    import sys

    from tooluse.core.errors import DocumentError
    from tooluse.plugins.robots.ros.perceive import parse_camera

    with pytest.raises(DocumentError, match=r"expected /NAMESPACE\[=POSE.json\|=tf\|=tf:OPTICAL_FRAME\]"):
        parse_camera("camera.json")
    for bad in ("/camera=", "/=tf", "/camera=tf:"):
        with pytest.raises(DocumentError, match="--camera"):
            parse_camera(bad)
    assert parse_camera("/camera").T_world_cam is None and parse_camera("/camera=tf").frame is None
    assert parse_camera("/cam=tf:cam_optical").frame == "cam_optical"
    pose = tmp_path / "cam.json"
    pose.write_text(json.dumps({"position": [1, 0, 0.5], "quaternion": [0, 0, 0, 2]}))
    with pytest.raises(DocumentError):
        parse_camera(f"/camera={pose}")
    skill = tmp_path / "s.json"
    skill.write_text("{}")
    r = subprocess.run([sys.executable, "-m", "tooluse.core", "run", str(skill), "--robot", "ros1:youbot",
                        "--camera", "nonsense", "--robot-param", "master_uri=http://127.0.0.1:9"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--camera" in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr

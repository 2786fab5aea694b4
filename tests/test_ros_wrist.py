"""A wrist camera on a moving arm through ROS (issue 16): the stand-ins publish the arm's links on /tf
(robot_state_publisher's part, stamped with the joint states) and a depth camera mounted on the
wrist link; the camera pose chained from tf at the image header's stamp is the true one while the
arm swings, the newest transform (the lookup tf.py did before) is off by the arm's motion since the
image; a future stamp is waited for, an old one refused. Over a real roscore and Cyclone DDS.

In its own module: a second stand-in on the same roscore (test_ros_tf.py's scene, the same youBot
frame names) would publish the same links on /tf, as two robots without a tf prefix would.
(Figures: benchmarks/bench_ros_wrist.py, the perceived block through the wrist camera.)"""

from __future__ import annotations

import numpy as np
import pytest
from _ros import ros1_core, ros2_env

from tooluse.plugins.robots.ros.tf import CACHE_S, TfExtrapolation

# ----------------------------------------------------------------------------- a wrist camera on a moving arm

WRIST = [("ros1", "youbot"), ("ros2", "ur5e")]


@pytest.fixture(scope="module", params=WRIST, ids=[f"{m}:{r}" for m, r in WRIST])
def wrist_swing(request, tmp_path_factory):
    """A stand-in with a depth camera on the arm's wrist link, the back-end connected, tf and the
    camera listened to while joint 1 swings 0.5 rad out and back (testing.record_wrist_swing);
    then the newest transform once the arm is still again."""
    import os

    from tooluse.core.plugins import get_plugin_manager
    from tooluse.plugins.robots.ros import camera as C
    from tooluse.plugins.robots.ros.profiles import resolve
    from tooluse.plugins.robots.ros.testing import StandIn, record_wrist_swing, wrist_camera_args
    from tooluse.plugins.robots.ros.tf import listen

    mw, robot = request.param
    model = get_plugin_manager().get("robots", robot).create()
    ns = {"joint_states": f"/wrist_{robot}/joint_states", "action": f"/wrist_{robot}/ctrl/follow_joint_trajectory"}
    if mw == "ros1":
        core = ros1_core()
        env, params, extra = core.env, {"master_uri": core.uri}, []
    else:
        env = ros2_env()
        domain = 200 + os.getpid() % 30  # not the default domain (nor the contract tests') another ROS 2 run may use
        os.environ.update({k: v for k, v in env.items() if k == "CYCLONEDDS_URI"})
        params, extra = {"domain_id": domain}, ["--domain-id", str(domain)]
    # /tf with every joint state (100 Hz), as a driver-rate robot_state_publisher: the buffer's error is then
    # the interpolation over 10 ms; at the stand-ins' default 50 Hz one youBot frame was 0.52 mm off
    with StandIn(mw, robot, env=env, workdir=tmp_path_factory.mktemp("wrist"),
                 extra=wrist_camera_args(model) + extra + ["--tf-rate", "100"], **ns) as s:
        r = resolve(f"{mw}:{robot}", **params, **ns).connect(20)
        tree = listen(r)
        get = (C.subscribe_ros1(master_uri=core.uri) if mw == "ros1" else C.subscribe_ros2(domain_id=params["domain_id"]))
        try:
            assert C.wait(get, 20) is not None, "no frame from the wrist camera"
            rec = record_wrist_swing(s, r, tree, get)
            frame_id = rec[-1]["frame_id"]
            T_end = r.T_world_base @ tree.lookup(r.config.tf_base, frame_id)
            yield {"name": f"{mw}:{robot}", "frames": rec, "T_newest_end": T_end, "tree": tree, "robot": r,
                   "frame_id": frame_id}
        finally:
            getattr(get, "close", lambda: None)()
            tree.close()
            r.disconnect()


def _moving(frames, T_end, moved_m=0.01):
    return [f for f in frames if np.linalg.norm(f["T_true"][:3, 3] - T_end[:3, 3]) > moved_m]


def test_a_wrist_cameras_pose_at_the_image_stamp_is_the_true_one(wrist_swing):
    """Every frame of the swing (about 10 per second, most while the arm moves): the camera pose
    chained over /tf (the stand-in's links at its joint states' stamps, interpolated) and
    /tf_static (the mount) at the image header's stamp is the pose the stand-in rendered it from
    (pybullet's link pose) within 0.5 mm and 0.1 degrees (seen: 0.02-0.06 mm; under load the
    stand-in's joint states, and so its /tf, come farther apart than 10 ms and the interpolation
    between them is off by the arm's acceleration; without interpolation (the older sample)
    2-3 mm)."""
    from tooluse.plugins.robots.ros.testing import pose_error

    frames, T_end = wrist_swing["frames"], wrist_swing["T_newest_end"]
    assert wrist_swing["frame_id"] == "camera_depth_optical_frame"
    assert len(_moving(frames, T_end)) >= 5, (wrist_swing["name"], len(frames))
    errs = np.array([pose_error(f["T_at_stamp"], f["T_true"]) for f in frames])
    print(f"{wrist_swing['name']}: {len(frames)} frames, at the image stamp: max {1000 * errs[:, 0].max():.4f} mm, "
          f"{errs[:, 1].max():.4f} deg")
    assert errs[:, 0].max() < 5e-4 and errs[:, 1].max() < 0.1, errs.max(axis=0)


def test_the_newest_transform_is_off_by_the_arms_motion_since_the_image(wrist_swing):
    """Broken on purpose, on the same recording: the newest transform instead of the one at the
    image's stamp. Looked up once the arm is still, it is the pose at the lookup (the last frame's
    true pose within 0.2 mm), so each moving frame is off by the arm's motion since it was taken:
    more than 1 cm, at most 0.5 mm from that motion, and several cm at the swing's far end.
    Looked up as each frame arrives (the old code, a few tens of ms after the image), it is still
    many times worse than the lookup at the stamp."""
    from tooluse.plugins.robots.ros.testing import pose_error

    frames, T_end = wrist_swing["frames"], wrist_swing["T_newest_end"]
    assert pose_error(T_end, frames[-1]["T_true"])[0] < 2e-4
    moving = _moving(frames, T_end)
    off = np.array([pose_error(T_end, f["T_true"])[0] for f in moving])
    motion = np.array([np.linalg.norm(f["T_true"][:3, 3] - frames[-1]["T_true"][:3, 3]) for f in moving])
    assert np.all(off > 0.01) and np.abs(off - motion).max() < 5e-4 and off.max() > 0.05, (off, motion)
    at_stamp = max(pose_error(f["T_at_stamp"], f["T_true"])[0] for f in frames)
    arrival = np.array([pose_error(f["T_newest"], f["T_true"])[0] for f in moving if f["T_newest"] is not None])
    print(f"{wrist_swing['name']}: newest after the swing: {1000 * off.min():.1f}-{1000 * off.max():.1f} mm; at arrival: "
          f"max {1000 * arrival.max():.2f} mm (at the stamp: {1000 * at_stamp:.4f} mm)")
    assert len(arrival) >= 3 and arrival.max() > max(5e-4, 5 * at_stamp), (arrival, at_stamp)


def test_a_stamp_past_the_newest_is_waited_for_and_one_too_old_refused(wrist_swing):
    """Over the middleware: a lookup 0.3 s ahead of now waits until the joint states' tf has
    caught up (the stand-in publishes at 100 Hz), one a minute ahead fails after its timeout
    saying so, one before the buffer's oldest fails at once."""
    import time

    tree, r, fid = wrist_swing["tree"], wrist_swing["robot"], wrist_swing["frame_id"]
    base = r.config.tf_base
    t0 = time.monotonic()
    tree.wait_chain(base, fid, 5.0, at=time.time() + 0.3)
    assert 0.2 < time.monotonic() - t0 < 5.0
    with pytest.raises(TfExtrapolation, match=r"would extrapolate into the future: .*\(waited 0.2 s\)"):
        tree.wait_chain(base, fid, 0.2, at=time.time() + 60.0)
    t0 = time.monotonic()
    with pytest.raises(TfExtrapolation, match="too old"):
        tree.wait_chain(base, fid, 5.0, at=time.time() - 2 * CACHE_S)
    assert time.monotonic() - t0 < 0.5

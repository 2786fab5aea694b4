"""A camera's pose from tf (issue 16): ``tf2_msgs/TFMessage`` on /tf_static and /tf chained from the
robot's base frame to the optical frame its CameraInfo names. The chain itself (pure), the stand-in's
chain over a real roscore equal to its true camera pose, a missing link named, and a wrong (turned)
mount making the perceived start worse. The buffer (pure, hypothesis): interpolation at a time,
errors outside the samples; the stand-ins' /tf (robot_state_publisher's part) and a wrist camera on
a moving arm over roscore and DDS: the pose at the image's stamp is the true one, the newest is off
by the arm's motion since. (ROS 2: tests/test_ros2_backend.py::test_depth_camera_topics_over_dds;
end to end with the pose from tf: the slow pushes here and benchmarks/bench_ros.py --perceive --tf.)"""

from __future__ import annotations

import numpy as np
import pytest
from _ros import ros1_core, ros2_env

from tooluse.core import se3
from hypothesis import given, settings
from hypothesis import strategies as st

from tooluse.plugins.robots.ros.tf import (CACHE_S, R_BODY_OPTICAL, TfError, TfExtrapolation, TransformTree,
                                           camera_chain, interpolate)


def _random_T(rng):
    return se3.transform_from(se3.so3_exp(rng.normal(size=3)), rng.normal(size=3))


def test_a_chain_through_the_common_ancestor():
    """world -> base -> camera_link -> optical and world -> table -> marker: any frame in any other
    is the product along the tree (up from the target, down to the source), whatever the order the
    transforms came in; a newer transform of a frame replaces the older."""
    rng = np.random.default_rng(0)
    T = {k: _random_T(rng) for k in ("world_base", "base_link", "link_opt", "world_table", "table_marker")}
    tree = TransformTree()
    tree.add("table", "marker", T["table_marker"])
    tree.add("camera_link", "optical", T["link_opt"], static=True)
    tree.add("/world", "base", T["world_base"])  # tf1's leading slash
    tree.add("base", "camera_link", np.eye(4))
    tree.add("base", "camera_link", T["base_link"], static=True)
    tree.add("world", "table", T["world_table"])
    T_base_opt, path = tree.chain("base", "optical")
    assert path == ["base", "camera_link", "optical"]
    assert np.allclose(T_base_opt, T["base_link"] @ T["link_opt"], atol=1e-12)
    T_marker_opt, path = tree.chain("marker", "/optical")
    want = se3.inv(T["world_table"] @ T["table_marker"]) @ T["world_base"] @ T["base_link"] @ T["link_opt"]
    assert path == ["marker", "table", "world", "base", "camera_link", "optical"] and np.allclose(T_marker_opt, want, atol=1e-12)
    assert np.allclose(tree.lookup("optical", "base"), se3.inv(T_base_opt), atol=1e-12)
    assert np.allclose(tree.lookup("base", "base"), np.eye(4))


def test_a_missing_link_names_the_frames():
    """The camera driver's frames without the mount (robot_state_publisher not running), or a frame
    nobody publishes: the error says which frames and what is known."""
    tree = TransformTree()
    for parent, child, T in camera_chain("base", np.eye(4))[1:]:  # no base -> camera_link
        tree.add(parent, child, T, static=True)
    tree.add("world", "base", np.eye(4))
    with pytest.raises(TfError, match=r"no chain from 'base' to 'camera_depth_optical_frame': 'base' hangs from "
                                      r"'world', 'camera_depth_optical_frame' from 'camera_link'"):
        tree.chain("base", "camera_depth_optical_frame")
    with pytest.raises(TfError, match=r"no frame 'cam_optical' on /tf or /tf_static \(frames seen: base, camera_depth"):
        tree.chain("base", "cam_optical")
    with pytest.raises(TfError, match=r"\(waited 0.1 s\)"):
        tree.wait_chain("base", "camera_depth_optical_frame", 0.1)


def test_the_camera_chain_is_a_mount_and_the_drivers_optical_frame():
    """What the stand-in publishes: three transforms whose product is the optical frame's pose; the
    last one is REP 103's optical rotation (z forward = the body's x, x right = the body's -y)."""
    rng = np.random.default_rng(1)
    T_base_opt = _random_T(rng)
    chain = camera_chain("base", T_base_opt)
    assert [(p, c) for p, c, _ in chain] == [("base", "camera_link"), ("camera_link", "camera_depth_frame"),
                                             ("camera_depth_frame", "camera_depth_optical_frame")]
    assert np.allclose(chain[0][2] @ chain[1][2] @ chain[2][2], T_base_opt, atol=1e-12)
    assert np.allclose(R_BODY_OPTICAL @ [0, 0, 1], [1, 0, 0]) and np.allclose(R_BODY_OPTICAL @ [1, 0, 0], [0, -1, 0])
    assert np.isclose(np.linalg.det(R_BODY_OPTICAL), 1.0)
    turned = camera_chain("base", T_base_opt, mount_error_deg=2.0)
    T_t = turned[0][2] @ turned[1][2] @ turned[2][2]
    assert np.isclose(np.rad2deg(se3.rotation_angle(T_t[:3, :3].T @ T_base_opt[:3, :3])), 2.0)


# ----------------------------------------------------------------------------- the buffer (pure)

_vec = st.lists(st.floats(-3.0, 3.0, allow_nan=False), min_size=3, max_size=3)


@settings(max_examples=60, deadline=None)
@given(w0=_vec, w1=_vec, p0=_vec, p1=_vec, t0=st.floats(-1e3, 1e3), dt=st.floats(1e-3, 10.0), u=st.floats(0.0, 1.0))
def test_interpolation_is_the_samples_at_the_ends_and_the_slerp_between(w0, w1, p0, p1, t0, dt, u):
    """At the two stamps the samples themselves; at a fraction u between them the translation
    (1-u) p0 + u p1 and the rotation R0 exp(u log(R0^T R1)) (the geodesic, written here with the
    project's so3 exp/log, not scipy's Slerp that the buffer uses)."""
    T0, T1 = se3.transform_from(se3.so3_exp(w0), p0), se3.transform_from(se3.so3_exp(w1), p1)
    t1 = t0 + dt
    assert np.allclose(interpolate(t0, T0, t1, T1, t0), T0, atol=1e-9)
    assert np.allclose(interpolate(t0, T0, t1, T1, t1), T1, atol=1e-9)
    R0, R1 = T0[:3, :3], T1[:3, :3]
    rel = se3.so3_log(R0.T @ R1)
    if np.linalg.norm(rel) > np.pi - 1e-3:  # half a turn: two geodesics, either is right
        return
    T = interpolate(t0, T0, t1, T1, t0 + u * dt)
    assert np.allclose(T[:3, :3], R0 @ se3.so3_exp(u * rel), atol=1e-7)
    assert np.allclose(T[:3, 3], (1 - u) * np.asarray(p0) + u * np.asarray(p1), atol=1e-7)


def test_a_lookup_at_a_time_chains_the_links_interpolated_and_the_static_ones_always():
    """A moving link (base -> wrist, samples at 10, 10.1, 10.2 s) and a static mount (wrist ->
    camera): at 10.05 s the product of the moving link at 10.05 s and the mount; the newest
    (at=None) uses the 10.2 s sample; outside the samples a named error, future or too old; a
    static frame alone holds at any time; samples older than CACHE_S behind the newest are dropped."""
    rng = np.random.default_rng(3)
    Ts = [_random_T(rng) for _ in range(3)]
    mount = _random_T(rng)
    tree = TransformTree()
    for k in (2, 0, 1):  # out of order, as messages may come
        tree.add("base", "wrist", Ts[k], stamp=10.0 + 0.1 * k)
    tree.add("wrist", "camera", mount, static=True, stamp=0.0)
    want = interpolate(10.0, Ts[0], 10.1, Ts[1], 10.05) @ mount
    assert np.allclose(tree.lookup("base", "camera", 10.05), want, atol=1e-12)
    assert np.allclose(tree.lookup("base", "camera", 10.1), Ts[1] @ mount, atol=1e-12)
    assert np.allclose(tree.lookup("base", "camera"), Ts[2] @ mount, atol=1e-12)
    assert not np.allclose(tree.lookup("base", "camera", 10.05), tree.lookup("base", "camera"), atol=1e-3)
    assert tree.latest_time("base", "camera") == pytest.approx(10.2) and tree.latest_time("wrist", "camera") is None
    assert np.allclose(tree.lookup("wrist", "camera", 1e9), mount) and np.allclose(tree.lookup("camera", "wrist", -5.0), se3.inv(mount))
    with pytest.raises(TfExtrapolation, match=r"lookup at 10.500 s would extrapolate into the future: 'base' -> 'wrist' "
                                              r"is known from 10.000 to 10.200 s \(not yet received, 0.300 s past the newest\)") as exc:
        tree.lookup("base", "camera", 10.5)
    assert exc.value.future
    with pytest.raises(TfExtrapolation, match=r"lookup at 9.000 s is too old: .* \(1.000 s before the oldest kept; the buffer keeps 10 s\)") as exc:
        tree.lookup("base", "camera", 9.0)
    assert not exc.value.future
    tree.add("base", "wrist", Ts[0], stamp=10.0 + CACHE_S + 0.15)
    with pytest.raises(TfExtrapolation, match="too old"):
        tree.lookup("base", "camera", 10.1)
    assert np.allclose(tree.lookup("base", "camera", 10.2), Ts[2] @ mount)


def test_a_future_stamp_is_waited_for_and_an_old_one_fails_at_once():
    """wait_chain at a time past the newest sample: returns once a later sample has come (another
    thread adds it), fails after the timeout when none comes; a time before the oldest fails at
    once whatever the timeout (waiting cannot bring it back)."""
    import threading
    import time

    tree = TransformTree()
    tree.add("base", "wrist", np.eye(4), stamp=1.0)
    T2 = se3.transform_from(np.eye(3), [0.2, 0.0, 0.0])
    threading.Timer(0.2, lambda: tree.add("base", "wrist", T2, stamp=3.0)).start()
    t0 = time.monotonic()
    T, _ = tree.wait_chain("base", "wrist", 5.0, at=2.0)
    assert 0.15 < time.monotonic() - t0 < 3.0 and np.allclose(T[:3, 3], [0.1, 0, 0])
    with pytest.raises(TfExtrapolation, match=r"into the future.*\(waited 0.1 s\)"):
        tree.wait_chain("base", "wrist", 0.1, at=4.0)
    t0 = time.monotonic()
    with pytest.raises(TfExtrapolation, match="too old"):
        tree.wait_chain("base", "wrist", 5.0, at=0.5)
    assert time.monotonic() - t0 < 0.5


@pytest.mark.parametrize("robot, base", [("ur5e", "base"), ("youbot", "arm_link_0"), ("baxter", "base")])
def test_the_descriptions_links_chain_to_the_models_forward_kinematics(robot, base):
    """What a stand-in publishes as robot_state_publisher (robot_state.LinkTransforms: fixed joints
    static, moving ones at the joints), its base link named as the driver's tf: the chain from the
    base frame to the flange is the model's FK at 20 random joint vectors within 1e-9."""
    from tooluse.core.plugins import get_plugin_manager
    from tooluse.plugins.robots.ros.robot_state import LinkTransforms

    model = get_plugin_manager().get("robots", robot).create()
    links = LinkTransforms(model.urdf_path, {model.base_link: base})
    tree = TransformTree()
    for parent, child, T in links.fixed():
        tree.add(parent, child, T, static=True)
    rng = np.random.default_rng(4)
    for k in range(20):
        q = rng.uniform(np.maximum(model.lower, -3), np.minimum(model.upper, 3))
        for parent, child, T in links.moving(dict(zip(model.joint_names, q))):
            tree.add(parent, child, T, stamp=float(k))
        T, path = tree.chain(base, model.flange_link, float(k))
        assert path[0] == base and path[-1] == model.flange_link
        assert np.allclose(T, model.fk(q), atol=1e-9), (robot, k)


# ----------------------------------------------------------------------------- through a real roscore



def test_tf2_msgs_generated_with_the_published_md5():
    ros1_core()
    from tooluse.plugins.robots.ros.tf import tf2_msgs_ros1

    assert tf2_msgs_ros1().TFMessage._md5sum == "94810edda583a504dfda3829e70d7eec"  # tf2_msgs/TFMessage's
    assert tf2_msgs_ros1().TFMessage._type == "tf2_msgs/TFMessage"


@pytest.fixture(scope="module")
def scene_standin(tmp_path_factory):
    """A ros1:youbot stand-in holding the rake above a push scene (seed 1), its camera (1 mm noise)
    published with its tf chain, and the configuration."""
    from tooluse.core.documents import Pose
    from tooluse.core.plugins import get_plugin_manager
    from tooluse.plugins.robots.ros.testing import StandIn, camera_view, clear_start

    core = ros1_core()
    task, model = get_plugin_manager().get("tasks", "push"), get_plugin_manager().get("robots", "youbot").create()
    cfg = task.sample_config(np.random.default_rng(1), workspace=model.workspace)
    G = task.training_grasp()
    scene = {"task": "push", "config": cfg.model_dump(mode="json"), "grasp": Pose.from_matrix(G).model_dump(mode="json"),
             "q0": clear_start(model, cfg.manipulandum_start.position)}
    eye, target = camera_view(model)
    extra = ["--camera-eye", ",".join(map(str, eye)), "--camera-target", ",".join(map(str, target)),
             "--camera-size", "320,240", "--camera-noise", "0.001"]
    ns = {"joint_states": "/tf_scene/joint_states", "action": "/tf_scene/ctrl/follow_joint_trajectory"}
    with StandIn("ros1", "youbot", env=core.env, scene=scene, workdir=tmp_path_factory.mktemp("tf"), extra=extra, **ns) as s:
        yield s, core, cfg, G, ns


def test_the_stand_ins_tf_chain_is_its_true_camera_pose(scene_standin):
    """/tf_static over roscore, chained from the youBot's base frame (arm_link_0) to the optical
    frame the CameraInfo names, placed by the model's T_world_base: the stand-in's true camera pose
    within 1e-6 (m and rotation-matrix entries)."""
    from tooluse.plugins.robots.ros.camera import subscribe_ros1, wait
    from tooluse.plugins.robots.ros.profiles import resolve
    from tooluse.plugins.robots.ros.tf import listen_ros1

    s, core, *_ = scene_standin
    r = resolve("ros1:youbot", master_uri=core.uri)
    assert r.config.tf_base == "arm_link_0" and not np.allclose(r.T_world_base, np.eye(4))
    frame = wait(subscribe_ros1("/camera/depth/image_rect", "/camera/depth/camera_info", core.uri), 30)
    tree = listen_ros1(core.uri)
    try:
        T_base_cam, path = tree.wait_chain(r.config.tf_base, frame.frame_id, 10)
    finally:
        tree.close()
    assert path == ["arm_link_0", "camera_link", "camera_depth_frame", "camera_depth_optical_frame"]
    err = np.abs(r.T_world_base @ T_base_cam - s.camera_pose()).max()
    print(f"tf chain error {err:.2e}")
    assert err < 1e-6, err


def test_a_frame_nobody_links_is_named_over_roscore(scene_standin):
    """A transform of another tree (odom -> base_footprint, on /tf from this node) and the camera's:
    no chain between them, and the error names both roots."""
    from tooluse.plugins.robots.ros._ros1 import init_node
    from tooluse.plugins.robots.ros._ros1_env import ros1
    from tooluse.plugins.robots.ros.tf import listen_ros1, ros1_message, tf2_msgs_ros1

    s, core, *_ = scene_standin
    rospy = init_node(core.uri)
    pub = rospy.Publisher("/tf", tf2_msgs_ros1().TFMessage, queue_size=10)
    tree = listen_ros1(core.uri)
    try:
        T = se3.transform_from(np.eye(3), [1.0, 2.0, 0.0])
        for _ in range(40):  # until this node's own subscriber is connected
            pub.publish(ros1_message([("odom", "base_footprint", T)], ros1(), rospy))
            if "base_footprint" in tree.frames():
                break
            rospy.sleep(0.05)
        assert np.allclose(tree.lookup("odom", "base_footprint"), T)
        tree.wait_chain("arm_link_0", "camera_depth_optical_frame", 10)
        with pytest.raises(TfError, match=r"no chain from 'base_footprint' to 'camera_depth_optical_frame': "
                                          r"'base_footprint' hangs from 'odom', 'camera_depth_optical_frame' from 'arm_link_0'"):
            tree.chain("base_footprint", "camera_depth_optical_frame")
    finally:
        tree.close()
        pub.unregister()


TURN_DEG = 0.5  # measured (seed 1): 0.2 deg -> 2.9 mm, 0.4 -> 5.7 mm, 1.0 -> refused (block not found)


def test_a_turned_mount_makes_the_perceived_start_worse(scene_standin):
    """The block's start perceived through the stand-in's camera with the pose from tf: within 2 mm;
    the same frame with the tf's mount turned TURN_DEG about camera_link's z (a wrong calibration,
    about 7 mm at the block 0.8 m away): the perceived start is worse by more than 3 mm, or
    perception refuses (it does from about 1 degree)."""
    from tooluse.core.plugins import get_plugin_manager
    from tooluse.plugins.robots.ros.perceive import CameraSpec, PerceptionFailed, camera_poses, perceive_config, take_frames
    from tooluse.plugins.robots.ros.profiles import resolve
    from tooluse.plugins.robots.ros.tf import listen

    s, core, cfg, G, ns = scene_standin
    task = get_plugin_manager().get("tasks", "push")
    r = resolve("ros1:youbot", master_uri=core.uri, **ns).connect(10)
    try:
        tree = listen(r)
        cams = [CameraSpec("/camera", None)]
        frames = take_frames(r, cams, 20)
        q = r.joint_state()
        got, rec = camera_poses(r, cams, frames, tree, 10)
        assert rec[0]["pose_from"] == "tf" and rec[0]["tf_chain"][-1] == "camera_depth_optical_frame"
        truth = cfg.manipulandum_start.position
        seen, _ = perceive_config(r, task, cfg, G, got, frames, q)
        err_ok = np.linalg.norm(np.subtract(seen.manipulandum_start.position, truth))
        T_link = tree.lookup("arm_link_0", "camera_link")
        tree.add("arm_link_0", "camera_link", T_link @ se3.transform_from(se3.so3_exp([0, 0, np.deg2rad(TURN_DEG)]), [0, 0, 0]),
                 static=True)  # as the mount is published: on /tf_static
        turned, _ = camera_poses(r, cams, frames, tree, 1)
        try:
            bad, _ = perceive_config(r, task, cfg, G, turned, frames, q)
            err_bad = np.linalg.norm(np.subtract(bad.manipulandum_start.position, truth))
        except PerceptionFailed:
            err_bad = np.inf
        tree.close()
    finally:
        r.disconnect()
    print(f"perceived start error: tf {1000 * err_ok:.3f} mm, mount turned {TURN_DEG} deg {1000 * err_bad:.3f} mm")
    assert err_ok < 0.002, err_ok
    assert err_bad > err_ok + 0.003, (err_ok, err_bad)


# ----------------------------------------------------------------------------- end to end (slow)




@pytest.mark.slow
@pytest.mark.parametrize("middleware, robot", [("ros1", "youbot"), ("ros2", "ur5e")])
def test_a_push_with_the_camera_pose_from_tf(tmp_path, middleware, robot):
    """``tooluse run --camera /camera``: the pose from the stand-in's /tf_static, the start perceived,
    the block within 1 cm of the goal; the pose the run used is the stand-in's true one."""
    from tooluse.plugins.robots.ros.testing import Perceive, push_trial

    env = ros1_core().env if middleware == "ros1" else ros2_env()
    r = push_trial(middleware, robot, 1, tmp_path, env, perceive=Perceive(tf=True))
    assert r["returncode"] == 0, r["stderr"]
    assert r["camera_pose_error_m"] < 1e-6 and r["perception_error_mm"] < 3.0, r
    assert r["moved_cm"] > 3.0 and r["error_cm"] < 1.0, r


@pytest.mark.slow
def test_a_push_with_a_turned_tf_misses(tmp_path):
    """The same with the stand-in's mount published 3 degrees off: the block does not reach the goal."""
    from tooluse.plugins.robots.ros.testing import Perceive, push_trial

    r = push_trial("ros1", "youbot", 1, tmp_path, ros1_core().env, perceive=Perceive(tf=True, tf_error_deg=3.0))
    assert r["error_cm"] > 1.0, r


def test_a_frame_older_than_the_buffer_is_taken_again(monkeypatch):
    """perceive.frames_with_poses: the first frame is stamped before the listener's first
    transform of the moving link (the image subscription connected first): too old for the
    buffer, so a later frame is taken and its pose looked up at its own stamp; a second too-old
    frame is an error, not a pose."""
    from types import SimpleNamespace

    from tooluse.plugins.robots.ros import perceive
    from tooluse.plugins.robots.ros.camera import DepthFrame

    tree = TransformTree()
    T_a, T_b = se3.transform_from(np.eye(3), [0.1, 0, 0]), se3.transform_from(np.eye(3), [0.3, 0, 0])
    tree.add("base", "wrist", T_a, stamp=10.0)
    tree.add("base", "wrist", T_b, stamp=11.0)
    tree.add("wrist", "optical", np.eye(4), static=True)
    stamps = iter([9.5, 10.5])
    calls = []

    def frames(robot, cameras, timeout, after=None):
        calls.append(after)
        return [DepthFrame(np.ones((2, 2)), 1.0, 1.0, 1.0, 1.0, "optical", next(stamps))]

    monkeypatch.setattr(perceive, "take_frames", frames)
    robot = SimpleNamespace(config=SimpleNamespace(tf_base="base"), T_world_base=np.eye(4), name="r")
    got, cams, rec = perceive.frames_with_poses(robot, [perceive.CameraSpec("/camera", None)], tree, 0.1)
    assert len(calls) == 2 and calls[1] is not None and got[0].stamp == 10.5
    assert rec[0]["tf_time"] == 10.5 and np.allclose(cams[0].T_world_cam[:3, 3], [0.2, 0, 0])
    stamps = iter([9.5, 9.6])
    with pytest.raises(TfExtrapolation, match="too old"):
        perceive.frames_with_poses(robot, [perceive.CameraSpec("/camera", None)], tree, 0.1)

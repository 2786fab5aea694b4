"""A camera's pose from tf (issue 16): ``tf2_msgs/TFMessage`` on /tf_static and /tf chained from the
robot's base frame to the optical frame its CameraInfo names. The chain itself (pure), the stand-in's
chain over a real roscore equal to its true camera pose, a missing link named, and a wrong (turned)
mount making the perceived start worse. (ROS 2: tests/test_ros2_backend.py::test_depth_camera_topics_over_dds;
end to end with the pose from tf: the slow pushes here and benchmarks/bench_ros.py --perceive --tf.)"""

from __future__ import annotations

import numpy as np
import pytest
from _ros import ros1_core, ros2_env

from tooluse.core import se3
from tooluse.plugins.robots.ros.tf import R_BODY_OPTICAL, TfError, TransformTree, camera_chain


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
        tree.add("arm_link_0", "camera_link", T_link @ se3.transform_from(se3.so3_exp([0, 0, np.deg2rad(TURN_DEG)]), [0, 0, 0]))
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

"""Frames from tf: ``tf2_msgs/TFMessage`` on ``/tf_static`` and ``/tf``, over ROS 1 or ROS 2, chained
into the pose of one frame in another (a depth camera's optical frame in the robot's base frame).

On a real robot a camera's pose is not in its messages: ``robot_state_publisher`` publishes the
mount (the description's fixed joints, e.g. ``base -> camera_link``, or a calibration's
``static_transform_publisher``) and the camera driver its internal frames down to the optical frame
its ``CameraInfo.header.frame_id`` names (``camera_link -> camera_depth_frame ->
camera_depth_optical_frame``). :class:`TransformTree` keeps the newest transform of every child
frame (tf's rule: one parent per frame) and :meth:`TransformTree.lookup` chains them through the
frames' common ancestor. The newest transform is used, not one interpolated at an image's stamp:
right for cameras fixed to the robot's base or the room; a camera on the wrist would need the
transform at the frame's time (not done).

``tf2_msgs`` is generated with genpy for ROS 1 when the distribution lacks it (Debian ships it as
``python3-tf2-msgs``, not installed by ``.ci/run``), from ``data/tf2_msgs/TFMessage.msg``; its MD5
sum is tf2_msgs' (tests/test_ros_tf.py pins it). ROS 2: the ``tf2_msgs::msg::dds_::TFMessage_`` IDL
struct of :mod:`._ros2` (bytes checked against rosbags); ``/tf_static`` read transient-local, as
tf2_ros' static listener does, so the transforms published before we joined arrive.
"""

from __future__ import annotations

import threading
import time
from functools import lru_cache
from types import SimpleNamespace
from typing import Any, Iterable

import numpy as np

from tooluse.core import se3
from tooluse.core.errors import TaskFailed

TOPICS = ("/tf", "/tf_static")
#: REP 103: an optical frame (z forward, x right, y down) in its camera's body frame (x forward, z up)
R_BODY_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


class TfError(TaskFailed):
    """A transform is not (yet) on /tf or /tf_static: the frames it would chain are named."""


def _frame(name: str) -> str:
    return name.lstrip("/")  # tf2 drops a leading slash (tf1 wrote "/base")


class TransformTree:
    """The newest transform of each child frame from tf messages; thread safe."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._edges: dict[str, tuple[str, np.ndarray, bool]] = {}  # child -> (parent, T_parent_child, static)
        self.close = lambda: None  # listeners replace it

    def add(self, parent: str, child: str, T_parent_child: np.ndarray, static: bool = False) -> None:
        """One transform: ``child``'s pose in ``parent`` (4, 4)."""
        with self._lock:
            self._edges[_frame(child)] = (_frame(parent), np.asarray(T_parent_child, float), static)

    def add_message(self, transforms: Iterable[Any], static: bool) -> None:
        """The ``geometry_msgs/TransformStamped`` of a TFMessage (either middleware's objects)."""
        from ._ros1 import pose_matrix

        for ts in transforms:
            t, r = ts.transform.translation, ts.transform.rotation
            self.add(ts.header.frame_id, ts.child_frame_id, pose_matrix([t.x, t.y, t.z], [r.x, r.y, r.z, r.w]), static)

    def frames(self) -> list[str]:
        with self._lock:
            return sorted(set(self._edges) | {p for p, _, _ in self._edges.values()})

    def _up(self, frame: str) -> list[tuple[str, np.ndarray]]:
        """``[(frame, I), (parent, T_parent_frame), (grandparent, T_grandparent_frame), ...]`` to the root."""
        out, T, seen = [(frame, np.eye(4))], np.eye(4), {frame}
        while frame in self._edges:
            parent, T_pc, _ = self._edges[frame]
            if parent in seen:
                raise TfError(f"tf: frames {sorted(seen)} form a loop")
            T = T_pc @ T
            out.append((parent, T))
            seen.add(parent)
            frame = parent
        return out

    def chain(self, target: str, source: str) -> tuple[np.ndarray, list[str]]:
        """``(T_target_source (4, 4), the frames from target to source)``; :class:`TfError` naming
        the frames when one is unknown or no published transform links them."""
        target, source = _frame(target), _frame(source)
        with self._lock:
            known = set(self._edges) | {p for p, _, _ in self._edges.values()}
            for f in (target, source):
                if f not in known:
                    raise TfError(f"tf: no frame {f!r} on /tf or /tf_static (frames seen: {', '.join(sorted(known)) or 'none'})")
            up_t, up_s = self._up(target), self._up(source)
        anc_t = {f: (i, T) for i, (f, T) in enumerate(up_t)}
        for j, (f, T_anc_source) in enumerate(up_s):
            if f in anc_t:
                i, T_anc_target = anc_t[f]
                path = [g for g, _ in up_t[:i + 1]] + [g for g, _ in up_s[:j][::-1]]
                return se3.inv(T_anc_target) @ T_anc_source, path
        raise TfError(f"tf: no chain from {target!r} to {source!r}: {target!r} hangs from {up_t[-1][0]!r}, "
                      f"{source!r} from {up_s[-1][0]!r}, and no transform on /tf or /tf_static links the two "
                      f"(frames seen: {', '.join(sorted(known))})")

    def lookup(self, target: str, source: str) -> np.ndarray:
        """``T_target_source`` (4, 4): frame ``source`` in frame ``target``."""
        return self.chain(target, source)[0]

    def wait_chain(self, target: str, source: str, timeout: float) -> tuple[np.ndarray, list[str]]:
        """:meth:`chain` once the transforms have arrived; after ``timeout`` s its error."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                return self.chain(target, source)
            except TfError as exc:
                if time.monotonic() >= deadline:
                    raise TfError(f"{exc} (waited {timeout:g} s)") from None
            time.sleep(0.05)


# ----------------------------------------------------------------------------- listening


@lru_cache(maxsize=1)
def tf2_msgs_ros1() -> SimpleNamespace:
    """ROS 1 ``tf2_msgs/TFMessage``, generated with genpy from ``data/tf2_msgs``."""
    from ._ros1_env import DATA, generate

    classes = generate({"tf2_msgs/TFMessage": (DATA / "tf2_msgs" / "TFMessage.msg").read_text()}, "tf2_msgs/TFMessage")
    return SimpleNamespace(TFMessage=classes["tf2_msgs/TFMessage"])


def listen_ros1(master_uri: str | None = None) -> TransformTree:
    """A :class:`TransformTree` filled from /tf and /tf_static (latched) over ROS 1."""
    from ._ros1 import init_node

    rospy, msg = init_node(master_uri), tf2_msgs_ros1().TFMessage
    tree = TransformTree()
    subs = [rospy.Subscriber(topic, msg, lambda m, s=(topic == "/tf_static"): tree.add_message(m.transforms, s),
                             queue_size=100) for topic in TOPICS]
    tree.close = lambda: [s.unregister() for s in subs]
    return tree


def listen_ros2(domain_id: int = 0) -> TransformTree:
    """A :class:`TransformTree` filled from /tf and /tf_static (transient local) over DDS."""
    from . import _ros2

    tree = TransformTree()
    rds = [_ros2.reader(domain_id, topic, _ros2.TFMessage, lambda m, s=(topic == "/tf_static"): tree.add_message(m.transforms, s),
                        reliable=True, depth=100, transient_local=(topic == "/tf_static")) for topic in TOPICS]
    tree.close = lambda: [_ros2.detach(rd) for rd in rds]
    return tree


def listen(robot: Any) -> TransformTree:
    """A tree listening on ``robot``'s middleware (a :class:`~.backend.RosRobot`, connected or not)."""
    if robot.middleware == "ros1":
        return listen_ros1(getattr(robot.transport, "master_uri", None))
    return listen_ros2(int(getattr(robot.transport, "domain_id", 0)))


# ----------------------------------------------------------------------------- what a camera's drivers publish


def camera_chain(base: str, T_base_optical: np.ndarray, optical: str = "camera_depth_optical_frame",
                 mount_error_deg: float = 0.0) -> list[tuple[str, str, np.ndarray]]:
    """``[(parent, child, T_parent_child)]`` a robot's tf holds for a depth camera whose optical frame
    is at ``T_base_optical``: the mount ``base -> camera_link`` (robot_state_publisher's or a
    calibration's), then the driver's ``camera_link -> camera_depth_frame`` (1.5 cm aside, as a
    RealSense's depth module sits) and ``camera_depth_frame -> optical`` (REP 103's rotation).
    ``mount_error_deg`` turns the mount about camera_link's z: a wrong calibration."""
    T_link_depth = se3.transform_from(np.eye(3), [0.0, 0.015, 0.0])
    T_depth_opt = se3.transform_from(R_BODY_OPTICAL, [0.0, 0.0, 0.0])
    T_base_link = np.asarray(T_base_optical, float) @ se3.inv(T_link_depth @ T_depth_opt)
    if mount_error_deg:
        T_base_link = T_base_link @ se3.transform_from(se3.so3_exp(np.array([0.0, 0.0, np.deg2rad(mount_error_deg)])), [0, 0, 0])
    return [(base, "camera_link", T_base_link), ("camera_link", "camera_depth_frame", T_link_depth),
            ("camera_depth_frame", optical, T_depth_opt)]


def ros1_message(chain: list[tuple[str, str, np.ndarray]], R: Any, rospy: Any) -> Any:
    """A ROS 1 TFMessage of ``chain`` (all transforms in one message, as tf2's static broadcaster sends)."""
    from tooluse.core.documents import Pose

    msg = tf2_msgs_ros1().TFMessage()
    now = rospy.Time.now()
    for parent, child, T in chain:
        ts = R.geometry_msgs.TransformStamped()
        ts.header.stamp, ts.header.frame_id, ts.child_frame_id = now, parent, child
        pose = Pose.from_matrix(T)
        tr, ro = ts.transform.translation, ts.transform.rotation
        tr.x, tr.y, tr.z = pose.position
        ro.x, ro.y, ro.z, ro.w = pose.quaternion
        msg.transforms.append(ts)
    return msg


def ros2_message(chain: list[tuple[str, str, np.ndarray]]) -> Any:
    """The same as a ROS 2 (Cyclone DDS) TFMessage."""
    from tooluse.core.documents import Pose

    from . import _ros2

    out = []
    for parent, child, T in chain:
        pose = Pose.from_matrix(T)
        out.append(_ros2.TransformStamped(_ros2.Header(_ros2.stamp(), parent), child,
                                          _ros2.Transform(_ros2.Vector3(*pose.position), _ros2.Quaternion(*pose.quaternion))))
    return _ros2.TFMessage(out)

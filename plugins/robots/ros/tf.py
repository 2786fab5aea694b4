"""Frames from tf: ``tf2_msgs/TFMessage`` on ``/tf_static`` and ``/tf``, over ROS 1 or ROS 2, chained
into the pose of one frame in another (a depth camera's optical frame in the robot's base frame).

On a real robot a camera's pose is not in its messages: ``robot_state_publisher`` publishes the
mount (the description's fixed joints, e.g. ``base -> camera_link``, or a calibration's
``static_transform_publisher``) and the camera driver its internal frames down to the optical frame
its ``CameraInfo.header.frame_id`` names (``camera_link -> camera_depth_frame ->
camera_depth_optical_frame``). :class:`TransformTree` keeps the transforms of every child
frame (tf's rule: one parent per frame) over a window of :data:`CACHE_S` seconds (tf2's default
cache), and :meth:`TransformTree.lookup` chains them through the frames' common ancestor at a time:
each moving transform interpolated at that stamp (translation linearly, rotation by slerp), the
static ones (``/tf_static``) holding at every time. Perception looks up at the image header's stamp,
so a camera on the wrist gets its pose at the moment the image was taken, not the arm's newest;
``at=None`` chains the newest transform of each frame (what this module did before: right only
for a camera fixed to the base or the room while nothing between them moves).

``tf2_msgs`` is generated with genpy for ROS 1 when the distribution lacks it (Debian ships it as
``python3-tf2-msgs``, not installed by ``.ci/run``), from ``data/tf2_msgs/TFMessage.msg``; its MD5
sum is tf2_msgs' (tests/test_ros_tf.py pins it). ROS 2: the ``tf2_msgs::msg::dds_::TFMessage_`` IDL
struct of :mod:`._ros2` (bytes checked against rosbags); ``/tf_static`` read transient-local, as
tf2_ros' static listener does, so the transforms published before we joined arrive.
"""

from __future__ import annotations

import bisect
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


class TfExtrapolation(TfError):
    """The lookup's time is outside what the buffer holds for one link of the chain: ``future``
    (not yet received: waiting may help) or too old (dropped from the buffer or before the first)."""

    def __init__(self, message: str, future: bool) -> None:
        super().__init__(message)
        self.future = future


#: seconds of history kept per frame (tf2's default buffer)
CACHE_S = 10.0


def _frame(name: str) -> str:
    return name.lstrip("/")  # tf2 drops a leading slash (tf1 wrote "/base")


def _stamp_s(stamp: Any) -> float:
    """A header stamp in seconds: ROS 1's ``rospy.Time`` or ROS 2's ``builtin_interfaces/Time``."""
    if hasattr(stamp, "to_sec"):
        return float(stamp.to_sec())
    return float(stamp.sec) + 1e-9 * float(stamp.nanosec)


def interpolate(t0: float, T0: np.ndarray, t1: float, T1: np.ndarray, t: float) -> np.ndarray:
    """The transform (4, 4) at time ``t`` between samples ``T0`` at ``t0`` and ``T1`` at ``t1``
    (``t0 <= t <= t1``): translation linear in time, rotation by spherical linear interpolation
    (scipy's Slerp), as tf2 interpolates."""
    from scipy.spatial.transform import Rotation, Slerp

    if t1 <= t0:
        return np.array(T1, float)
    u = float(np.clip((t - t0) / (t1 - t0), 0.0, 1.0))
    R = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([T0[:3, :3], T1[:3, :3]])))([u]).as_matrix()[0]
    return se3.transform_from(R, (1.0 - u) * T0[:3, 3] + u * T1[:3, 3])


class _Link:
    """One child frame's transforms from its parent: the static one, or moving samples by stamp."""

    __slots__ = ("parent", "static", "stamps", "Ts")

    def __init__(self, parent: str, static: bool) -> None:
        self.parent, self.static, self.stamps, self.Ts = parent, static, [], []

    def insert(self, stamp: float, T: np.ndarray, cache_s: float) -> None:
        if self.static:
            self.stamps, self.Ts = [stamp], [T]
            return
        i = bisect.bisect_right(self.stamps, stamp)
        if i > 0 and self.stamps[i - 1] == stamp:  # the same stamp again: the newer message wins
            self.Ts[i - 1] = T
        else:
            self.stamps.insert(i, stamp)
            self.Ts.insert(i, T)
        cut = bisect.bisect_left(self.stamps, self.stamps[-1] - cache_s)
        if cut:
            del self.stamps[:cut], self.Ts[:cut]

    def at(self, t: float | None, child: str) -> np.ndarray:
        """``T_parent_child`` at ``t`` (None: the newest); :class:`TfExtrapolation` outside the samples."""
        if self.static or t is None:
            return self.Ts[-1]
        s = self.stamps
        if t > s[-1] or t < s[0]:
            span = f"{self.parent!r} -> {child!r} is known from {s[0]:.3f} to {s[-1]:.3f} s"
            if t > s[-1]:
                raise TfExtrapolation(f"tf: lookup at {t:.3f} s would extrapolate into the future: {span} "
                                      f"(not yet received, {t - s[-1]:.3f} s past the newest)", True)
            raise TfExtrapolation(f"tf: lookup at {t:.3f} s is too old: {span} ({s[0] - t:.3f} s before the oldest "
                                  f"kept; the buffer keeps {CACHE_S:g} s)", False)
        i = bisect.bisect_left(s, t)
        if s[i] == t:
            return self.Ts[i]
        return interpolate(s[i - 1], self.Ts[i - 1], s[i], self.Ts[i], t)


class TransformTree:
    """A tf buffer: every child frame's transforms from tf messages over the last ``cache_s``
    seconds (static ones forever), chained at a time; thread safe."""

    def __init__(self, cache_s: float = CACHE_S) -> None:
        self._lock = threading.Lock()
        self._links: dict[str, _Link] = {}
        self.cache_s = float(cache_s)
        self.close = lambda: None  # listeners replace it

    def add(self, parent: str, child: str, T_parent_child: np.ndarray, static: bool = False,
            stamp: float = 0.0) -> None:
        """One transform: ``child``'s pose in ``parent`` (4, 4) at ``stamp`` (s; ignored when static).
        A frame given a new parent, or turning static or moving, starts its history again."""
        parent, child = _frame(parent), _frame(child)
        with self._lock:
            link = self._links.get(child)
            if link is None or link.parent != parent or link.static != static:
                link = self._links[child] = _Link(parent, static)
            link.insert(float(stamp), np.asarray(T_parent_child, float), self.cache_s)

    def add_message(self, transforms: Iterable[Any], static: bool) -> None:
        """The ``geometry_msgs/TransformStamped`` of a TFMessage (either middleware's objects)."""
        from ._ros1 import pose_matrix

        for ts in transforms:
            t, r = ts.transform.translation, ts.transform.rotation
            self.add(ts.header.frame_id, ts.child_frame_id, pose_matrix([t.x, t.y, t.z], [r.x, r.y, r.z, r.w]), static,
                     _stamp_s(ts.header.stamp))

    def frames(self) -> list[str]:
        with self._lock:
            return sorted(set(self._links) | {k.parent for k in self._links.values()})

    def _path(self, frame: str) -> list[str]:
        """``[frame, its parent, its grandparent, ...]`` up to the root."""
        out = [frame]
        while frame in self._links:
            frame = self._links[frame].parent
            if frame in out:
                raise TfError(f"tf: frames {sorted(out)} form a loop")
            out.append(frame)
        return out

    def _branches(self, target: str, source: str) -> tuple[list[str], list[str]]:
        """The frames below the common ancestor on the target's side and on the source's (each
        bottom up: the frames whose links the chain uses); the lock held. TfError as :meth:`chain`."""
        known = set(self._links) | {k.parent for k in self._links.values()}
        for f in (target, source):
            if f not in known:
                raise TfError(f"tf: no frame {f!r} on /tf or /tf_static (frames seen: {', '.join(sorted(known)) or 'none'})")
        up_t, up_s = self._path(target), self._path(source)
        common = next((f for f in up_s if f in up_t), None)
        if common is None:
            raise TfError(f"tf: no chain from {target!r} to {source!r}: {target!r} hangs from {up_t[-1]!r}, "
                          f"{source!r} from {up_s[-1]!r}, and no transform on /tf or /tf_static links the two "
                          f"(frames seen: {', '.join(sorted(known))})")
        return up_t[:up_t.index(common)], up_s[:up_s.index(common)]

    def chain(self, target: str, source: str, at: float | None = None) -> tuple[np.ndarray, list[str]]:
        """``(T_target_source (4, 4) at time ``at`` (s; None: the newest of each link), the frames
        from target to source)``; :class:`TfError` naming the frames when one is unknown or no
        published transform links them, :class:`TfExtrapolation` when ``at`` is outside a moving
        link's samples. Only the links between the two frames and their common ancestor count."""
        target, source = _frame(target), _frame(source)
        with self._lock:
            side_t, side_s = self._branches(target, source)
            T_anc_target, T_anc_source = self._product(side_t, at), self._product(side_s, at)
            common = self._links[(side_t or side_s)[-1]].parent if (side_t or side_s) else target
        return se3.inv(T_anc_target) @ T_anc_source, side_t + [common] + side_s[::-1]

    def _product(self, frames: list[str], at: float | None) -> np.ndarray:
        """``T_ancestor_frames[0]``: the links of ``frames`` (a frame, its parent, ...) multiplied up."""
        T = np.eye(4)
        for f in frames:
            T = self._links[f].at(at, f) @ T
        return T

    def latest_time(self, target: str, source: str) -> float | None:
        """The newest time every moving link between the two frames is known at (s; tf2's "latest
        common time"), None when only static transforms link them; :class:`TfError` as :meth:`chain`."""
        with self._lock:
            side_t, side_s = self._branches(_frame(target), _frame(source))
            stamps = [self._links[f].stamps[-1] for f in side_t + side_s if not self._links[f].static]
        return min(stamps) if stamps else None

    def lookup(self, target: str, source: str, at: float | None = None) -> np.ndarray:
        """``T_target_source`` (4, 4): frame ``source`` in frame ``target`` at time ``at`` (s)."""
        return self.chain(target, source, at)[0]

    def wait_chain(self, target: str, source: str, timeout: float, at: float | None = None) -> tuple[np.ndarray, list[str]]:
        """:meth:`chain` once the transforms have arrived (for a time ``at`` later than the newest
        received: once a transform at or after it has); after ``timeout`` s its error. A time older
        than the buffer's oldest fails at once (waiting cannot bring it back)."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                return self.chain(target, source, at)
            except TfExtrapolation as exc:
                if not exc.future:
                    raise
                if time.monotonic() >= deadline:
                    raise TfExtrapolation(f"{exc} (waited {timeout:g} s)", True) from None
            except TfError as exc:
                if time.monotonic() >= deadline:
                    raise TfError(f"{exc} (waited {timeout:g} s)") from None
            time.sleep(0.02)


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


def _pqs(chain: list[tuple[str, str, np.ndarray]]) -> list[tuple[str, str, Any, Any]]:
    """``[(parent, child, position (3,), quaternion [x, y, z, w])]`` of a chain's transforms."""
    if not chain:
        return []
    Ts = np.stack([np.asarray(T, float) for _, _, T in chain])
    qs = se3.quaternions_from_matrices(Ts[:, :3, :3])
    return [(parent, child, T[:3, 3], q) for (parent, child, _), T, q in zip(chain, Ts, qs)]


def ros1_message(chain: list[tuple[str, str, np.ndarray]], R: Any, rospy: Any, stamp: float | None = None) -> Any:
    """A ROS 1 TFMessage of ``chain`` (all transforms in one message, as tf2's static broadcaster
    sends), stamped ``stamp`` (wall-clock s; None: now)."""
    msg = tf2_msgs_ros1().TFMessage()
    now = rospy.Time.now() if stamp is None else rospy.Time.from_sec(stamp)
    for parent, child, p, q in _pqs(chain):
        ts = R.geometry_msgs.TransformStamped()
        ts.header.stamp, ts.header.frame_id, ts.child_frame_id = now, parent, child
        tr, ro = ts.transform.translation, ts.transform.rotation
        tr.x, tr.y, tr.z = (float(v) for v in p)
        ro.x, ro.y, ro.z, ro.w = (float(v) for v in q)
        msg.transforms.append(ts)
    return msg


def ros2_message(chain: list[tuple[str, str, np.ndarray]], stamp: float | None = None) -> Any:
    """The same as a ROS 2 (Cyclone DDS) TFMessage."""
    from . import _ros2

    h = _ros2.stamp(stamp)
    return _ros2.TFMessage([_ros2.TransformStamped(_ros2.Header(h, parent), child, _ros2.Transform(
        _ros2.Vector3(*(float(v) for v in p)), _ros2.Quaternion(*(float(v) for v in q)))) for parent, child, p, q in _pqs(chain)])

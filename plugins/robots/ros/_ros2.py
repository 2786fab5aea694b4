"""The ROS 2 transport over DDS, without a ROS 2 installation: Eclipse Cyclone DDS's Python binding
speaking ROS 2's DDS conventions.

* Topic ``/a/b`` is the DDS topic ``rt/a/b``; message ``pkg/msg/Type`` is the DDS type
  ``pkg::msg::dds_::Type_`` (services and actions would use ``rq/``/``rr/`` topics and
  ``pkg::srv::dds_::``/``pkg::action::dds_::`` types; this transport does not need them).
* The messages are IDL structs declared below field by field after the ROS 2 Humble definitions;
  their CDR bytes are checked against ``rosbags``' independent serialiser
  (:func:`compare_with_rosbags`, and tests/test_ros2_backend.py).
* Joint states come from ``/joint_states`` (``sensor_msgs/JointState``); trajectories go to the
  trajectory controller's ``joint_trajectory`` topic (``trajectory_msgs/JointTrajectory``, the
  controller's topic interface beside its FollowJointTrajectory action: the action server is not
  spoken here). The end of a trajectory is seen in the joint states (within ``goal_tolerance`` of
  the last point, at most ``goal_time_tolerance`` after its time); a stop is an empty trajectory,
  on which ros2_control's joint trajectory controller holds position.

:func:`loopback_env` restricts Cyclone DDS to the loopback interface without multicast (unicast
discovery to 127.0.0.1), for tests.

(No ``from __future__ import annotations`` here: Cyclone DDS reads the IDL field types from the
class annotations at run time.)
"""


import os
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .backend import DriverConfig, JointStateCache, RobotConnectionError
from .motion import Timed

try:
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import float64, int32, sequence, uint32
except ImportError as _exc:  # pragma: no cover - a dependency in pyproject
    class IdlStruct:  # type: ignore[no-redef]  # stands in so the message classes below still define
        def __init_subclass__(cls, **_: Any) -> None:
            super().__init_subclass__()

    float64 = float  # the annotations below must still evaluate, so the module imports and
    int32 = uint32 = int  # the transport can say what is missing (unavailable())
    sequence = list
    _IMPORT_ERROR: Exception | None = _exc
else:
    _IMPORT_ERROR = None


# ----------------------------------------------------------------------------- message types (ROS 2 Humble)

def _t(pkg: str, name: str) -> str:
    return f"{pkg}::msg::dds_::{name}_"


@dataclass
class Time(IdlStruct, typename=_t("builtin_interfaces", "Time")):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Duration(IdlStruct, typename=_t("builtin_interfaces", "Duration")):
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename=_t("std_msgs", "Header")):
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


@dataclass
class JointState(IdlStruct, typename=_t("sensor_msgs", "JointState")):
    header: Header = field(default_factory=Header)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)


@dataclass
class JointTrajectoryPoint(IdlStruct, typename=_t("trajectory_msgs", "JointTrajectoryPoint")):
    positions: sequence[float64] = field(default_factory=list)
    velocities: sequence[float64] = field(default_factory=list)
    accelerations: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)
    time_from_start: Duration = field(default_factory=Duration)


@dataclass
class JointTrajectory(IdlStruct, typename=_t("trajectory_msgs", "JointTrajectory")):
    header: Header = field(default_factory=Header)
    joint_names: sequence[str] = field(default_factory=list)
    points: sequence[JointTrajectoryPoint] = field(default_factory=list)


@dataclass
class Point(IdlStruct, typename=_t("geometry_msgs", "Point")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename=_t("geometry_msgs", "Quaternion")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class PoseMsg(IdlStruct, typename=_t("geometry_msgs", "Pose")):
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


@dataclass
class PoseStamped(IdlStruct, typename=_t("geometry_msgs", "PoseStamped")):
    header: Header = field(default_factory=Header)
    pose: PoseMsg = field(default_factory=PoseMsg)


def dds_topic(ros_name: str) -> str:
    """ROS 2 topic ``/a/b`` -> DDS topic ``rt/a/b``."""
    return "rt/" + ros_name.lstrip("/")


def trajectory_topic(action: str) -> str:
    """The controller's ``joint_trajectory`` topic beside its ``follow_joint_trajectory`` action."""
    base = action.rstrip("/")
    if base.endswith("/follow_joint_trajectory"):
        base = base[: -len("/follow_joint_trajectory")]
    return base + "/joint_trajectory"


def stamp(t: float | None = None) -> Time:
    t = time.time() if t is None else t
    return Time(int(t), int(round((t - int(t)) * 1e9)) % 1_000_000_000)


def duration(t: float) -> Duration:
    sec = int(np.floor(t))
    return Duration(sec, int(round((t - sec) * 1e9)) % 1_000_000_000)


# ----------------------------------------------------------------------------- environment


LOOPBACK_XML = ("<CycloneDDS><Domain Id=\"any\"><General><Interfaces><NetworkInterface address=\"127.0.0.1\"/>"
                "</Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery>"
                "<ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>60</MaxAutoParticipantIndex>"
                "<Peers><Peer address=\"127.0.0.1\"/></Peers></Discovery></Domain></CycloneDDS>")


def loopback_env(env: dict[str, str] | None = None) -> dict[str, str]:
    """``env`` (default: a copy of os.environ) with ``CYCLONEDDS_URI`` confining Cyclone DDS to
    127.0.0.1 with multicast off (unicast discovery of up to 60 participants on loopback)."""
    out = dict(os.environ if env is None else env)
    out["CYCLONEDDS_URI"] = LOOPBACK_XML
    return out


def available() -> str | None:
    """None when the Cyclone DDS binding imports, else the reason."""
    if _IMPORT_ERROR is not None:
        return f"cyclonedds could not be imported: {_IMPORT_ERROR}"
    try:
        import cyclonedds.domain  # noqa: F401
    except Exception as exc:  # the binding loads its C library here
        return f"cyclonedds could not load its library: {exc}"
    return None


_participants: dict[int, Any] = {}
_plock = threading.Lock()


def participant(domain_id: int) -> Any:
    """This process's DDS participant in ``domain_id`` (one per domain, shared)."""
    why = available()
    if why:
        from ._ros1_env import RosUnavailable

        raise RosUnavailable(why)
    from cyclonedds.domain import DomainParticipant

    with _plock:
        if domain_id not in _participants:
            _participants[domain_id] = DomainParticipant(domain_id)
        return _participants[domain_id]


def _qos(reliable: bool, depth: int = 10) -> Any:
    from cyclonedds.core import Policy, Qos
    from cyclonedds.util import duration as dds_duration

    rel = Policy.Reliability.Reliable(dds_duration(milliseconds=100)) if reliable else Policy.Reliability.BestEffort
    return Qos(rel, Policy.Durability.Volatile, Policy.History.KeepLast(depth))


def reader(domain_id: int, ros_topic: str, msg_type: type, on_sample: Any, reliable: bool = False) -> Any:
    """A DDS reader of ``msg_type`` on ROS 2 topic ``ros_topic`` calling ``on_sample(sample)``."""
    from cyclonedds.core import Listener
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    dp = participant(domain_id)

    class _L(Listener):
        def on_data_available(self, rd: Any) -> None:
            for s in rd.take(N=64):
                if isinstance(s, msg_type):  # not an InvalidSample (a writer's disposal)
                    on_sample(s)

    topic = Topic(dp, dds_topic(ros_topic), msg_type)
    return DataReader(dp, topic, qos=_qos(reliable, 1), listener=_L())


def writer(domain_id: int, ros_topic: str, msg_type: type, reliable: bool = True) -> Any:
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic

    dp = participant(domain_id)
    return DataWriter(dp, Topic(dp, dds_topic(ros_topic), msg_type), qos=_qos(reliable))


def pose_matrix(msg: PoseStamped) -> np.ndarray:
    from ._ros1 import pose_matrix as pm

    p, o = msg.pose.position, msg.pose.orientation
    return pm([p.x, p.y, p.z], [o.x, o.y, o.z, o.w])


# ----------------------------------------------------------------------------- the transport


class Ros2Transport(JointStateCache):
    """Joint states in and the trajectory controller's topic out, over Cyclone DDS (see the module docstring)."""

    def __init__(self, config: DriverConfig, domain_id: int = 0, goal_tolerance: float = 0.05,
                 goal_time_tolerance: float = 2.0) -> None:
        self.config, self.domain_id = config, domain_id
        self.goal_tolerance, self.goal_time_tolerance = goal_tolerance, goal_time_tolerance
        self.topic = trajectory_topic(config.action)
        self.description = f"ROS 2 over DDS ({config.joint_states}, {self.topic}, domain {domain_id})"
        self._init_joint_states()
        self._reader = self._writer = None
        self._goal: tuple[np.ndarray, float, float] | None = None  # (last point, send time, duration)
        self._pose_readers: list[Any] = []

    def connect(self, timeout: float) -> None:
        self._reader = reader(self.domain_id, self.config.joint_states, JointState, self._on_state)
        self._writer = writer(self.domain_id, self.topic, JointTrajectory)
        deadline = time.monotonic() + timeout
        while self._latest is None and time.monotonic() < deadline:
            time.sleep(0.01)
        if self._latest is None:
            self.close()
            raise RobotConnectionError(f"no joint states with joints {list(self.config.joint_names)} on "
                                       f"{self.config.joint_states} (DDS {dds_topic(self.config.joint_states)}, domain "
                                       f"{self.domain_id}) within {timeout:.0f} s (is the driver running? ROS_DOMAIN_ID?)")
        from cyclonedds.core import DDSException  # noqa: F401 - the writer exists; wait until it is matched
        while time.monotonic() < deadline:
            if self._writer.get_matched_subscriptions():
                return
            time.sleep(0.02)
        self.close()
        raise RobotConnectionError(f"nothing subscribes to {self.topic} (DDS {dds_topic(self.topic)}) within "
                                   f"{timeout:.0f} s (is the joint trajectory controller active?)")

    def send(self, traj: Timed, start_delay: float) -> None:
        msg = JointTrajectory(Header(stamp=Time(0, 0) if start_delay <= 0 else stamp(time.time() + start_delay)),
                              list(self.config.joint_names),
                              [JointTrajectoryPoint(q.tolist(), qd.tolist(), [], [], duration(float(t)))
                               for t, q, qd in zip(traj.t, traj.q, traj.qd)])
        self._goal = (traj.q[-1].copy(), time.monotonic() + max(0.0, start_delay), traj.duration)
        self._writer.write(msg)

    def result(self) -> tuple[bool, str] | None:
        if self._goal is None:
            return None
        last, t0, dur = self._goal
        now = time.monotonic()
        got = self.latest()
        if now < t0 + dur or got is None:
            return None
        err = float(np.abs(got[0] - last).max())
        if err <= self.goal_tolerance:
            return True, "reached the last point"
        if now > t0 + dur + self.goal_time_tolerance:
            return False, f"goal tolerance violated: {err:.3f} rad off the last point {self.goal_time_tolerance:.1f} s after its time"
        return None

    def cancel(self) -> None:
        if self._writer is not None:
            self._writer.write(JointTrajectory(Header(), list(self.config.joint_names), []))
        self._goal = None

    def watch_pose(self, topic: str) -> Any:
        latest: list[Any] = [None]

        def on_pose(msg: PoseStamped) -> None:
            latest[0] = (pose_matrix(msg), time.monotonic())

        self._pose_readers.append(reader(self.domain_id, topic, PoseStamped, on_pose))
        return lambda: latest[0]

    def close(self) -> None:
        self._reader = self._writer = None
        self._pose_readers = []


# ----------------------------------------------------------------------------- the stand-in's side


def serve_ros2(ctl: Any, model: Any, joint_states: str, action: str, names: tuple[str, ...], rate: float,
               domain_id: int = 0) -> None:
    """Publish joint states and follow ``joint_trajectory`` messages over DDS until ``ctl.stop_event``."""
    pub = writer(domain_id, joint_states, JointState, reliable=True)
    pose_pub = writer(domain_id, "/tooluse_standin/manipulandum", PoseStamped, reliable=False)

    def on_traj(msg: JointTrajectory) -> None:
        if not msg.points:
            ctl.cancel(None)
            return
        if sorted(msg.joint_names) != sorted(names):
            ctl.event("rejected", reason=f"expected joints {list(names)}, got {list(msg.joint_names)}")
            return
        order = [list(msg.joint_names).index(n) for n in names]
        t = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in msg.points])
        q = np.array([[p.positions[i] for i in order] for p in msg.points])
        qd = np.array([[p.velocities[i] for i in order] if len(p.velocities) == len(names) else [0.0] * len(names)
                       for p in msg.points])
        if np.any(np.diff(t) <= 0) or not np.all(np.isfinite(q)) or np.any(q < model.lower - 1e-6) or np.any(q > model.upper + 1e-6):
            ctl.event("rejected", reason="times not increasing or positions outside the joint limits")
            return
        if t[0] > 0:
            q0 = ctl.state()[0]
            t, q, qd = np.r_[0.0, t], np.vstack([q0, q]), np.vstack([np.zeros(len(names)), qd])
        st = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
        ctl.accept(object(), Timed(t, q, qd), st if st > 0 else None, 2.0)

    sub = reader(domain_id, trajectory_topic(action), JointTrajectory, on_traj, reliable=True)
    ctl.event("ready")
    period, k = 1.0 / rate, 0
    from tooluse.core.documents import Pose

    while not ctl.stop_event.is_set():
        q, qd = ctl.state()
        pub.write(JointState(Header(stamp()), list(names), q.tolist(), qd.tolist(), []))
        k += 1
        if k % max(1, int(rate / 10)) == 0:
            T = ctl.sim.manipulandum_pose()
            if T is not None:
                pose = Pose.from_matrix(T)
                pose_pub.write(PoseStamped(Header(stamp(), "world"), PoseMsg(Point(*pose.position), Quaternion(*pose.quaternion))))
        time.sleep(period)
    del sub


# ----------------------------------------------------------------------------- CDR check


def samples() -> dict[str, Any]:
    """One message of each type this transport uses, with awkward values (non-ASCII text, empty
    and odd-length sequences, negative durations are not allowed by ROS and not used)."""
    js = JointState(Header(Time(1700000000, 123456789), "base_link"), ["shoulder_pan_joint", "elbow_joint", "wrist_ü"],
                    [0.1, -1.5, 3.14159], [0.0, 0.25, -0.5], [])
    jt = JointTrajectory(Header(Time(0, 0), ""), ["a", "bb", "ccc"],
                         [JointTrajectoryPoint([0.0, 1.0, 2.0], [0.1, 0.2, 0.3], [], [], Duration(0, 500000000)),
                          JointTrajectoryPoint([0.5, 1.5, 2.5], [], [], [], Duration(2, 1))])
    ps = PoseStamped(Header(Time(5, 6), "world"), PoseMsg(Point(0.4, -0.1, 0.02), Quaternion(0.0, 0.0, 0.3826834, 0.9238795)))
    return {"sensor_msgs/msg/JointState": js, "trajectory_msgs/msg/JointTrajectory": jt,
            "geometry_msgs/msg/PoseStamped": ps}


def _to_rosbags(ts: Any, typename: str, msg: Any) -> Any:
    """The same message built from rosbags' own classes (field by field, recursively)."""
    kw = {}
    for fname, (kind, info) in ts.fielddefs[typename][1]:
        v = getattr(msg, fname)
        if kind == 2:  # a nested message
            kw[fname] = _to_rosbags(ts, info, v)
        elif kind in (3, 4):  # an array or a sequence: ((element kind, element info), length)
            (ekind, einfo), _ = info
            if ekind == 2:
                kw[fname] = [_to_rosbags(ts, einfo, x) for x in v]
            elif einfo[0] == "string":
                kw[fname] = list(v)
            else:
                kw[fname] = np.asarray(v, dtype=np.dtype(einfo[0]))
        else:
            kw[fname] = v
    return ts.types[typename](**kw)


def compare_with_rosbags() -> dict[str, Any]:
    """Serialise :func:`samples` with Cyclone DDS and with rosbags (ROS 2 Humble type store); for
    each type: whether the CDR bytes are identical and how many bytes there are."""
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS2_HUMBLE)
    out: dict[str, Any] = {}
    for typename, msg in samples().items():
        ours = bytes(msg.serialize())
        theirs = bytes(ts.serialize_cdr(_to_rosbags(ts, typename, msg), typename))
        back = type(msg).deserialize(theirs)
        out[typename] = {"identical": ours == theirs, "bytes": len(ours), "round_trip": back == msg}
    return out

"""The ROS 2 transport over DDS, without a ROS 2 installation: Eclipse Cyclone DDS's Python binding
speaking ROS 2's DDS conventions.

* Topic ``/a/b`` is the DDS topic ``rt/a/b``; message ``pkg/msg/Type`` is the DDS type
  ``pkg::msg::dds_::Type_`` (services and actions use ``rq/``/``rr/`` topics and
  ``pkg::srv::dds_::``/``pkg::action::dds_::`` types).
* The messages are IDL structs declared below field by field after the ROS 2 Humble definitions;
  their CDR bytes are checked against ``rosbags``' independent serialiser
  (:func:`compare_with_rosbags`, and tests/test_ros2_backend.py).
* Joint states come from ``/joint_states`` (``sensor_msgs/JointState``). Trajectories go, by
  default, to the controller's ``control_msgs/FollowJointTrajectory`` **action** (``interface
  "action"``), spoken as ROS 2 actions are on DDS: three services (``send_goal``, ``get_result``,
  ``cancel_goal`` under ``<action>/_action/``, each a request topic ``rq/...Request`` and a reply
  topic ``rr/...Reply``) and the ``status`` topic. A service sample is the request or reply message
  after the 16-byte header rmw_cyclonedds puts in front of it (``cdds_request_header_t``: a
  64-bit client id and a 64-bit sequence number, which the reply repeats); clients take only
  the replies carrying their own id. As with rmw_cyclonedds, each service client (and the
  stand-in's server) announces its id in its endpoints' USER_DATA (:mod:`._rmw_ids`). The result (``SUCCEEDED``, ``ABORTED`` with the controller's
  ``error_code``/``error_string``, ``CANCELED``) ends a trajectory; a stop is a cancel request.
  Feedback is not subscribed to (the joint states carry what the back-end watches).
  With ``interface "topic"`` the back-end uses the controller's ``joint_trajectory`` topic
  (``trajectory_msgs/JointTrajectory``) instead: the end of a trajectory is then seen in the
  joint states (within ``goal_tolerance`` of the last point, at most ``goal_time_tolerance`` after
  its time), and a stop is an empty trajectory, on which ros2_control's controller holds position.
* control_msgs is not in rosbags' type store: its types (ROS 2 Humble's control_msgs 4.x layout of
  FollowJointTrajectory: the Goal without the later ``priority`` field, the Result) are declared
  below and checked against rosbags serialising the same ``.msg`` definitions
  (:func:`compare_with_rosbags`), the service header excepted (it is rmw_cyclonedds', not a message).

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
    from cyclonedds.idl.types import array, float64, int8, int32, int64, sequence, uint8, uint16, uint32, uint64
except ImportError as _exc:  # pragma: no cover - a dependency in pyproject
    class IdlStruct:  # type: ignore[no-redef]  # stands in so the message classes below still define
        def __init_subclass__(cls, **_: Any) -> None:
            super().__init_subclass__()

    float64 = float  # the annotations below must still evaluate, so the module imports and
    int8 = int32 = int64 = uint8 = uint16 = uint32 = uint64 = int  # the transport can say what is missing (unavailable())
    sequence = list

    class array:  # type: ignore[no-redef]
        def __class_getitem__(cls, _: Any) -> type:
            return list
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


@dataclass
class Image(IdlStruct, typename=_t("sensor_msgs", "Image")):
    header: Header = field(default_factory=Header)
    height: uint32 = 0
    width: uint32 = 0
    encoding: str = ""
    is_bigendian: uint8 = 0
    step: uint32 = 0
    data: sequence[uint8] = field(default_factory=bytes)


@dataclass
class RegionOfInterest(IdlStruct, typename=_t("sensor_msgs", "RegionOfInterest")):
    x_offset: uint32 = 0
    y_offset: uint32 = 0
    height: uint32 = 0
    width: uint32 = 0
    do_rectify: bool = False


@dataclass
class CameraInfo(IdlStruct, typename=_t("sensor_msgs", "CameraInfo")):
    header: Header = field(default_factory=Header)
    height: uint32 = 0
    width: uint32 = 0
    distortion_model: str = ""
    d: sequence[float64] = field(default_factory=list)
    k: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    r: array[float64, 9] = field(default_factory=lambda: [0.0] * 9)
    p: array[float64, 12] = field(default_factory=lambda: [0.0] * 12)
    binning_x: uint32 = 0
    binning_y: uint32 = 0
    roi: RegionOfInterest = field(default_factory=RegionOfInterest)


@dataclass
class Vector3(IdlStruct, typename=_t("geometry_msgs", "Vector3")):
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Transform(IdlStruct, typename=_t("geometry_msgs", "Transform")):
    translation: Vector3 = field(default_factory=Vector3)
    rotation: Quaternion = field(default_factory=Quaternion)


@dataclass
class TransformStamped(IdlStruct, typename=_t("geometry_msgs", "TransformStamped")):
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    transform: Transform = field(default_factory=Transform)


@dataclass
class TFMessage(IdlStruct, typename=_t("tf2_msgs", "TFMessage")):
    transforms: sequence[TransformStamped] = field(default_factory=list)


@dataclass
class Twist(IdlStruct, typename=_t("geometry_msgs", "Twist")):
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class MultiDOFJointTrajectoryPoint(IdlStruct, typename=_t("trajectory_msgs", "MultiDOFJointTrajectoryPoint")):
    transforms: sequence[Transform] = field(default_factory=list)
    velocities: sequence[Twist] = field(default_factory=list)
    accelerations: sequence[Twist] = field(default_factory=list)
    time_from_start: Duration = field(default_factory=Duration)


@dataclass
class MultiDOFJointTrajectory(IdlStruct, typename=_t("trajectory_msgs", "MultiDOFJointTrajectory")):
    header: Header = field(default_factory=Header)
    joint_names: sequence[str] = field(default_factory=list)
    points: sequence[MultiDOFJointTrajectoryPoint] = field(default_factory=list)


@dataclass
class UUID(IdlStruct, typename=_t("unique_identifier_msgs", "UUID")):
    uuid: array[uint8, 16] = field(default_factory=lambda: bytes(16))


@dataclass
class GoalInfo(IdlStruct, typename=_t("action_msgs", "GoalInfo")):
    goal_id: UUID = field(default_factory=UUID)
    stamp: Time = field(default_factory=Time)


@dataclass
class GoalStatus(IdlStruct, typename=_t("action_msgs", "GoalStatus")):
    goal_info: GoalInfo = field(default_factory=GoalInfo)
    status: int8 = 0


@dataclass
class GoalStatusArray(IdlStruct, typename=_t("action_msgs", "GoalStatusArray")):
    status_list: sequence[GoalStatus] = field(default_factory=list)


#: action_msgs/GoalStatus values
STATUS_ACCEPTED, STATUS_EXECUTING, STATUS_CANCELING, STATUS_SUCCEEDED, STATUS_CANCELED, STATUS_ABORTED = 1, 2, 3, 4, 5, 6
STATUS_NAMES = {0: "unknown", 1: "accepted", 2: "executing", 3: "canceling", 4: "succeeded", 5: "canceled", 6: "aborted"}


@dataclass
class JointTolerance(IdlStruct, typename=_t("control_msgs", "JointTolerance")):
    name: str = ""
    position: float64 = 0.0
    velocity: float64 = 0.0
    acceleration: float64 = 0.0


@dataclass
class JointComponentTolerance(IdlStruct, typename=_t("control_msgs", "JointComponentTolerance")):
    joint_name: str = ""
    component: uint16 = 0
    position: float64 = 0.0
    velocity: float64 = 0.0
    acceleration: float64 = 0.0


def _a(name: str) -> str:
    return f"control_msgs::action::dds_::FollowJointTrajectory_{name}_"


@dataclass
class FollowJointTrajectoryGoal(IdlStruct, typename=_a("Goal")):
    trajectory: JointTrajectory = field(default_factory=JointTrajectory)
    multi_dof_trajectory: MultiDOFJointTrajectory = field(default_factory=MultiDOFJointTrajectory)
    path_tolerance: sequence[JointTolerance] = field(default_factory=list)
    component_path_tolerance: sequence[JointComponentTolerance] = field(default_factory=list)
    goal_tolerance: sequence[JointTolerance] = field(default_factory=list)
    component_goal_tolerance: sequence[JointComponentTolerance] = field(default_factory=list)
    goal_time_tolerance: Duration = field(default_factory=Duration)


@dataclass
class FollowJointTrajectoryResult(IdlStruct, typename=_a("Result")):
    error_code: int32 = 0
    error_string: str = ""


#: FollowJointTrajectory_Result error codes
SUCCESSFUL, INVALID_GOAL, INVALID_JOINTS, OLD_HEADER_TIMESTAMP, PATH_TOLERANCE_VIOLATED, GOAL_TOLERANCE_VIOLATED = 0, -1, -2, -3, -4, -5


# a service sample: rmw_cyclonedds' request header (client id, sequence number), then the message
@dataclass
class SendGoalRequest(IdlStruct, typename=_a("SendGoal_Request")):
    client_guid: uint64 = 0
    sequence_number: int64 = 0
    goal_id: UUID = field(default_factory=UUID)
    goal: FollowJointTrajectoryGoal = field(default_factory=FollowJointTrajectoryGoal)


@dataclass
class SendGoalResponse(IdlStruct, typename=_a("SendGoal_Response")):
    client_guid: uint64 = 0
    sequence_number: int64 = 0
    accepted: bool = False
    stamp: Time = field(default_factory=Time)


@dataclass
class GetResultRequest(IdlStruct, typename=_a("GetResult_Request")):
    client_guid: uint64 = 0
    sequence_number: int64 = 0
    goal_id: UUID = field(default_factory=UUID)


@dataclass
class GetResultResponse(IdlStruct, typename=_a("GetResult_Response")):
    client_guid: uint64 = 0
    sequence_number: int64 = 0
    status: int8 = 0
    result: FollowJointTrajectoryResult = field(default_factory=FollowJointTrajectoryResult)


@dataclass
class CancelGoalRequest(IdlStruct, typename="action_msgs::srv::dds_::CancelGoal_Request_"):
    client_guid: uint64 = 0
    sequence_number: int64 = 0
    goal_info: GoalInfo = field(default_factory=GoalInfo)


@dataclass
class CancelGoalResponse(IdlStruct, typename="action_msgs::srv::dds_::CancelGoal_Response_"):
    client_guid: uint64 = 0
    sequence_number: int64 = 0
    return_code: int8 = 0
    goals_canceling: sequence[GoalInfo] = field(default_factory=list)


#: the service header's size in a sample (bytes after the 4-byte CDR encapsulation header)
SERVICE_HEADER_BYTES = 16


def action_topics(action: str) -> dict[str, str]:
    """The DDS topics of ROS 2 action ``action``: request/reply of its three services, and status."""
    a = action.strip("/")
    return {"send_goal_rq": f"rq/{a}/_action/send_goalRequest", "send_goal_rr": f"rr/{a}/_action/send_goalReply",
            "get_result_rq": f"rq/{a}/_action/get_resultRequest", "get_result_rr": f"rr/{a}/_action/get_resultReply",
            "cancel_rq": f"rq/{a}/_action/cancel_goalRequest", "cancel_rr": f"rr/{a}/_action/cancel_goalReply",
            "status": f"rt/{a}/_action/status", "feedback": f"rt/{a}/_action/feedback"}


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


def _qos(reliable: bool, depth: int = 10, transient_local: bool = False, user_data: bytes | None = None) -> Any:
    from cyclonedds.core import Policy, Qos
    from cyclonedds.util import duration as dds_duration

    rel = Policy.Reliability.Reliable(dds_duration(milliseconds=100)) if reliable else Policy.Reliability.BestEffort
    dur = Policy.Durability.TransientLocal if transient_local else Policy.Durability.Volatile
    extra = [] if user_data is None else [Policy.Userdata(data=bytes(user_data))]
    return Qos(rel, dur, Policy.History.KeepLast(depth), *extra)


def new_csid(domain_id: int) -> bytes:
    """A new rmw_cyclonedds client/service id (:mod:`._rmw_ids`) of this process's participant."""
    from ._rmw_ids import next_csid

    return next_csid(participant(domain_id).guid.bytes)


def reader(domain_id: int, ros_topic: str, msg_type: type, on_sample: Any, reliable: bool = False,
           dds_name: str | None = None, depth: int = 1, user_data: bytes | None = None,
           transient_local: bool = False) -> Any:
    """A DDS reader of ``msg_type`` on ROS 2 topic ``ros_topic`` (or the DDS topic ``dds_name``)
    calling ``on_sample(sample)``; ``user_data``: its USER_DATA QoS; ``transient_local``: also
    receive what transient-local writers (``/tf_static``, latched topics) wrote before it joined."""
    from cyclonedds.core import Listener
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    dp = participant(domain_id)

    def drain(r: Any) -> None:
        while True:
            got = r.take(N=64)
            for s in got:
                if isinstance(s, msg_type):  # not an InvalidSample (a writer's disposal)
                    on_sample(s)
            if len(got) < 64:
                return

    class _L(Listener):
        def on_data_available(self, r: Any) -> None:
            if r is None:  # called inside DataReader() (a transient-local writer's history arrives at
                return     # once, before the Python reader exists: seen with /tf_static): drained below
            drain(r)

    topic = Topic(dp, dds_name or dds_topic(ros_topic), msg_type)
    rd = DataReader(dp, topic, qos=_qos(reliable, depth, transient_local, user_data), listener=_L())
    drain(rd)  # what arrived while the reader was being made
    with _plock:
        _READERS.append(rd)
    return rd


#: every reader made here, kept for the life of the process and only ever :func:`detach`-ed: a
#: reader and its listener usually form a reference cycle (the callback refers to its owner), and
#: when the cyclic garbage collector frees the listener's callbacks before the reader is deleted, a
#: DDS thread delivering a sample calls freed memory (seen: a segfault in an unrelated later test)
_READERS: list[Any] = []


def detach(rd: Any) -> None:
    """Stop ``rd``'s callbacks: the listener is removed in DDS first (dds_set_listener waits for a
    callback in progress), and only then may its Python callbacks be freed."""
    if rd is None:
        return
    old = getattr(rd, "_listener", None)
    try:
        rd.set_listener(None)
    except Exception:  # pragma: no cover - an entity already deleted
        pass
    del old


def writer(domain_id: int, ros_topic: str, msg_type: type, reliable: bool = True, dds_name: str | None = None,
           transient_local: bool = False, user_data: bytes | None = None) -> Any:
    """A DDS writer of ``msg_type`` on ROS 2 topic ``ros_topic`` (or the DDS topic ``dds_name``)."""
    from cyclonedds.pub import DataWriter
    from cyclonedds.topic import Topic

    dp = participant(domain_id)
    return DataWriter(dp, Topic(dp, dds_name or dds_topic(ros_topic), msg_type),
                      qos=_qos(reliable, 1 if transient_local else 10, transient_local, user_data))


def pose_matrix(msg: PoseStamped) -> np.ndarray:
    from ._ros1 import pose_matrix as pm

    p, o = msg.pose.position, msg.pose.orientation
    return pm([p.x, p.y, p.z], [o.x, o.y, o.z, o.w])


# ----------------------------------------------------------------------------- the transport


INTERFACES = ("action", "topic")


class Ros2Transport(JointStateCache):
    """Joint states in; trajectories out through the controller's FollowJointTrajectory action
    (``interface="action"``) or its ``joint_trajectory`` topic (``"topic"``), over Cyclone DDS
    (see the module docstring)."""

    def __init__(self, config: DriverConfig, domain_id: int = 0, goal_tolerance: float = 0.05,
                 goal_time_tolerance: float = 2.0, interface: str = "action") -> None:
        if interface not in INTERFACES:
            from tooluse.core.errors import DocumentError

            raise DocumentError(f"interface: expected one of {', '.join(INTERFACES)}, got {interface!r}")
        self.config, self.domain_id, self.interface = config, domain_id, interface
        self.goal_tolerance, self.goal_time_tolerance = goal_tolerance, goal_time_tolerance
        self.topic = trajectory_topic(config.action)
        where = config.action if interface == "action" else self.topic
        self.description = f"ROS 2 over DDS ({config.joint_states}, {interface} {where}, domain {domain_id})"
        self._init_joint_states()
        self._reader = self._writer = None
        self._goal: tuple[np.ndarray, float, float] | None = None  # (last point, send time, duration)
        self._pose_readers: list[Any] = []
        self._action: _ActionClient | None = None

    def connect(self, timeout: float) -> None:
        self._reader = reader(self.domain_id, self.config.joint_states, JointState, self._on_state)
        deadline = time.monotonic() + timeout
        if self.interface == "action":
            self._action = _ActionClient(self.domain_id, self.config.action)
        else:
            self._writer = writer(self.domain_id, self.topic, JointTrajectory)
        while self._latest is None and time.monotonic() < deadline:
            time.sleep(0.01)
        if self._latest is None:
            self.close()
            raise RobotConnectionError(f"no joint states with joints {list(self.config.joint_names)} on "
                                       f"{self.config.joint_states} (DDS {dds_topic(self.config.joint_states)}, domain "
                                       f"{self.domain_id}) within {timeout:.0f} s (is the driver running? ROS_DOMAIN_ID?)")
        if self._action is not None:
            if self._action.wait_for_server(max(0.0, deadline - time.monotonic())):
                return
            self.close()
            raise RobotConnectionError(f"no FollowJointTrajectory action server on {self.config.action} (DDS "
                                       f"{action_topics(self.config.action)['send_goal_rq']}) within {timeout:.0f} s "
                                       "(is the joint trajectory controller active? or use interface \"topic\")")
        while time.monotonic() < deadline:
            if self._writer.get_matched_subscriptions():
                return
            time.sleep(0.02)
        self.close()
        raise RobotConnectionError(f"nothing subscribes to {self.topic} (DDS {dds_topic(self.topic)}) within "
                                   f"{timeout:.0f} s (is the joint trajectory controller active?)")

    def _message(self, traj: Timed, start_delay: float) -> JointTrajectory:
        return JointTrajectory(Header(stamp=Time(0, 0) if start_delay <= 0 else stamp(time.time() + start_delay)),
                               list(self.config.joint_names),
                               [JointTrajectoryPoint(q.tolist(), qd.tolist(), [], [], duration(float(t)))
                                for t, q, qd in zip(traj.t, traj.q, traj.qd)])

    def send(self, traj: Timed, start_delay: float) -> None:
        msg = self._message(traj, start_delay)
        if self._action is not None:
            self._action.send_goal(FollowJointTrajectoryGoal(
                trajectory=msg, goal_tolerance=[JointTolerance(n, self.goal_tolerance) for n in self.config.joint_names],
                goal_time_tolerance=duration(self.goal_time_tolerance)))
            return
        self._goal = (traj.q[-1].copy(), time.monotonic() + max(0.0, start_delay), traj.duration)
        self._writer.write(msg)

    def result(self) -> tuple[bool, str] | None:
        if self._action is not None:
            return self._action.result()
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
        if self._action is not None:
            self._action.cancel()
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
        for rd in [self._reader, *self._pose_readers]:
            detach(rd)
        if self._action is not None:
            self._action.close()
        self._reader = self._writer = self._action = None
        self._pose_readers = []


#: how long a client waits, once it sees the server matched, for the server to see it (see
#: :meth:`_ActionClient.wait_for_server`)
SERVER_SEES_US_S = 0.5


class _ActionClient:
    """A FollowJointTrajectory action client on DDS: one goal at a time (see the module docstring)."""

    def __init__(self, domain_id: int, action: str) -> None:
        import secrets

        self.action, self.topics = action, action_topics(action)
        self.guid = secrets.randbits(63) | 1  # this client's id in the service header
        self._seq = 0
        self._lock = threading.Lock()
        self._replies: dict[tuple[str, int], Any] = {}
        self._goal: bytes | None = None
        self._pending: dict[str, int] = {}  # what is awaited for the current goal: "send_goal"/"get_result" -> seq
        self._done: tuple[bool, str] | None = None
        t = self.topics
        from ._rmw_ids import user_data

        # one client per service, each announcing its id on its request writer and reply reader, as
        # rmw_cyclonedds does (rcl_action makes them in this order: goal, cancel, result)
        self.ids = {svc: new_csid(domain_id) for svc in ("send_goal", "cancel", "get_result")}
        ud = {svc: user_data("clientid", cs) for svc, cs in self.ids.items()}
        self._w = {k: writer(domain_id, "", typ, dds_name=t[k], user_data=ud[k[:-3]]) for k, typ in
                   (("send_goal_rq", SendGoalRequest), ("get_result_rq", GetResultRequest), ("cancel_rq", CancelGoalRequest))}
        self._r = [reader(domain_id, "", typ, lambda m, k=k: self._on_reply(k, m), reliable=True, dds_name=t[k], depth=10,
                          user_data=ud[k[:-3]])
                   for k, typ in (("send_goal_rr", SendGoalResponse), ("get_result_rr", GetResultResponse),
                                  ("cancel_rr", CancelGoalResponse))]

    def close(self) -> None:
        """Stop taking replies (the readers are detached, see :func:`detach`)."""
        for rd in self._r:
            detach(rd)
        self._r = []

    def wait_for_server(self, timeout: float) -> bool:
        """True once the three request writers are matched by a server's readers (and its reply
        writers by ours), within ``timeout`` s, and then :data:`SERVER_SEES_US_S` more.

        What is seen here is our side of each match only. A server (rmw_cyclonedds' or the
        stand-in's) answers a request only once *it* has matched our reply reader, and drops the reply
        after 100 ms otherwise; its side of the match comes from our reader's discovery message, sent
        when the reader was made but processed on the server's time. A client made just before its
        first goal (a test's) lost the reply on a loaded machine (``reply_dropped`` in the stand-in's
        log), so the match is given time to reach the server too."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if all(w.get_matched_subscriptions() for w in self._w.values()) and all(r.get_matched_publications() for r in self._r):
                time.sleep(SERVER_SEES_US_S)
                return True
            time.sleep(0.02)
        return False

    def _next(self) -> int:
        self._seq += 1
        return self._seq

    def _on_reply(self, kind: str, msg: Any) -> None:
        if msg.client_guid != self.guid:
            return  # another client's reply
        with self._lock:
            self._replies[(kind, msg.sequence_number)] = msg
        self._advance()

    def send_goal(self, goal: FollowJointTrajectoryGoal) -> None:
        import secrets

        with self._lock:
            self._goal, self._done = secrets.token_bytes(16), None
            seq = self._next()
            self._pending = {"send_goal": seq}
        self._w["send_goal_rq"].write(SendGoalRequest(self.guid, seq, UUID(self._goal), goal))

    def _advance(self) -> None:
        ask_result = None
        with self._lock:
            if self._goal is None or self._done is not None:
                return
            sg = self._pending.get("send_goal")
            if sg is not None and ("send_goal_rr", sg) in self._replies:
                rep = self._replies.pop(("send_goal_rr", sg))
                del self._pending["send_goal"]
                if not rep.accepted:
                    self._done = (False, f"the action server on {self.action} rejected the goal")
                    return
                ask_result = self._pending["get_result"] = self._next()
            gr = self._pending.get("get_result")
            if gr is not None and ("get_result_rr", gr) in self._replies:
                rep = self._replies.pop(("get_result_rr", gr))
                status, res = int(rep.status), rep.result
                if status == STATUS_SUCCEEDED and res.error_code == SUCCESSFUL:
                    self._done = (True, "succeeded")
                else:
                    text = f": error_code {res.error_code} {res.error_string}".rstrip() if res.error_code or res.error_string else ""
                    self._done = (False, f"goal {STATUS_NAMES.get(status, status)}{text}")
        if ask_result is not None:
            self._w["get_result_rq"].write(GetResultRequest(self.guid, ask_result, UUID(self._goal)))

    def result(self) -> tuple[bool, str] | None:
        with self._lock:
            return self._done

    def cancel(self) -> None:
        with self._lock:
            goal = self._goal
            seq = self._next()
        if goal is not None:
            self._w["cancel_rq"].write(CancelGoalRequest(self.guid, seq, GoalInfo(UUID(goal), Time(0, 0))))


# ----------------------------------------------------------------------------- the stand-in's side


def _driver_plan(msg: JointTrajectory, names: tuple[str, ...], model: Any, ctl: Any) -> tuple[Timed, float | None] | str:
    """:func:`.standin.plan_from_goal` of a ROS 2 trajectory message, or why a controller would refuse it."""
    from .standin import GoalRefused, plan_from_goal

    try:
        return plan_from_goal(msg.joint_names, [(p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec, p.positions,
                                                 p.velocities) for p in msg.points],
                              msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec, names, model, ctl)
    except GoalRefused as why:
        return why.reason


#: how long the stand-in's server waits for a client's reply reader to be matched before dropping a
#: reply (rmw_cyclonedds' rmw_send_response: 100 ms)
REPLY_MATCH_S = 0.1


class _ActionServer:
    """The stand-in's FollowJointTrajectory action server on DDS, driving a stand-in controller."""

    def __init__(self, ctl: Any, model: Any, names: tuple[str, ...], action: str, domain_id: int) -> None:
        self.ctl, self.model, self.names = ctl, model, names
        t = action_topics(action)
        self.lock = threading.Lock()
        self.results: dict[bytes, tuple[int, FollowJointTrajectoryResult]] = {}  # goal -> (status, result)
        self.waiting: dict[bytes, list[tuple[int, int, str | None]]] = {}  # goal -> get_result requests (guid, seq, clientid)
        self.status: dict[bytes, int] = {}
        from ._rmw_ids import user_data

        self.ids = {svc: new_csid(domain_id) for svc in ("send_goal", "cancel", "get_result")}
        ud = {svc: user_data("serviceid", cs) for svc, cs in self.ids.items()}
        self.w = {k: writer(domain_id, "", typ, dds_name=t[k], user_data=ud[k[:-3]]) for k, typ in
                  (("send_goal_rr", SendGoalResponse), ("get_result_rr", GetResultResponse), ("cancel_rr", CancelGoalResponse))}
        self.w["status"] = writer(domain_id, "", GoalStatusArray, dds_name=t["status"], transient_local=True)
        self.r = [reader(domain_id, "", SendGoalRequest, self.on_send_goal, reliable=True, dds_name=t["send_goal_rq"], depth=10,
                         user_data=ud["send_goal"]),
                  reader(domain_id, "", GetResultRequest, self.on_get_result, reliable=True, dds_name=t["get_result_rq"], depth=10,
                         user_data=ud["get_result"]),
                  reader(domain_id, "", CancelGoalRequest, self.on_cancel, reliable=True, dds_name=t["cancel_rq"], depth=10,
                         user_data=ud["cancel"])]
        self.rq = dict(zip(("send_goal", "get_result", "cancel"), self.r))
        ctl.on_done = self.on_done

    def _client_of(self, svc: str, req: Any) -> str | None:
        """The ``clientid`` the request's writer announced in its USER_DATA (None: none announced)."""
        from ._rmw_ids import parse_user_data
        from cyclonedds.core import Policy

        info = getattr(req, "sample_info", None)
        ep = None if info is None else self.rq[svc].get_matched_publication_data(info.publication_handle)
        if ep is None or Policy.Userdata not in ep.qos:
            return None
        return parse_user_data(ep.qos[Policy.Userdata].data).get("clientid")

    def _reply(self, svc: str, clientid: str | None, msg: Any) -> None:
        """Write a reply as rmw_cyclonedds' server does (``rmw_send_response``): to a client that
        announced a ``clientid``, only once a reply reader announcing the same id is matched, waiting
        up to :data:`REPLY_MATCH_S`; after that the reply is dropped (and logged as ``reply_dropped``)."""
        from ._rmw_ids import parse_user_data
        from cyclonedds.core import Policy

        w = self.w[f"{svc}_rr"]
        deadline = time.monotonic() + REPLY_MATCH_S
        while clientid is not None:
            eps = [w.get_matched_subscription_data(h) for h in w.get_matched_subscriptions()]
            if any(ep is not None and Policy.Userdata in ep.qos
                   and parse_user_data(ep.qos[Policy.Userdata].data).get("clientid") == clientid for ep in eps):
                break
            if time.monotonic() > deadline:
                self.ctl.event("reply_dropped", service=svc, clientid=clientid)
                return
            time.sleep(0.01)
        w.write(msg)

    def _publish_status(self) -> None:
        with self.lock:
            items = [GoalStatus(GoalInfo(UUID(g), stamp()), s) for g, s in self.status.items()]
        self.w["status"].write(GoalStatusArray(items))

    def on_send_goal(self, req: SendGoalRequest) -> None:
        gid = bytes(req.goal_id.uuid)
        plan = _driver_plan(req.goal.trajectory, self.names, self.model, self.ctl) if req.goal.trajectory.points else "no points"
        accepted = not isinstance(plan, str)
        self._reply("send_goal", self._client_of("send_goal", req),
                    SendGoalResponse(req.client_guid, req.sequence_number, accepted, stamp()))
        if not accepted:
            self.ctl.event("rejected", reason=plan)
            return
        traj, start = plan
        with self.lock:
            self.status[gid] = STATUS_EXECUTING
        self._publish_status()
        tol = req.goal.goal_time_tolerance
        self.ctl.accept(gid, traj, start, max(tol.sec + 1e-9 * tol.nanosec, 0.5))

    def _finish(self, gid: bytes, status: int, result: FollowJointTrajectoryResult) -> None:
        with self.lock:
            self.results[gid] = (status, result)
            self.status[gid] = status
            waiting = self.waiting.pop(gid, [])
        for guid, seq, clientid in waiting:
            self._reply("get_result", clientid, GetResultResponse(guid, seq, status, result))
        self._publish_status()

    def on_done(self, gid: Any, ok: bool, text: str) -> None:
        if ok:
            self._finish(gid, STATUS_SUCCEEDED, FollowJointTrajectoryResult(SUCCESSFUL, ""))
        else:
            self._finish(gid, STATUS_ABORTED, FollowJointTrajectoryResult(GOAL_TOLERANCE_VIOLATED, text))

    def on_get_result(self, req: GetResultRequest) -> None:
        gid = bytes(req.goal_id.uuid)
        clientid = self._client_of("get_result", req)
        with self.lock:
            done = self.results.get(gid)
            if done is None:
                if gid not in self.status:  # an unknown goal: answered at once, as rclcpp does
                    done = (0, FollowJointTrajectoryResult())
                else:
                    self.waiting.setdefault(gid, []).append((req.client_guid, req.sequence_number, clientid))
        if done is not None:
            self._reply("get_result", clientid, GetResultResponse(req.client_guid, req.sequence_number, done[0], done[1]))

    def on_cancel(self, req: CancelGoalRequest) -> None:
        gid = bytes(req.goal_info.goal_id.uuid)
        ok = self.ctl.cancel(gid)
        self._reply("cancel", self._client_of("cancel", req),
                    CancelGoalResponse(req.client_guid, req.sequence_number, 0 if ok else 2, [req.goal_info] if ok else []))
        if ok:
            self._finish(gid, STATUS_CANCELED, FollowJointTrajectoryResult(SUCCESSFUL, "canceled"))


def serve_ros2(ctl: Any, model: Any, joint_states: str, action: str, names: tuple[str, ...], rate: float,
               domain_id: int = 0) -> None:
    """Publish joint states, serve the FollowJointTrajectory action and follow ``joint_trajectory``
    messages over DDS (as ros2_control's joint trajectory controller does) until ``ctl.stop_event``."""
    pub = writer(domain_id, joint_states, JointState, reliable=True)
    pose_pub = writer(domain_id, "/tooluse_standin/manipulandum", PoseStamped, reliable=False)

    def on_traj(msg: JointTrajectory) -> None:
        if not msg.points:
            ctl.cancel(None)
            return
        plan = _driver_plan(msg, names, model, ctl)
        if isinstance(plan, str):
            ctl.event("rejected", reason=plan)
            return
        ctl.accept(object(), plan[0], plan[1], 2.0)

    sub = reader(domain_id, trajectory_topic(action), JointTrajectory, on_traj, reliable=True)
    server = _ActionServer(ctl, model, names, action, domain_id)
    cam_pubs, sent_frame = None, -1
    if ctl.camera is not None:
        from .camera import DEPTH_TOPIC, INFO_TOPIC

        cam_pubs = (writer(domain_id, DEPTH_TOPIC, Image), writer(domain_id, INFO_TOPIC, CameraInfo, transient_local=True))
    from .tf import ros2_message

    tf_pub = None
    if ctl.static_tf():  # as tf2_ros' static broadcaster: transient local, all transforms in one message
        static_pub = writer(domain_id, "/tf_static", TFMessage, transient_local=True)
        static_pub.write(ros2_message(ctl.static_tf()))
    if ctl.links is not None:
        tf_pub = writer(domain_id, "/tf", TFMessage, reliable=True)
    ctl.event("ready", **ctl.camera_info())
    period, k, sent_stamp = 1.0 / rate, 0, None
    from tooluse.core.documents import Pose

    while not ctl.stop_event.is_set():
        t, q, qd = ctl.stamped_state()
        dq, dqd = ctl.for_driver(q, qd)  # as the driver counts the joints
        pub.write(JointState(Header(stamp(t)), list(names), dq.tolist(), dqd.tolist(), []))  # the step's time
        if tf_pub is not None and ctl.tf_due(t, sent_stamp):  # robot_state_publisher: at the joint state's stamp
            sent_stamp = t
            tf_pub.write(ros2_message(ctl.moving_tf(q), t))
        k += 1
        if k % max(1, int(rate / 10)) == 0:
            T = ctl.sim.manipulandum_pose()
            if T is not None:
                pose = Pose.from_matrix(T)
                pose_pub.write(PoseStamped(Header(stamp(), "world"), PoseMsg(Point(*pose.position), Quaternion(*pose.quaternion))))
        if cam_pubs is not None and ctl.depth is not None and ctl.depth[0] != sent_frame:
            from .camera import ros2_messages

            sent_frame, depth, shot = ctl.depth
            img, info = ros2_messages(ctl.camera, depth, shot)
            cam_pubs[1].write(info)
            cam_pubs[0].write(img)
        time.sleep(period)
    for rd in [sub, *server.r]:
        detach(rd)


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
    img = Image(Header(Time(9, 10), "camera_depth_optical_frame"), 2, 3, "32FC1", 0, 12,
                list(np.array([0.5, 0.0, 1.25, 2.0, 3.5, 0.75], "<f4").tobytes()))
    info = CameraInfo(Header(Time(9, 10), "camera_depth_optical_frame"), 2, 3, "plumb_bob", [0.0] * 5,
                      [100.0, 0, 1.0, 0, 101.0, 0.5, 0, 0, 1], [1.0, 0, 0, 0, 1, 0, 0, 0, 1],
                      [100.0, 0, 1.0, 0, 0, 101.0, 0.5, 0, 0, 0, 1, 0], 0, 0, RegionOfInterest(0, 0, 0, 0, False))
    tf = TFMessage([TransformStamped(Header(Time(11, 12), "base"), "camera_link",
                                     Transform(Vector3(0.5, -0.25, 0.75), Quaternion(0.1, -0.2, 0.3, 0.9273618))),
                    TransformStamped(Header(Time(11, 12), "camera_link"), "camera_depth_optical_frame",
                                     Transform(Vector3(0.0, 0.015, 0.0), Quaternion(-0.5, 0.5, -0.5, 0.5)))])
    return {"sensor_msgs/msg/JointState": js, "trajectory_msgs/msg/JointTrajectory": jt,
            "geometry_msgs/msg/PoseStamped": ps, "sensor_msgs/msg/Image": img, "sensor_msgs/msg/CameraInfo": info,
            "tf2_msgs/msg/TFMessage": tf}


#: ROS 2 Humble's control_msgs definitions of the types above (comments and constants left out) and
#: the action's service messages, for rosbags to serialise independently (rosbags ships no control_msgs)
CONTROL_MSGS = {
    "control_msgs/msg/JointTolerance": "string name\nfloat64 position\nfloat64 velocity\nfloat64 acceleration\n",
    "control_msgs/msg/JointComponentTolerance":
        "string joint_name\nuint16 component\nfloat64 position\nfloat64 velocity\nfloat64 acceleration\n",
    "control_msgs/action/FollowJointTrajectory_Goal":
        "trajectory_msgs/JointTrajectory trajectory\ntrajectory_msgs/MultiDOFJointTrajectory multi_dof_trajectory\n"
        "control_msgs/JointTolerance[] path_tolerance\ncontrol_msgs/JointComponentTolerance[] component_path_tolerance\n"
        "control_msgs/JointTolerance[] goal_tolerance\ncontrol_msgs/JointComponentTolerance[] component_goal_tolerance\n"
        "builtin_interfaces/Duration goal_time_tolerance\n",
    "control_msgs/action/FollowJointTrajectory_Result": "int32 error_code\nstring error_string\n",
    "control_msgs/action/FollowJointTrajectory_SendGoal_Request":
        "unique_identifier_msgs/UUID goal_id\ncontrol_msgs/action/FollowJointTrajectory_Goal goal\n",
    "control_msgs/action/FollowJointTrajectory_SendGoal_Response": "bool accepted\nbuiltin_interfaces/Time stamp\n",
    "control_msgs/action/FollowJointTrajectory_GetResult_Request": "unique_identifier_msgs/UUID goal_id\n",
    "control_msgs/action/FollowJointTrajectory_GetResult_Response":
        "int8 status\ncontrol_msgs/action/FollowJointTrajectory_Result result\n",
    "action_msgs/srv/CancelGoal_Request": "action_msgs/GoalInfo goal_info\n",
    "action_msgs/srv/CancelGoal_Response": "int8 return_code\naction_msgs/GoalInfo[] goals_canceling\n",
}


def action_samples() -> dict[str, Any]:
    """One sample of each action message this transport and the stand-in send (service samples
    with their rmw header), with awkward values."""
    jt = samples()["trajectory_msgs/msg/JointTrajectory"]
    gid = UUID(bytes(range(200, 216)))
    goal = FollowJointTrajectoryGoal(jt, MultiDOFJointTrajectory(Header(Time(3, 4), "w"), ["free"], [
        MultiDOFJointTrajectoryPoint([Transform(Vector3(1, 2, 3), Quaternion(0, 0, 0, 1))], [Twist()], [], Duration(1, 2))]),
        [JointTolerance("a", 0.1, 0.2, 0.3)], [JointComponentTolerance("free", 3, 0.5, 0.0, 0.0)],
        [JointTolerance("bb", 0.05)], [], Duration(2, 500))
    info = GoalInfo(gid, Time(7, 8))
    return {"control_msgs/action/FollowJointTrajectory_SendGoal_Request": SendGoalRequest(2**62 + 3, 9, gid, goal),
            "control_msgs/action/FollowJointTrajectory_SendGoal_Response": SendGoalResponse(5, 9, True, Time(1, 2)),
            "control_msgs/action/FollowJointTrajectory_GetResult_Request": GetResultRequest(5, 10, gid),
            "control_msgs/action/FollowJointTrajectory_GetResult_Response":
                GetResultResponse(5, 10, STATUS_ABORTED, FollowJointTrajectoryResult(GOAL_TOLERANCE_VIOLATED, "joint ü off")),
            "action_msgs/srv/CancelGoal_Request": CancelGoalRequest(5, 11, info),
            "action_msgs/srv/CancelGoal_Response": CancelGoalResponse(5, 11, 0, [info, info]),
            "action_msgs/msg/GoalStatusArray": GoalStatusArray([GoalStatus(info, STATUS_EXECUTING)])}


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
            elif isinstance(v, (bytes, bytearray)):
                kw[fname] = np.frombuffer(bytes(v), dtype=np.dtype(einfo[0]))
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
    from rosbags.typesys import get_types_from_msg

    key = {}  # rosbags may file a name under another key (pkg/srv/Name -> pkg/srv/msg/Name)
    for name, text in CONTROL_MSGS.items():
        types = get_types_from_msg(text, name)
        ts.register(types)
        key[name] = next(iter(types))
    for typename, msg in action_samples().items():
        ours = bytes(msg.serialize())
        # a service sample: the 4-byte encapsulation header, rmw_cyclonedds' 16-byte request header, the message
        head = SERVICE_HEADER_BYTES if hasattr(msg, "client_guid") else 0
        body = ours[:4] + ours[4 + head:]
        k = key.get(typename, typename)
        theirs = bytes(ts.serialize_cdr(_to_rosbags(ts, k, msg), k))
        header_ok = not head or ours[4:4 + head] == np.array([msg.client_guid], "<u8").tobytes() + np.array([msg.sequence_number], "<i8").tobytes()
        out[typename] = {"identical": body == theirs and header_ok, "bytes": len(ours),
                         "round_trip": type(msg).deserialize(ours) == msg}
    return out

"""The ROS 2 back-end over Cyclone DDS on loopback, without a ROS 2 installation: CDR bytes against
rosbags' serialiser, ROS 2's DDS naming, the robot contract through a stand-in UR driver, a lost
driver. The learned push end to end is slow (``-m slow``; benchmarks/bench_ros.py --ros2)."""

from __future__ import annotations

import os
import threading
import time

import numpy as np
import pytest

from tooluse.plugins.robots.ros import _ros2

REASON = _ros2.available()
if REASON is not None:
    pytest.skip(f"Cyclone DDS absent: {REASON}", allow_module_level=True)

from tooluse.plugins.robots.ros.backend import RobotConnectionError  # noqa: E402
from tooluse.plugins.robots.ros.motion import joint_move, time_trajectory  # noqa: E402
from tooluse.plugins.robots.ros.profiles import resolve  # noqa: E402
from tooluse.plugins.robots.ros.testing import StandIn, push_trial  # noqa: E402


@pytest.fixture(scope="module")
def env():
    e = _ros2.loopback_env()
    saved = os.environ.get("CYCLONEDDS_URI")
    os.environ["CYCLONEDDS_URI"] = e["CYCLONEDDS_URI"]  # this process's participant, on loopback only
    yield e
    if saved is None:
        os.environ.pop("CYCLONEDDS_URI", None)
    else:
        os.environ["CYCLONEDDS_URI"] = saved


def test_cdr_bytes_match_rosbags():
    res = _ros2.compare_with_rosbags()
    assert set(res) == {"sensor_msgs/msg/JointState", "trajectory_msgs/msg/JointTrajectory", "geometry_msgs/msg/PoseStamped",
                        "sensor_msgs/msg/Image", "sensor_msgs/msg/CameraInfo", "tf2_msgs/msg/TFMessage",
                        *_ros2.action_samples()}
    assert "control_msgs/action/FollowJointTrajectory_SendGoal_Request" in res and "action_msgs/srv/CancelGoal_Response" in res
    for typename, r in res.items():
        assert r["identical"] and r["round_trip"] and r["bytes"] > 30, (typename, r)


def test_action_layout_mistakes_are_caught(monkeypatch):
    """The action comparison fails on a wrong definition (the Goal with rolling's later ``priority``
    field) and on a wrong service header (the sequence number before the client id)."""
    from dataclasses import dataclass, field
    from types import SimpleNamespace

    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import int64, uint64
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    name = "control_msgs/action/FollowJointTrajectory_SendGoal_Request"
    msg = _ros2.action_samples()[name]
    ts = get_typestore(Stores.ROS2_HUMBLE)
    for n, text in _ros2.CONTROL_MSGS.items():
        ts.register(get_types_from_msg(text + ("uint8 priority\n" if n.endswith("_Goal") else ""), n))
    wrong = SimpleNamespace(goal_id=msg.goal_id, goal=SimpleNamespace(**vars(msg.goal), priority=0))
    ours = bytes(msg.serialize())
    theirs = bytes(ts.serialize_cdr(_ros2._to_rosbags(ts, name, wrong), name))
    assert ours[:4] + ours[4 + _ros2.SERVICE_HEADER_BYTES:] != theirs

    ns = {"__annotations__": {"sequence_number": int64, "client_guid": uint64, "goal_id": _ros2.UUID,
                              "goal": _ros2.FollowJointTrajectoryGoal},
          "sequence_number": 0, "client_guid": 0, "goal_id": field(default_factory=_ros2.UUID),
          "goal": field(default_factory=_ros2.FollowJointTrajectoryGoal)}
    Swapped = dataclass(type("Swapped", (IdlStruct,), ns, typename=_ros2.SendGoalRequest.__idl_typename__))
    monkeypatch.setattr(_ros2, "action_samples", lambda: {name: Swapped(msg.sequence_number, msg.client_guid, msg.goal_id, msg.goal)})
    assert _ros2.compare_with_rosbags()[name]["identical"] is False
    monkeypatch.undo()
    assert _ros2.compare_with_rosbags()[name]["identical"] is True


def test_cdr_comparison_can_fail():
    """A layout mistake (a field missing) is caught by the same comparison."""
    from dataclasses import dataclass, field

    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl.types import float64, sequence
    from rosbags.typesys import Stores, get_typestore

    # built with real annotation objects (this module's annotations are strings)
    ns = {"__annotations__": {"header": _ros2.Header, "name": sequence[str], "position": sequence[float64],
                              "velocity": sequence[float64]},  # effort forgotten
          "header": field(default_factory=_ros2.Header), "name": field(default_factory=list),
          "position": field(default_factory=list), "velocity": field(default_factory=list)}
    BadJointState = dataclass(type("BadJointState", (IdlStruct,), ns, typename="sensor_msgs::msg::dds_::JointState_"))

    msg = _ros2.samples()["sensor_msgs/msg/JointState"]
    ts = get_typestore(Stores.ROS2_HUMBLE)
    theirs = bytes(ts.serialize_cdr(_ros2._to_rosbags(ts, "sensor_msgs/msg/JointState", msg), "sensor_msgs/msg/JointState"))
    bad = BadJointState(msg.header, msg.name, msg.position, msg.velocity)
    assert bytes(bad.serialize()) != theirs and bytes(msg.serialize()) == theirs


def test_ros2_dds_naming():
    assert _ros2.dds_topic("/joint_states") == "rt/joint_states"
    assert _ros2.JointState.__idl_typename__ == "sensor_msgs::msg::dds_::JointState_"
    assert _ros2.JointTrajectory.__idl_typename__ == "trajectory_msgs::msg::dds_::JointTrajectory_"
    assert _ros2.trajectory_topic("/scaled_joint_trajectory_controller/follow_joint_trajectory") == \
        "/scaled_joint_trajectory_controller/joint_trajectory"
    assert "127.0.0.1" in _ros2.LOOPBACK_XML and "<AllowMulticast>false</AllowMulticast>" in _ros2.LOOPBACK_XML


#: a DDS domain of this test process's own, so no other participant on the machine shares its topics
DOMAIN = 100 + os.getpid() % 100


@pytest.mark.parametrize("interface", ["action", "topic"])
def test_contract_through_dds(env, tmp_path, interface):
    with StandIn("ros2", "ur5e", env=env, workdir=tmp_path, extra=["--domain-id", str(DOMAIN)]) as s:
        r = resolve("ros2:ur5e", domain_id=DOMAIN, interface=interface).connect(15)
        assert r.transport.interface == interface
        try:
            q0 = r.joint_state()
            assert np.abs(q0 - r.home).max() < 0.02
            target = np.clip(q0 + np.array([0.1, -0.05, 0.05, 0.1, -0.1, 0.1]), r.lower, r.upper)
            rep = r.follow(joint_move(q0, target, r.limits, 0.5))
            assert np.abs(r.joint_state() - target).max() < 0.02
            assert rep.first_motion_at - rep.sent_at < 0.5 and rep.max_tracking_error_rad < np.deg2rad(2.0)
            s.wait_for("done", 5)  # the topic interface has no result: the stand-in's own end may come a tick later
            assert [e["event"] for e in s.events()][:4] == ["ready", "goal", "first_motion", "done"]
            if interface == "action":  # the action's result is the stand-in's own end, not the joint states
                assert r.transport.result() == (True, "succeeded")
        finally:
            r.disconnect()


def test_action_server_rejects_and_cancels(env, tmp_path):
    """Through the action: a goal with the wrong joint names is rejected by the driver (send_goal's
    reply), and a cancel ends a running goal as canceled (get_result's reply), the arm holding."""
    with StandIn("ros2", "ur5e", env=env, workdir=tmp_path, extra=["--domain-id", str(DOMAIN)]) as s:
        r = resolve("ros2:ur5e", domain_id=DOMAIN).connect(15)
        tr = r.transport
        try:
            q0 = r.joint_state()
            bad = _ros2._ActionClient(DOMAIN, r.config.action)
            assert bad.wait_for_server(10)
            bad.send_goal(_ros2.FollowJointTrajectoryGoal(_ros2.JointTrajectory(
                _ros2.Header(), ["not_a_joint"] * 6, [_ros2.JointTrajectoryPoint(q0.tolist(), [], [], [], _ros2.duration(1.0))])))
            deadline = time.monotonic() + 5
            while bad.result() is None and time.monotonic() < deadline:
                time.sleep(0.02)
            assert bad.result() == (False, f"the action server on {r.config.action} rejected the goal")
            bad.close()
            assert tr.result() is None  # the other client's reply was not taken for this one's

            q = np.repeat(q0[None], 40, axis=0)
            q[:, 0] = np.linspace(q0[0], q0[0] + 0.4, 40)
            traj = time_trajectory(q, r.limits, 0.1)
            tr.send(traj, 0.0)
            s.wait_for("first_motion", 10)
            tr.cancel()
            deadline = time.monotonic() + 5
            while tr.result() is None and time.monotonic() < deadline:
                time.sleep(0.02)
            ok, text = tr.result()
            assert not ok and text.startswith("goal canceled"), text
            held = r.joint_state()
            time.sleep(0.5)
            assert np.abs(r.joint_state() - held).max() < 0.01 and abs(held[0] - q0[0]) < 0.35
            assert "cancel" in [e["event"] for e in s.events()]
        finally:
            r.disconnect()


def test_depth_camera_topics_over_dds(env, tmp_path):
    """The ROS 2 stand-in's simulated depth camera (sensor_msgs/Image 32FC1 and CameraInfo over DDS)
    arrives as a depth frame whose intrinsics are the camera's and whose pixels back-project onto the
    table top; its pose chained over /tf_static (tf2_msgs/TFMessage, transient local) is the
    stand-in's true one within 1e-6."""
    from tooluse.plugins.robots.ros.camera import subscribe_ros2, wait
    from tooluse.plugins.robots.ros.testing import assert_standin_depth_frame

    from tooluse.plugins.robots.ros.tf import listen_ros2

    with StandIn("ros2", "ur5e", env=env, workdir=tmp_path, extra=["--domain-id", str(DOMAIN)], camera=True) as s:
        latest = subscribe_ros2(domain_id=DOMAIN)
        frame = wait(latest, 30)
        latest.close()
        tree = listen_ros2(DOMAIN)  # joins after the stand-in's /tf_static was written: transient local
        try:
            T_base_cam, path = tree.wait_chain("base", frame.frame_id, 10)
        finally:
            tree.close()
        T_true = s.camera_pose()
    assert_standin_depth_frame(frame)
    # the camera's pose over DDS from tf: the UR's base frame -> camera_link -> ... -> the optical frame
    assert path == ["base", "camera_link", "camera_depth_frame", "camera_depth_optical_frame"]
    r = resolve("ros2:ur5e")
    assert r.config.tf_base == "base" and np.abs(r.T_world_base @ T_base_cam - T_true).max() < 1e-6


@pytest.mark.slow
def test_killing_the_dds_driver_stops_follow(env, tmp_path):
    ns = {"joint_states": "/k2/joint_states", "action": "/k2/ctrl/follow_joint_trajectory"}
    with StandIn("ros2", "ur5e", env=env, workdir=tmp_path, extra=["--domain-id", str(DOMAIN)], **ns) as s:
        r = resolve("ros2:ur5e", domain_id=DOMAIN, **ns).connect(15)
        try:
            q0 = r.joint_state()
            q = np.repeat(q0[None], 30, axis=0)
            q[:, 0] = np.linspace(q0[0], q0[0] + 0.3, 30)

            def killer():
                s.wait_for("first_motion", 30)
                time.sleep(0.3)
                s.kill()

            threading.Thread(target=killer, daemon=True).start()
            with pytest.raises(RobotConnectionError, match="joint states stopped arriving on /k2/joint_states"):
                r.follow(time_trajectory(q, r.limits, 0.1))
        finally:
            r.disconnect()


@pytest.mark.slow
def test_learned_push_through_ros2_reaches_the_goal(env, tmp_path):
    r = push_trial("ros2", "ur5e", 1, tmp_path, env)
    assert r["returncode"] == 0, r["stderr"]
    assert r["moved_cm"] > 5.0 and r["error_cm"] < 1.0, r


def test_rmw_ids_are_written_as_rmw_cyclonedds_writes_them():
    """``client_service_id_t``: the participant's GUID prefix and a big-endian counter; in USER_DATA as
    hex bytes joined by '.', the first padded to two characters with a space."""
    from tooluse.plugins.robots.ros import _rmw_ids as ids

    g = bytes(range(1, 17))
    cs = ids.csid(g, 0x0102A0FF)
    assert cs == bytes(range(1, 13)) + b"\x01\x02\xa0\xff"
    assert ids.csid_to_string(cs) == " 1.2.3.4.5.6.7.8.9.a.b.c.1.2.a0.ff"
    assert ids.csid_to_string(b"\xab" + b"\x00" * 15).startswith("ab.0.0")
    assert ids.user_data("clientid", cs) == b"clientid= 1.2.3.4.5.6.7.8.9.a.b.c.1.2.a0.ff;"
    assert ids.parse_user_data(b"clientid=x;serviceid=y;junk;") == {"clientid": "x", "serviceid": "y"}
    with pytest.raises(ValueError, match="16 bytes"):
        ids.csid(b"\x00" * 12, 1)


def _endpoints(dp, kind, want, timeout=10.0):
    """Builtin-topic samples (publications or subscriptions) on the DDS topics ``want``, by topic,
    once each topic has one."""
    from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication, BuiltinTopicDcpsSubscription

    rd = BuiltinDataReader(dp, BuiltinTopicDcpsPublication if kind == "pub" else BuiltinTopicDcpsSubscription)
    got: dict = {}
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for ep in rd.take(N=256):
            if getattr(ep, "topic_name", None) in want:
                got.setdefault(ep.topic_name, []).append(ep)
        if all(got.get(t) for t in want):
            break
        time.sleep(0.05)
    return got


@pytest.fixture(scope="module")
def ur5e_standin(env, tmp_path_factory):
    """One ROS 2 UR5e stand-in for the tests of the rmw ids."""
    with StandIn("ros2", "ur5e", env=env, workdir=tmp_path_factory.mktemp("ids"), extra=["--domain-id", str(DOMAIN)]) as s:
        yield s


def test_action_endpoints_announce_client_and_service_ids_as_rmw_does(ur5e_standin):
    """Each of the action client's three service clients announces ``clientid=<id>;`` in the USER_DATA
    of both its request writer and its reply reader (the same id on both, our participant's GUID
    prefix and a counter of its own), and the stand-in's server ``serviceid=<id>;`` on its request
    reader and reply writer (its participant's prefix): what rmw_cyclonedds' server matches before
    it answers (seen by this process's participant on DDS's builtin topics)."""
    from cyclonedds.core import Policy

    from tooluse.plugins.robots.ros import _rmw_ids as ids

    cfg = resolve("ros2:ur5e", domain_id=DOMAIN).config
    client = _ros2._ActionClient(DOMAIN, cfg.action)
    try:
        assert client.wait_for_server(10)
        dp = _ros2.participant(DOMAIN)
        mine = dp.guid.bytes
        t = _ros2.action_topics(cfg.action)
        pubs = _endpoints(dp, "pub", {t[f"{s}_rq"] for s in client.ids})  # our request writers
        subs = _endpoints(dp, "sub", {t[f"{s}_rr"] for s in client.ids})  # our reply readers

        def announced(ep):
            return ids.parse_user_data(ep.qos[Policy.Userdata].data if Policy.Userdata in ep.qos else b"")

        counters = set()
        for svc, cs in client.ids.items():
            assert cs[:12] == mine[:12]
            counters.add(cs[12:])
            want = ids.csid_to_string(cs)
            # (this process's earlier clients' endpoints may still be there, announcing their own ids)
            ours = [("writer", announced(ep)) for ep in pubs[t[f"{svc}_rq"]] if ep.participant_key.bytes == mine] + \
                   [("reader", announced(ep)) for ep in subs[t[f"{svc}_rr"]] if ep.participant_key.bytes == mine]
            assert [e for e in ours if e[1].get("clientid") == want] == \
                [("writer", {"clientid": want}), ("reader", {"clientid": want})], (svc, ours)
            # the server's side, as our endpoints matched it
            w, rd = client._w[f"{svc}_rq"], client._r[["send_goal", "get_result", "cancel"].index(svc)]
            server = [w.get_matched_subscription_data(h) for h in w.get_matched_subscriptions()] + \
                     [rd.get_matched_publication_data(h) for h in rd.get_matched_publications()]
            by_participant: dict = {}
            for ep in server:  # (a stand-in stopped in an earlier test lingers until its lease ends)
                by_participant.setdefault(ep.participant_key.bytes, []).append(announced(ep))
            assert by_participant
            for key, ann in by_participant.items():
                assert len(ann) == 2 and ann[0] == ann[1] and set(ann[0]) == {"serviceid"}, (svc, ann)
                sid = bytes(int(b, 16) for b in ann[0]["serviceid"].split("."))
                assert sid[:12] == key[:12] and sid[:12] != mine[:12]
        assert len(counters) == 3
    finally:
        client.close()


def test_the_server_answers_only_a_client_whose_reply_reader_announces_its_id(ur5e_standin, monkeypatch):
    """The stand-in's server behaves as rmw_cyclonedds' does: a request from a writer announcing a
    ``clientid`` is answered once a reply reader announcing the same id is matched. Our client
    announces it on both endpoints and gets its (rejecting) reply; the same client with its reply
    readers made without the id gets none, and the server logs the dropped reply."""
    goal = _ros2.FollowJointTrajectoryGoal(_ros2.JointTrajectory(
        _ros2.Header(), ["not_a_joint"] * 6, [_ros2.JointTrajectoryPoint([0.0] * 6, [], [], [], _ros2.duration(1.0))]))

    def outcome(client, timeout):
        assert client.wait_for_server(10)
        client.send_goal(goal)
        deadline = time.monotonic() + timeout
        while client.result() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        return client.result()

    s = ur5e_standin
    action = resolve("ros2:ur5e", domain_id=DOMAIN).config.action
    good = _ros2._ActionClient(DOMAIN, action)
    try:
        assert outcome(good, 5) == (False, f"the action server on {action} rejected the goal")
    finally:
        good.close()
    real = _ros2.reader
    monkeypatch.setattr(_ros2, "reader", lambda *a, user_data=None, **kw: real(*a, **kw))
    mute = _ros2._ActionClient(DOMAIN, action)
    try:
        assert outcome(mute, 2) is None
        assert any(e["event"] == "reply_dropped" and e["service"] == "send_goal" for e in s.events())
    finally:
        mute.close()

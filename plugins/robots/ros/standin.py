"""A stand-in for a robot's ROS driver: the project's pybullet arm behind exactly the driver's
interfaces (joint states out, FollowJointTrajectory in), for tests and for trying a run without
hardware.

``python -m tooluse.plugins.robots.ros.standin ros1 baxter [--arm left] [--scene SCENE.json]
[--log EVENTS.jsonl] [--jolt-at S] [--camera ...] [--camera-link LINK]`` runs until SIGTERM/SIGINT. The arm is simulated with physics
in real time (position motors following the received trajectory's cubic Hermite spline with its
velocities as feed-forward, like a joint trajectory controller); joint states are published at
``--rate`` Hz. ``SCENE.json`` (optional) is ``{"task": NAME, "config": TASK-CONFIG, "grasp": POSE,
"q0": [...]}``: the task's scene is built, the tool held at the grasp, and the manipulandum's pose
is published as ``geometry_msgs/PoseStamped`` on ``/tooluse_standin/manipulandum`` (standing in for
a tracker). As robot_state_publisher does, the arm's description is published on tf: its fixed
joints once on ``/tf_static``, its moving joints on ``/tf`` with a joint state at most ``--tf-rate``
times a second (50 Hz, ROS 1 robot_state_publisher's publish_frequency), stamped as the joint state is (the physics step's time; :mod:`.robot_state`). ``--camera-link LINK`` mounts the
simulated depth camera on a link (a wrist camera): its images are stamped with the step they show
and a ``frame`` event logs each one's true pose. ``--jolt-at S`` knocks joint 1 by 0.2 rad S seconds after the first trajectory starts
(a tracking fault). Events (wall-clock ``time.time()``) go to ``--log`` as JSON lines: ready,
goal, first_motion, done, cancel, jolt, and final (with the manipulandum's pose) on exit.
"""

from __future__ import annotations

import argparse
import json
import signal
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from .motion import Timed, sample


class SimArm:
    """The physics side of a stand-in: a world, the arm, optionally a task scene with the held tool."""

    def __init__(self, model: Any, scene: dict[str, Any] | None = None) -> None:
        import pybullet as p

        from tooluse.core.documents import Pose, TaskConfig
        from tooluse.core.evaluation import sim_params
        from tooluse.core.interfaces import DEFAULT_SIM_PARAMS
        from tooluse.core.plugins import get_plugin_manager
        from tooluse.core.quiet import quiet_fd
        from tooluse.core.sim import World

        self.p, self.model = p, model
        task = get_plugin_manager().get("tasks", scene["task"]) if scene else None
        self.prm = sim_params(task) if task is not None else dict(DEFAULT_SIM_PARAMS)
        with quiet_fd(1):
            self.world = World(kinematic=False, time_step=self.prm["time_step"])
        self.world.client.setPhysicsEngineParameter(numSolverIterations=int(self.prm["solver_iterations"]))
        self.manipulandum: str | None = None
        if task is not None:
            cfg = TaskConfig.model_validate(scene["config"])
            names = task.build_scene(self.world, cfg) or {}
            self.manipulandum = getattr(task, "manipulandum_name", None)
            if self.manipulandum not in self.world.bodies:
                self.manipulandum = next(iter(names.values()), None)
        else:
            self.world.add_table()
        self.arm = self.world.add_robot(model)
        q0 = np.asarray(scene.get("q0", model.home) if scene else model.home, dtype=float)
        self.arm.set_joints(q0)
        if task is not None and scene.get("grasp") is not None:
            G = Pose.model_validate(scene["grasp"]).matrix()
            task.add_tool(self.world, self.arm.flange_pose() @ G, "tool")
            self.arm.attach_tool("tool", G)
            tb = self.world.body("tool")  # the gripper holding the tool is not modelled (as in evaluation)
            for link in range(-1, self.world.client.getNumJoints(self.arm.body)):
                self.world.client.setCollisionFilterPair(tb, self.arm.body, -1, link, 0)
        self.hold = q0.copy()
        self.dof = model.dof

    def drive(self, q: np.ndarray, qd: np.ndarray) -> None:
        c, n = self.world.client, self.dof
        c.setJointMotorControlArray(self.arm.body, self.arm.joint_indices, self.p.POSITION_CONTROL,
                                    targetPositions=q.tolist(), targetVelocities=qd.tolist(),
                                    forces=[float(self.prm["motor_force"])] * n,
                                    positionGains=[float(self.prm["position_gain"])] * n, velocityGains=[1.0] * n)

    def step(self) -> None:
        self.world.client.stepSimulation()

    def joints(self) -> tuple[np.ndarray, np.ndarray]:
        st = self.world.client.getJointStates(self.arm.body, self.arm.joint_indices)
        return np.array([s[0] for s in st]), np.array([s[1] for s in st])

    def jolt(self, joint: int, by: float) -> None:
        q, _ = self.joints()
        self.world.client.resetJointState(self.arm.body, self.arm.joint_indices[joint], float(q[joint] + by), 0.0)

    def link_pose(self, link: str) -> np.ndarray:
        """``T_world_link`` (4, 4) of a link of the arm as the physics has it (pybullet's forward
        kinematics, not the description's maths that the published tf uses)."""
        return self.arm.link_pose(link)

    def manipulandum_pose(self) -> np.ndarray | None:
        return None if self.manipulandum is None else self.world.pose(self.manipulandum)


class Controller:
    """A joint trajectory controller on a :class:`SimArm`, stepped in real time by :meth:`run`.

    Middleware adapters call :meth:`accept` (a goal in model joint order), :meth:`cancel`, and get
    :meth:`state` for their joint-state messages; ``on_done(goal_id, ok, text)`` ends a goal."""

    def __init__(self, sim: SimArm, log: Path | None = None, jolt_at: float | None = None,
                 goal_tolerance: float = 0.05) -> None:
        self.sim, self.log_path, self.jolt_at, self.goal_tolerance = sim, log, jolt_at, goal_tolerance
        self.lock = threading.Lock()
        self.goal: tuple[Any, Timed, float, float] | None = None  # (id, trajectory, start, time tolerance)
        self.on_done = lambda gid, ok, text: None
        self._moved = False
        self._jolted = False
        self._first_start: float | None = None
        self.stop_event = threading.Event()
        #: wall-clock time of a monotonic one: the stamps of joint states and images (the tick's time)
        self.clock_offset = time.time() - time.monotonic()
        self._state = sim.joints()
        #: how the driver counts the joints (a backend.DriverConfig; None: as the model)
        self.driver: Any = None
        self._stamp = time.time()
        self.camera: Any = None  # a camera.SimCamera, rendered in the physics thread every camera_period s
        self.camera_tf: list[Any] = []  # its tf chain [(parent, child, T)], published on /tf_static
        self.camera_period = 0.5
        #: a wrist camera: (link, T_link_cam): its pose follows the link; it renders while the arm moves
        self.camera_mount: tuple[str, np.ndarray] | None = None
        self.render_moving = False  # render while a trajectory runs too (a wrist camera, unless told not to)
        self.depth: tuple[int, Any, float] | None = None  # (frame number, depth (H, W), stamp: wall s)
        self._last_render = 0.0
        #: robot_state_publisher's part: a robot_state.LinkTransforms of the arm's description, published
        #: at most tf_rate times a second (ROS 1's robot_state_publisher: publish_frequency, 50 Hz)
        self.links: Any = None
        self.tf_rate = 50.0

    def tf_due(self, stamp: float, last: float | None) -> bool:
        """Whether the links at a joint state stamped ``stamp`` go on /tf (the last sent at ``last``)."""
        return self.links is not None and (last is None or stamp - last >= 0.999 / self.tf_rate)

    def camera_info(self) -> dict[str, Any]:
        """The camera's true pose ``T_world_cam`` (what an extrinsic calibration gives), for the log."""
        if self.camera is None:
            return {}
        return {"camera_T_world_cam": np.round(self.camera.T_world_cam, 9).tolist(),
                "camera_tf": [[parent, child] for parent, child, _ in self.camera_tf],
                "camera_link": None if self.camera_mount is None else self.camera_mount[0]}

    def event(self, kind: str, **data: Any) -> None:
        if self.log_path is not None:
            with open(self.log_path, "a") as f:
                f.write(json.dumps({"event": kind, "time": time.time(), **data}) + "\n")

    def accept(self, gid: Any, traj: Timed, start_wall: float | None, time_tolerance: float) -> None:
        start = time.monotonic() + (0.0 if start_wall is None else max(0.0, start_wall - time.time()))
        with self.lock:
            old = self.goal
            self.goal = (gid, traj, start, time_tolerance)
            self._moved = False
            self._q_at_goal = self._state[0].copy()
            if self._first_start is None:
                self._first_start = start
        self.event("goal", points=len(traj.t), duration=traj.duration)
        if old is not None:
            self.on_done(old[0], False, "preempted by a new goal")

    def cancel(self, gid: Any) -> bool:
        with self.lock:
            if self.goal is None or (gid is not None and self.goal[0] != gid):
                return False
            self.goal = None
            self.sim.hold = self._state[0].copy()
        self.event("cancel")
        return True

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        with self.lock:
            return self._state

    def for_driver(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joints and velocities of the model as the driver publishes them (its signs and zeros)."""
        if self.driver is None:
            return q, qd
        return self.driver.to_driver(q), self.driver.to_driver(qd, velocity=True)

    def stamped_state(self) -> tuple[float, np.ndarray, np.ndarray]:
        """``(stamp, q, qd)``: the joints and the wall-clock time (s) of the physics step they are from."""
        with self.lock:
            return (self._stamp, *self._state)

    def static_tf(self) -> list[Any]:
        """What goes on /tf_static: the description's fixed joints and the camera's chain."""
        return (self.links.fixed() if self.links is not None else []) + list(self.camera_tf)

    def moving_tf(self, q: np.ndarray) -> list[Any]:
        """What goes on /tf for joints ``q`` (model order): the description's moving joints."""
        if self.links is None:
            return []
        return self.links.moving(dict(zip(self.sim.model.joint_names, (float(v) for v in q))))

    def run(self) -> None:
        """Step physics in real time (``time_step`` per step) until :attr:`stop_event` is set."""
        dt = self.sim.prm["time_step"]
        t_next = time.monotonic()
        while not self.stop_event.is_set():
            now = time.monotonic()
            if now < t_next:
                time.sleep(min(t_next - now, 0.002))
                continue
            if now - t_next > 0.5:  # fell far behind (machine busy): pause the motion, never jump ahead
                skipped, t_next = now - t_next, now
                with self.lock:
                    if self.goal is not None:
                        gid, traj, start, tol = self.goal
                        self.goal = (gid, traj, start + skipped, tol)
                self.event("paused", seconds=skipped)
            # the controller's clock is the step's scheduled time: when the process was held up, the
            # steps it owes run back to back with their own times, so the motion never jumps ahead
            self._tick(t_next)
            t_next += dt

    def _tick(self, now: float) -> None:
        finished = None
        with self.lock:
            goal = self.goal
            if goal is not None:
                gid, traj, start, tol = goal
                t = now - start
                if t < 0:
                    q_d, qd_d = traj.q[0], np.zeros(self.sim.dof)
                else:
                    q_d, qd_d = (a[0] for a in sample(traj, [t]))
                q_now = self._state[0]
                if t > traj.duration:
                    err = float(np.abs(q_now - traj.q[-1]).max())
                    if err <= self.goal_tolerance:
                        finished = (gid, True, "succeeded")
                    elif t > traj.duration + tol:
                        finished = (gid, False, f"goal tolerance violated: {err:.3f} rad off the last point")
                    if finished:
                        self.goal = None
                        self.sim.hold = traj.q[-1].copy()
            else:
                q_d, qd_d = self.sim.hold, np.zeros(self.sim.dof)
        self.sim.drive(np.asarray(q_d), np.asarray(qd_d))
        if (self.jolt_at is not None and not self._jolted and self._first_start is not None
                and now - self._first_start >= self.jolt_at):
            self._jolted = True
            self.sim.jolt(0, 0.2)
            self.event("jolt", joint=0, by_rad=0.2)
        self.sim.step()
        # a fixed camera renders while no trajectory runs (TinyRenderer would hold up the real-time
        # physics); a wrist camera while the arm moves too (the steps it holds up run after it, each
        # with its own time)
        stamp = now + self.clock_offset
        if (self.camera is not None and (goal is None or self.render_moving)
                and now - self._last_render >= self.camera_period):
            self._last_render = now
            T_cam = None
            if self.camera_mount is not None:
                T_cam = self.sim.link_pose(self.camera_mount[0]) @ self.camera_mount[1]
            d = self.camera.render(self.sim.world.client, T_cam)
            with self.lock:
                n = 0 if self.depth is None else self.depth[0] + 1
                self.depth = (n, d, stamp)
            if T_cam is not None:
                self.event("frame", n=n, stamp=stamp, T_world_cam=np.round(T_cam, 9).tolist())
        st = self.sim.joints()
        with self.lock:
            self._state = st
            self._stamp = stamp
            if goal is not None and not self._moved and np.abs(st[0] - self._q_at_goal).max() > 1e-4:
                self._moved = True
                moved = True
            else:
                moved = False
        if moved:
            self.event("first_motion")
        if finished:
            self.event("done", ok=finished[1], text=finished[2])
            self.on_done(*finished)


# ----------------------------------------------------------------------------- a received goal


class GoalRefused(Exception):
    """A trajectory a joint trajectory controller would refuse: ``joints`` (names not the arm's) or
    ``goal`` (times not increasing, positions not finite or outside the limits)."""

    def __init__(self, kind: str, reason: str) -> None:
        super().__init__(reason)
        self.kind, self.reason = kind, reason


def plan_from_goal(msg_names: Any, points: list[tuple[float, Any, Any]], stamp: float, names: tuple[str, ...],
                   model: Any, ctl: Controller) -> tuple[Timed, float | None]:
    """A received trajectory (the message's joint names, per point ``(time_from_start s, positions,
    velocities)``, the header stamp in s) in the model's joint order, from where the arm is when its
    first point is later than 0, and its start stamp (None: now); :class:`GoalRefused` when a
    controller would refuse it. Either middleware's adapter calls it."""
    msg_names = list(msg_names)
    if sorted(msg_names) != sorted(names):
        raise GoalRefused("joints", f"expected joints {list(names)}, got {msg_names}")
    order = [msg_names.index(n) for n in names]
    t = np.array([p[0] for p in points])
    q = np.array([[p[1][i] for i in order] for p in points])
    qd = np.array([[p[2][i] for i in order] if len(p[2]) == len(names) else [0.0] * len(names) for p in points])
    if ctl.driver is not None:  # the goal counts the joints as the driver does
        q, qd = ctl.driver.to_model(q), ctl.driver.to_model(qd, velocity=True)
    if np.any(np.diff(t) <= 0) or not np.all(np.isfinite(q)) or np.any(q < model.lower - 1e-6) or np.any(q > model.upper + 1e-6):
        raise GoalRefused("goal", "times not increasing or positions outside the joint limits")
    if t[0] > 0:  # the controller starts from where the arm is
        q0 = ctl.state()[0]
        t, q, qd = np.r_[0.0, t], np.vstack([q0, q]), np.vstack([np.zeros(len(names)), qd])
    return Timed(t, q, qd), (stamp if stamp > 0 else None)


# ----------------------------------------------------------------------------- ROS 1 adapter


def serve_ros1(ctl: Controller, model: Any, joint_states: str, action: str, names: tuple[str, ...],
               rate: float, stamp_names: tuple[str, ...] = ()) -> None:
    """Publish joint states and serve FollowJointTrajectory over ROS 1 until ``ctl.stop_event``."""
    from ._ros1 import init_node
    from ._ros1_env import control_msgs, ros1

    R, cm = ros1(), control_msgs()
    rospy = init_node(name="tooluse_standin")
    pub = rospy.Publisher(joint_states, R.sensor_msgs.JointState, queue_size=1, tcp_nodelay=True)
    pose_pub = rospy.Publisher("/tooluse_standin/manipulandum", R.geometry_msgs.PoseStamped, queue_size=1)
    handles: dict[Any, Any] = {}

    def on_goal(gh: Any) -> None:
        goal = gh.get_goal()
        jt = goal.trajectory
        res = cm.FollowJointTrajectoryResult()
        try:
            if not jt.points:
                raise GoalRefused("joints", f"expected joints {list(names)}, got {list(jt.joint_names)}")
            traj, start = plan_from_goal(jt.joint_names, [(p.time_from_start.to_sec(), p.positions, p.velocities)
                                                          for p in jt.points], jt.header.stamp.to_sec(), names, model, ctl)
        except GoalRefused as why:
            res.error_code = res.INVALID_JOINTS if why.kind == "joints" else res.INVALID_GOAL
            res.error_string = why.reason
            gh.set_rejected(res, res.error_string)
            return
        gh.set_accepted()
        handles[gh.get_goal_id().id] = gh
        ctl.accept(gh.get_goal_id().id, traj, start, max(goal.goal_time_tolerance.to_sec(), 0.5))

    def on_cancel(gh: Any) -> None:
        gid = gh.get_goal_id().id
        ctl.cancel(gid)
        gh.set_canceled()
        handles.pop(gid, None)

    def on_done(gid: Any, ok: bool, text: str) -> None:
        gh = handles.pop(gid, None)
        if gh is None:
            return
        res = cm.FollowJointTrajectoryResult()
        if ok:
            gh.set_succeeded(res)
        else:
            res.error_code, res.error_string = res.GOAL_TOLERANCE_VIOLATED, text
            gh.set_aborted(res, text)

    ctl.on_done = on_done
    cam_pubs = None
    if ctl.camera is not None:
        from .camera import DEPTH_TOPIC, INFO_TOPIC

        cam_pubs = (rospy.Publisher(DEPTH_TOPIC, R.sensor_msgs.Image, queue_size=1),
                    rospy.Publisher(INFO_TOPIC, R.sensor_msgs.CameraInfo, queue_size=1, latch=True))
    sent_frame = -1
    from .tf import ros1_message, tf2_msgs_ros1

    tf_pub = None
    if ctl.static_tf():  # latched, all in one message (one latched message per topic and node)
        static_pub = rospy.Publisher("/tf_static", tf2_msgs_ros1().TFMessage, queue_size=1, latch=True)
        static_pub.publish(ros1_message(ctl.static_tf(), R, rospy))
    if ctl.links is not None:
        tf_pub = rospy.Publisher("/tf", tf2_msgs_ros1().TFMessage, queue_size=100, tcp_nodelay=True)
    server = R.actionlib.ActionServer(action, cm.FollowJointTrajectoryAction, on_goal, on_cancel, auto_start=False)
    server.start()
    all_names = list(stamp_names) + list(names)
    extra = [0.0] * len(stamp_names)
    ctl.event("ready", **ctl.camera_info())
    period, k, sent_stamp = 1.0 / rate, 0, None
    while not ctl.stop_event.is_set():
        t, q, qd = ctl.stamped_state()
        dq, dqd = ctl.for_driver(q, qd)  # as the driver counts the joints
        msg = R.sensor_msgs.JointState(name=all_names, position=extra + dq.tolist(), velocity=extra + dqd.tolist(),
                                       effort=[])
        msg.header.stamp = rospy.Time.from_sec(t)  # when the joints were measured (the physics step's time)
        pub.publish(msg)
        if tf_pub is not None and ctl.tf_due(t, sent_stamp):  # robot_state_publisher: at the joint state's stamp
            sent_stamp = t
            tf_pub.publish(ros1_message(ctl.moving_tf(q), R, rospy, t))
        k += 1
        if k % max(1, int(rate / 10)) == 0:
            T = ctl.sim.manipulandum_pose()
            if T is not None:
                pose_pub.publish(_pose_stamped(R, rospy, T))
        if cam_pubs is not None and ctl.depth is not None and ctl.depth[0] != sent_frame:
            from .camera import ros1_messages

            sent_frame, depth, shot = ctl.depth
            img, info = ros1_messages(ctl.camera, depth, R, rospy, shot)
            cam_pubs[1].publish(info)
            cam_pubs[0].publish(img)
        time.sleep(period)


def _pose_stamped(R: Any, rospy: Any, T: np.ndarray) -> Any:
    from tooluse.core.documents import Pose

    pose = Pose.from_matrix(T)
    msg = R.geometry_msgs.PoseStamped()
    msg.header.stamp, msg.header.frame_id = rospy.Time.now(), "world"
    msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = pose.position
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = pose.quaternion
    return msg


# ----------------------------------------------------------------------------- entry point


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m tooluse.plugins.robots.ros.standin", description=__doc__.split("\n\n")[0])
    ap.add_argument("middleware", choices=["ros1", "ros2"])
    ap.add_argument("robot", help="ur5e, baxter, youbot (the driver profile and the simulated model)")
    ap.add_argument("--arm", default=None, help="baxter: left or right")
    ap.add_argument("--scene", type=Path, default=None)
    ap.add_argument("--log", type=Path, default=None)
    ap.add_argument("--robot-param", action="append", default=[], metavar="KEY=VALUE",
                    help="a parameter of the model, as tooluse run takes it (urdf: path=FILE, flange_link=LINK)")
    ap.add_argument("--rate", type=float, default=100.0, help="joint states per second")
    ap.add_argument("--jolt-at", type=float, default=None)
    ap.add_argument("--domain-id", type=int, default=0, help="ROS 2 domain")
    ap.add_argument("--joint-states", default=None, help="joint-state topic (default: the driver's)")
    ap.add_argument("--action", default=None, help="FollowJointTrajectory action (default: the driver's)")
    ap.add_argument("--camera", action="store_true", help="publish a simulated depth camera (ROS 1 or 2: "
                    "/camera/depth/image_rect, /camera/depth/camera_info; camera.SimCamera's default pose)")
    ap.add_argument("--camera-eye", default=None, help="X,Y,Z of the camera (world, m; implies --camera)")
    ap.add_argument("--camera-target", default=None, help="X,Y,Z the camera looks at (world, m)")
    ap.add_argument("--camera-size", default=None, help="W,H in pixels (default 160,120)")
    ap.add_argument("--camera-noise", type=float, default=0.0, help="depth noise, standard deviation in m")
    ap.add_argument("--camera-principal-error", type=float, default=0.0,
                    help="publish the principal point this many pixels off (a badly calibrated camera)")
    ap.add_argument("--camera-tf-error-deg", type=float, default=0.0,
                    help="publish the camera's mount on /tf_static turned this much about camera_link's z "
                         "(a wrong extrinsic calibration; the camera renders from its true pose)")
    ap.add_argument("--camera-link", default=None,
                    help="mount the camera on this link of the arm (a wrist camera): where the eye and target "
                         "put it at the start, fixed to the link; its mount is published from the link's tf frame "
                         "and it renders while the arm moves")
    ap.add_argument("--camera-period", type=float, default=0.5, help="seconds between rendered frames")
    ap.add_argument("--tf-rate", type=float, default=50.0, help="the arm's links on /tf at most this often (Hz)")
    ap.add_argument("--camera-still-only", action="store_true",
                    help="a --camera-link camera renders only while no trajectory runs (TinyRenderer runs in the "
                         "physics process and holds up its joint states on a busy machine)")
    args = ap.parse_args(argv)

    from .cli import parse_params
    from .profiles import resolve

    params: dict[str, Any] = parse_params(args.robot_param) | ({"arm": args.arm} if args.arm else {})
    params |= {k: v for k, v in (("joint_states", args.joint_states), ("action", args.action)) if v}
    backend = resolve(f"{args.middleware}:{args.robot}", **params)
    model = backend.model
    scene = json.loads(args.scene.read_text()) if args.scene else None
    sim = SimArm(model, scene)
    ctl = Controller(sim, args.log, args.jolt_at)
    ctl.driver = backend.config
    from .robot_state import LinkTransforms

    # robot_state_publisher's part: the description's links, its base link named as the driver's tf does
    rename = {model.base_link: backend.config.tf_base}
    ctl.links = LinkTransforms(model.urdf_path, rename)
    ctl.tf_rate = args.tf_rate
    if args.camera or args.camera_eye or args.camera_target or args.camera_size or args.camera_link:
        from .camera import SimCamera

        kw: dict[str, Any] = {}
        for key, val in (("eye", args.camera_eye), ("target", args.camera_target)):
            if val:
                kw[key] = [float(v) for v in val.split(",")]
        if args.camera_size:
            kw["width"], kw["height"] = (int(v) for v in args.camera_size.split(","))
        ctl.camera = SimCamera(noise_m=args.camera_noise, principal_error_px=args.camera_principal_error, **kw)
        ctl.camera_period = args.camera_period
        from tooluse.core import se3

        from .camera import OPTICAL_FRAME
        from .tf import camera_chain

        # what robot_state_publisher (the mount) and the camera driver (its own frames) publish
        if args.camera_link:
            T_link_cam = se3.inv(sim.link_pose(args.camera_link)) @ ctl.camera.T_world_cam
            ctl.camera_mount = (args.camera_link, T_link_cam)
            ctl.render_moving = not args.camera_still_only
            ctl.camera_tf = camera_chain(rename.get(args.camera_link, args.camera_link), T_link_cam, OPTICAL_FRAME,
                                         args.camera_tf_error_deg)
        else:
            ctl.camera_tf = camera_chain(backend.config.tf_base, se3.inv(model.T_world_base) @ ctl.camera.T_world_cam,
                                         OPTICAL_FRAME, args.camera_tf_error_deg)
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: ctl.stop_event.set())
    worker = threading.Thread(target=ctl.run, daemon=True)
    worker.start()
    cfg = backend.config
    # Baxter's driver publishes the head and the other arm too: the back-end must pick its joints by name
    others = ("head_pan", "head_nod") if model.name == "baxter" else ()
    try:
        if args.middleware == "ros1":
            serve_ros1(ctl, model, cfg.joint_states, cfg.action, cfg.joint_names, args.rate, others)
        else:
            from ._ros2 import serve_ros2

            serve_ros2(ctl, model, cfg.joint_states, cfg.action, cfg.joint_names, args.rate, args.domain_id)
    finally:
        ctl.stop_event.set()
        worker.join(2.0)
        T = sim.manipulandum_pose()
        from tooluse.core.documents import Pose

        ctl.event("final", joints=ctl.state()[0].tolist(),
                  manipulandum=None if T is None else Pose.from_matrix(T).model_dump(mode="json"))


if __name__ == "__main__":
    main()

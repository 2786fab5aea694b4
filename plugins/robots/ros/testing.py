"""Run the middleware and a stand-in driver on loopback: for tests, benchmarks and trying a run.

>>> with Roscore() as core:                       # a real roscore on 127.0.0.1:<free port>
...     with StandIn("ros1", "baxter", env=core.env) as s:
...         ...                                   # tooluse run ... --robot ros1:baxter, with core.env
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ._ros1_env import RosUnavailable


def free_port() -> int:
    """A TCP port free on 127.0.0.1 at the time of the call."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Roscore:
    """``roscore -p PORT`` on loopback (ROS_IP=127.0.0.1), its logs under a temporary ROS_HOME."""

    def __init__(self, port: int | None = None, timeout: float = 20.0) -> None:
        self.port, self.timeout = port or free_port(), timeout
        self.home = Path(tempfile.mkdtemp(prefix="tooluse-roshome-"))
        self.uri = f"http://127.0.0.1:{self.port}"
        self.env = {**os.environ, "ROS_MASTER_URI": self.uri, "ROS_IP": "127.0.0.1", "ROS_HOME": str(self.home)}
        self.env.pop("ROS_HOSTNAME", None)
        self.proc: subprocess.Popen | None = None

    def start(self) -> "Roscore":
        from ._ros1 import master_online

        exe = shutil.which("roscore")
        if exe is None:
            raise RosUnavailable("roscore is not on the PATH (apt-get install ros-core)")
        self.proc = subprocess.Popen([exe, "-p", str(self.port)], env=self.env, stdout=subprocess.DEVNULL,
                                     stderr=subprocess.DEVNULL, start_new_session=True)
        deadline = time.monotonic() + self.timeout
        while not master_online(self.uri, 0.5):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                self.stop()
                raise RosUnavailable(f"roscore did not come up on {self.uri}")
            time.sleep(0.1)
        return self

    def stop(self) -> None:
        if self.proc is not None and self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGINT)
            try:
                self.proc.wait(10)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self.proc = None
        shutil.rmtree(self.home, ignore_errors=True)

    def __enter__(self) -> "Roscore":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()


class StandIn:
    """A stand-in driver process (:mod:`.standin`), waited for until it has announced itself ready."""

    def __init__(self, middleware: str, robot: str, env: dict[str, str], arm: str | None = None,
                 scene: dict[str, Any] | None = None, jolt_at: float | None = None, workdir: Path | None = None,
                 extra: list[str] | None = None, timeout: float = 90.0, joint_states: str | None = None,
                 action: str | None = None, camera: bool = False) -> None:
        self.dir = Path(workdir or tempfile.mkdtemp(prefix="tooluse-standin-"))
        self.dir.mkdir(parents=True, exist_ok=True)
        self.log = self.dir / f"standin-{middleware}-{robot}-{os.getpid()}-{time.monotonic_ns()}.jsonl"
        cmd = [sys.executable, "-m", "tooluse.plugins.robots.ros.standin", middleware, robot, "--log", str(self.log)]
        if arm:
            cmd += ["--arm", arm]
        if scene is not None:
            path = self.log.with_suffix(".scene.json")
            path.write_text(json.dumps(scene))
            cmd += ["--scene", str(path)]
        if jolt_at is not None:
            cmd += ["--jolt-at", str(jolt_at)]
        if joint_states:
            cmd += ["--joint-states", joint_states]
        if action:
            cmd += ["--action", action]
        if camera:
            cmd += ["--camera"]
        self.cmd, self.env, self.timeout = cmd + list(extra or []), env, timeout
        self.proc: subprocess.Popen | None = None

    def start(self) -> "StandIn":
        self.proc = subprocess.Popen(self.cmd, env=self.env, stdout=subprocess.DEVNULL,
                                     stderr=open(self.log.with_suffix(".stderr"), "w"))
        deadline = time.monotonic() + self.timeout
        while not any(e["event"] == "ready" for e in self.events()):
            if self.proc.poll() is not None or time.monotonic() > deadline:
                err = self.log.with_suffix(".stderr").read_text()[-2000:] if self.log.with_suffix(".stderr").exists() else ""
                self.stop()
                raise RuntimeError(f"stand-in did not start: {err}")
            time.sleep(0.05)
        return self

    def camera_pose(self) -> Any:
        """The simulated camera's true ``T_world_cam`` (4, 4) from the ready event, None without one."""
        import numpy as np

        ready = next((e for e in self.events() if e["event"] == "ready"), {})
        T = ready.get("camera_T_world_cam")
        return None if T is None else np.array(T)

    def events(self) -> list[dict[str, Any]]:
        if not self.log.exists():
            return []
        return [json.loads(line) for line in self.log.read_text().splitlines() if line.strip()]

    def wait_for(self, kind: str, timeout: float = 30.0, client: subprocess.Popen | None = None) -> dict[str, Any]:
        """The first event of ``kind``; raises when it has not come within ``timeout`` s or ``client``
        (the process expected to cause it) has ended."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if client is not None and client.poll() is not None:
                raise RuntimeError(f"the client ended (exit {client.returncode}) before {kind!r}: {client.stderr.read() if client.stderr else ''}")
            for e in self.events():
                if e["event"] == kind:
                    return e
            time.sleep(0.02)
        raise TimeoutError(f"stand-in event {kind!r} not seen within {timeout} s")

    def kill(self) -> None:
        """SIGKILL: the driver dies without a word."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()

    def stop(self) -> dict[str, Any] | None:
        """SIGTERM and wait; returns the ``final`` event (manipulandum pose) when it was written."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return next((e for e in self.events() if e["event"] == "final"), None)

    def __enter__(self) -> "StandIn":
        return self.start()

    def __exit__(self, *exc: Any) -> None:
        self.stop()


def clear_start(model: Any, xy: Any, heights: tuple[float, ...] = (0.25, 0.22, 0.2, 0.18, 0.16)) -> list[float]:
    """Joints of ``model`` with the flange pointing down above ``xy`` (world, m) at the first
    reachable height of ``heights``: a start where a held tool is clear of the table."""
    import numpy as np

    from tooluse.core.robot import top_down

    for z in heights:
        res = model.ik_world(top_down([float(xy[0]), float(xy[1]), z], np.pi / 2), model.home)
        if res.success:
            return [float(v) for v in res.q]
    return [float(v) for v in model.home]


@dataclass
class Perceive:
    """How :func:`push_trial` perceives the block's start through the stand-in's depth camera.

    The configuration given to ``tooluse run`` has the start ``start_error_m`` off the true one
    (across the push, where the rake would miss it) and turned ``start_error_deg``: only the
    camera can tell where the block is.
    ``camera`` False runs that wrong configuration without perception (the control). To break it
    on purpose: ``pose_error_m`` shifts the camera pose given to the run along world x, and
    ``principal_error_px`` makes the stand-in publish a principal point that many pixels off.
    ``tf``: the run reads the camera's pose from the stand-in's /tf_static (``--camera /camera``)
    instead of a file; ``tf_error_deg`` has the stand-in publish its mount turned that much.
    ``grasp``: the run also perceives the grasp (``--perceive-grasp``), given one ``grasp_offset_m``
    off the held one (along the tool's z). ``wrist``: the camera is on the arm's wrist link
    (:func:`wrist_view`), its pose from tf (implies ``tf``)."""

    camera: bool = True
    wrist: bool = False
    tf: bool = False
    tf_error_deg: float = 0.0
    grasp: bool = False
    grasp_offset_m: float = 0.0
    start_error_m: float = 0.03
    start_error_deg: float = 20.0
    pose_error_m: float = 0.0
    principal_error_px: float = 0.0
    noise_m: float = 0.001
    size: tuple[int, int] = (320, 240)


def camera_view(model: Any) -> tuple[list[float], list[float]]:
    """``(eye, target)`` (world, m) of the stand-in's camera for a push on ``model``: looking at the
    middle of its workspace from in front and to the side, 0.55 m up."""
    ws = model.workspace
    c = [(ws.lower[0] + ws.upper[0]) / 2, (ws.lower[1] + ws.upper[1]) / 2, 0.0]
    return [c[0] + 0.45, c[1] - 0.35, 0.55], c


def wrist_view(model: Any, q: Any, look: Any, period: float = 0.1, size: tuple[int, int] = (320, 240)) -> list[str]:
    """Stand-in arguments of a wrist camera for a push: on the wrist link, at joints ``q`` 20 cm
    across the arm and 25 cm above the flange (a bracket), looking at ``look`` (world, m; the
    block). Of five placements tried at rest this one saw the block best on the youBot and the
    UR5e (benchmarks/bench_ros_wrist.py)."""
    import numpy as np

    args = wrist_camera_args(model, q, period=period, size=size, look=look)
    p = model.fk_world(np.asarray(q, float))[:3, 3]
    radial = p[:2] / max(float(np.linalg.norm(p[:2])), 1e-9)
    eye = p + np.array([-radial[1] * 0.20, radial[0] * 0.20, 0.25])
    args[args.index("--camera-eye") + 1] = ",".join(f"{v:.6f}" for v in eye)
    return args


def _wrong_start(cfg: Any, perceive: Perceive) -> Any:
    import numpy as np

    from tooluse.core import se3
    from tooluse.core.documents import Pose

    T = cfg.manipulandum_start.matrix()
    push = np.asarray(cfg.manipulandum_goal.position[:2]) - T[:2, 3]
    side = np.array([-push[1], push[0]]) / max(float(np.linalg.norm(push)), 1e-9)  # across the push
    d = perceive.start_error_m * side
    T_off = se3.transform_from(se3.so3_exp(np.array([0.0, 0.0, np.deg2rad(perceive.start_error_deg)])), [d[0], d[1], 0.0])
    T_w = T.copy()
    T_w[:3, :3] = T_off[:3, :3] @ T[:3, :3]
    T_w[:3, 3] += T_off[:3, 3]
    return cfg.model_copy(update={"manipulandum_start": Pose.from_matrix(T_w)})


def push_trial(middleware: str, robot: str, seed: int, workdir: Path, env: dict[str, str], speed: float = 0.2,
               start_speed: float = 0.2, demonstrations: int = 6, arm: str | None = None,
               extra: list[str] | None = None, state_timeout: float = 1.0,
               perceive: Perceive | None = None, domain_id: int | None = None) -> dict[str, Any]:
    """One learned push end to end: learn from the simulated teacher, sample a configuration in
    the robot's workspace (``seed``), start a stand-in holding the rake at the task's training
    grasp above the block, ``tooluse run`` through the back-end, and measure the block's final
    distance to the goal in the stand-in's physics. Returns the figures and the run's outputs.

    With ``perceive`` the stand-in publishes a depth camera, the run is given a wrong start
    (:class:`Perceive`) and ``--camera`` with the camera's pose; ``perception_error_mm`` is then the
    perceived start's distance to the true one.

    ``state_timeout`` (s, default 1.0 rather than the command's 0.3) tolerates a stand-in starved of
    CPU on a shared test machine; the stop on lost joint states itself is tested with the default.
    ``domain_id`` (ROS 2): the stand-in's and the run's DDS domain (``ROS_DOMAIN_ID``), default 0."""
    import numpy as np

    from tooluse.core.documents import Pose, dump_document
    from tooluse.core.plugins import get_plugin_manager

    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    pm = get_plugin_manager()
    task = pm.get("tasks", "push")
    skill_path = workdir / "push.skill.json"
    if not skill_path.exists():
        skill = pm.get("learners", "tristar").learn(task.demonstrate(demonstrations, seed=0), name=None, version="1.0.0")
        dump_document(skill, skill_path)
    model = pm.get("robots", robot).create(**({"arm": arm} if arm else {}))
    cfg = task.sample_config(np.random.default_rng(seed), workspace=model.workspace)
    cfg_path = workdir / f"config-{robot}-{seed}.json"
    dump_document(cfg if perceive is None else _wrong_start(cfg, perceive), cfg_path)
    G = task.training_grasp()
    grasp_path = workdir / "grasp.json"
    G_given = G.copy()
    if perceive is not None and perceive.grasp_offset_m:
        G_given = G @ np.array([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, perceive.grasp_offset_m], [0, 0, 0, 1.0]])
    grasp_path.write_text(json.dumps(Pose.from_matrix(G_given).model_dump(mode="json")))
    scene = {"task": "push", "config": cfg.model_dump(mode="json"), "grasp": Pose.from_matrix(G).model_dump(mode="json"),
             "q0": clear_start(model, cfg.manipulandum_start.position)}
    preview = workdir / f"run-{robot}-{seed}"
    cmd = [sys.executable, "-m", "tooluse.core", "run", str(skill_path), "--config", str(cfg_path), "--robot",
           f"{middleware}:{robot}", "--grasp", str(grasp_path), "--preview-dir", str(preview), "--yes",
           "--speed", str(speed), "--start-speed", str(start_speed), "--state-timeout", str(state_timeout)] + (["--robot-param", f"arm={arm}"] if arm else []) \
        + list(extra or [])
    cam_args: list[str] = []
    if perceive is not None and perceive.camera:
        eye, target = camera_view(model)
        cam_args = ["--camera-eye", ",".join(map(str, eye)), "--camera-target", ",".join(map(str, target)),
                    "--camera-size", f"{perceive.size[0]},{perceive.size[1]}", "--camera-noise", str(perceive.noise_m),
                    "--camera-principal-error", str(perceive.principal_error_px),
                    "--camera-tf-error-deg", str(perceive.tf_error_deg)]
        if perceive.wrist:  # the view replaced (later arguments win), the camera on the wrist link
            # frames only with the arm still: rendering 320 x 240 during the push held up the stand-in's
            # joint states past the run's 1 s limit at load 12 ("joint states stopped arriving")
            cam_args += wrist_view(model, scene["q0"], cfg.manipulandum_start.position, period=0.5,
                                   size=perceive.size) + ["--camera-still-only"]
    dds: list[str] = []
    if domain_id is not None:
        dds, env = ["--domain-id", str(domain_id)], {**env, "ROS_DOMAIN_ID": str(domain_id)}
    with StandIn(middleware, robot, env=env, arm=arm, scene=scene, workdir=workdir, extra=cam_args + dds) as s:
        T_true = s.camera_pose()
        if cam_args and perceive.grasp:
            cmd += ["--perceive-grasp"]
        if cam_args and (perceive.tf or perceive.wrist):
            cmd += ["--camera", "/camera"]
        elif cam_args:
            T_cam = T_true.copy()
            T_cam[0, 3] += perceive.pose_error_m
            cam_path = workdir / f"camera-{robot}-{seed}.json"
            cam_path.write_text(json.dumps(Pose.from_matrix(T_cam).model_dump(mode="json")))
            cmd += ["--camera", f"/camera={cam_path}"]
        t0 = time.time()
        res = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
        wall = time.time() - t0
        time.sleep(1.0)  # let the block come to rest
        final = s.stop()
        events = s.events()
    out: dict[str, Any] = {"robot": f"{middleware}:{robot}", "seed": seed, "returncode": res.returncode,
                           "stdout": res.stdout, "stderr": res.stderr, "wall_s": wall}
    goal = np.array(cfg.manipulandum_goal.position)
    if final and final.get("manipulandum"):
        p = np.array(final["manipulandum"]["position"])
        out["error_cm"] = float(np.linalg.norm(p[:2] - goal[:2]) * 100)
        out["moved_cm"] = float(np.linalg.norm(p[:2] - np.array(cfg.manipulandum_start.position)[:2]) * 100)
    seen = preview / "perception.json"
    if seen.exists():
        got = json.loads(seen.read_text())
        out["perception_error_mm"] = float(np.linalg.norm(np.array(got["perceived_start"]["position"])
                                                          - np.array(cfg.manipulandum_start.position)) * 1000)
        out["perception_s"] = got["time_s"]
        pose = got.get("camera_poses", [{}])[0]
        if pose.get("pose_from") == "tf" and T_true is not None:
            from tooluse.core.documents import Pose as P

            out["camera_pose_error_m"] = float(np.abs(P.model_validate(pose["T_world_cam"]).matrix() - T_true).max())
            out["tf_chain"] = pose["tf_chain"]
    seen_grasp = preview / "grasp.json"
    if seen_grasp.exists():
        from tooluse.core.evaluation.perception import pose_errors, symmetries

        got = json.loads(seen_grasp.read_text())
        syms = symmetries(task.tool_mesh())
        T_seen = Pose.model_validate(got["perceived_grasp"]).matrix()
        out["grasp_error_mm"], out["grasp_error_deg"], _ = pose_errors(T_seen, G, syms)  # mm, degrees
        out["given_grasp_error_mm"] = pose_errors(G_given, G, syms)[0]
        out["grasp_views"] = [("skipped" if "skipped" in v else "failed" if "failed" in v else "seen") for v in got["views"]]
        out["grasp_view_errors"] = [pose_errors(np.array(v["T_flange_tool"]), G, syms)[:2]  # (mm, deg) per view seen
                                    for v in got["views"] if "T_flange_tool" in v]
        out["grasp_s"] = got["time_s"]
    out["paused_s"] = float(sum(e.get("seconds", 0.0) for e in events if e["event"] == "paused"))
    run = preview / "run.json"
    if run.exists():
        rep = json.loads(run.read_text())
        goals = [e for e in events if e["event"] in ("goal", "first_motion")]
        # the skill's goal is the last 'goal'; its first motion the 'first_motion' after it
        last = max((i for i, e in enumerate(goals) if e["event"] == "goal"), default=None)
        fm = next((e for e in goals[last + 1:] if e["event"] == "first_motion"), None) if last is not None else None
        if rep.get("motion") and fm:
            out["latency_s"] = float(fm["time"] - rep["motion"]["sent_at"])
            out["max_tracking_error_deg"] = float(np.rad2deg(rep["motion"]["max_tracking_error_rad"]))
    return out


_SHARED: Roscore | None = None


def shared_roscore() -> Roscore:
    """One roscore per process, stopped at exit: rospy allows one node per process, talking to one
    master, so every test module of a session must use the same. Also points this process's own
    node at loopback (``ROS_IP=127.0.0.1``) and its logs at the roscore's temporary ROS_HOME."""
    global _SHARED
    import atexit

    if _SHARED is None or _SHARED.proc is None or _SHARED.proc.poll() is not None:
        _SHARED = Roscore().start()
        atexit.register(_SHARED.stop)
    os.environ.update(ROS_IP="127.0.0.1", ROS_HOME=_SHARED.env["ROS_HOME"])
    return _SHARED


def assert_standin_depth_frame(frame: Any) -> None:
    """What a stand-in's ``--camera`` frame must be, whichever middleware carried it: the simulated
    camera's size, optical frame and intrinsics, and most of the view back-projected onto the table
    top (z = 0 over x in [0.25, 0.95], |y| < 0.6) within 5 mm."""
    import numpy as np

    from .camera import SimCamera, points_world

    assert frame is not None and frame.depth.shape == (120, 160) and frame.frame_id == "camera_depth_optical_frame"
    cam = SimCamera()
    assert np.isclose(frame.fx, cam.fx) and np.isclose(frame.cy, cam.cy)
    pts = points_world(frame, cam.T_world_cam)
    top = pts[(pts[:, 0] > 0.3) & (pts[:, 0] < 0.9) & (np.abs(pts[:, 1]) < 0.55) & (pts[:, 2] < 0.05)]
    assert len(top) > 0.3 * len(pts) and np.abs(top[:, 2]).max() < 0.005


#: the back-ends the robot contract tests (tests/test_robot_*.py) also run through, with their stand-ins
CONTRACT_BACKENDS = ("ros1:baxter", "ros1:youbot", "ros1:ur5e", "ros2:ur5e")


class ContractBackend:
    """A connected back-end with its own stand-in (its own topic names; ROS 1 on the process's shared
    roscore, ROS 2 on ``domain_id``), for the robot contract tests. ``execute(joints)`` runs joint
    waypoints through the driver (the slow approach of ``tooluse run``, then the waypoints timed at
    ``speed``) and returns the joint states received while the waypoints ran (model joints)."""

    def __init__(self, name: str, workdir: Path, domain_id: int = 0, speed: float = 0.5) -> None:
        mw, _, robot = name.partition(":")
        if mw == "ros1":
            from ._ros1_env import available

            why = available()
            if why is not None:
                raise RosUnavailable(why)
            env, params = shared_roscore().env, {}
            params["master_uri"] = env["ROS_MASTER_URI"]
            extra: list[str] = []
        else:
            from . import _ros2

            why = _ros2.available()
            if why is not None:
                raise RosUnavailable(why)
            env, params, extra = _ros2.loopback_env(dict(os.environ)), {"domain_id": domain_id}, ["--domain-id", str(domain_id)]
            os.environ.update({k: v for k, v in env.items() if k == "CYCLONEDDS_URI"})
        arm = "left" if robot == "baxter" else None
        ns = {"joint_states": f"/contract_{robot}/joint_states", "action": f"/contract_{robot}/ctrl/follow_joint_trajectory"}
        self.name, self.speed = name, speed
        self.standin = StandIn(mw, robot, env=env, arm=arm, workdir=workdir, extra=extra, **ns)
        self.params = {**({"arm": arm} if arm else {}), **ns, **params}
        self.robot: Any = None

    def __enter__(self) -> "ContractBackend":
        from .profiles import resolve

        self.standin.start()
        try:
            self.robot = resolve(self.name, **self.params).connect(20)
        except BaseException:
            self.standin.stop()
            raise
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.robot is not None:
            self.robot.disconnect()
        self.standin.stop()

    def execute(self, joints: Any) -> list[Any]:
        import numpy as np

        from .motion import time_trajectory
        from .run import RunOptions, approach_move

        r = self.robot
        q = np.asarray(joints, dtype=float)
        opts = RunOptions(speed=self.speed, start_speed=self.speed, state_timeout_s=1.0)
        r.follow(approach_move(r, r.joint_state(), q[0], opts), state_timeout=1.0)
        rep = r.follow(time_trajectory(q, r.limits, self.speed), state_timeout=1.0)
        time.sleep(0.2)
        return [s[1] for s in rep.samples] + [r.joint_state()]


# ----------------------------------------------------------------------------- a wrist camera on a moving arm


def wrist_link(model: Any) -> str:
    """The link the flange is fixed to (the last moving joint's child): where a wrist camera sits."""
    from tooluse.core.kinematics import parse_urdf

    joints, link = parse_urdf(model.urdf_path), model.flange_link
    while link in joints and joints[link].type == "fixed":
        link = joints[link].parent
    return link


def wrist_camera_args(model: Any, q: Any = None, period: float = 0.1, size: tuple[int, int] = (160, 120),
                      look: Any = None) -> list[str]:
    """Stand-in arguments for a depth camera on ``model``'s wrist link: at joints ``q`` (default
    home) 8 cm above the flange, looking at ``look`` (world, m; default the table under the flange,
    10 cm further out), rendering every ``period`` s."""
    import numpy as np

    q = model.home if q is None else np.asarray(q, float)
    p = model.fk_world(q)[:3, 3]
    eye = p + np.array([0.0, 0.0, 0.08])
    target = np.array([p[0] + 0.1, p[1], 0.0]) if look is None else np.asarray(look, float)
    return ["--camera-link", wrist_link(model), "--camera-period", str(period), "--camera-size", f"{size[0]},{size[1]}",
            "--camera-eye", ",".join(f"{v:.6f}" for v in eye), "--camera-target", ",".join(f"{v:.6f}" for v in target)]


def pose_error(T: Any, T_true: Any) -> tuple[float, float]:
    """``(position error m, rotation error deg)`` of a pose against the true one."""
    import numpy as np

    from tooluse.core import se3

    T, T_true = np.asarray(T, float), np.asarray(T_true, float)
    return float(np.linalg.norm(T[:3, 3] - T_true[:3, 3])), float(np.rad2deg(se3.rotation_angle(T[:3, :3].T @ T_true[:3, :3])))


def record_wrist_swing(standin: StandIn, robot: Any, tree: Any, latest_frame: Any, swing_rad: float = 0.5,
                       speed: float = 0.5, joint: int = 0) -> list[dict[str, Any]]:
    """Swing ``joint`` of a connected back-end ``robot`` out by ``swing_rad`` and back (at ``speed``
    of its limits) while a wrist camera (a stand-in started with :func:`wrist_camera_args`) streams,
    and for every frame that arrives: its stamp, the camera pose ``T_world_cam`` from ``tree`` (a
    listening :class:`~.tf.TransformTree`) at the image's stamp (looked up once the swing is over)
    and the newest one at the frame's arrival (the old lookup), and the stand-in's true pose.
    ``latest_frame()`` gives the newest :class:`~.camera.DepthFrame` or None."""
    import threading

    import numpy as np

    from .motion import concatenate, joint_move

    q0 = robot.joint_state()
    q1 = q0.copy()
    q1[joint] += swing_rad
    lim = robot.limits
    traj = concatenate(joint_move(q0, q1, lim, speed), joint_move(q1, q0, lim, speed))
    base, T_wb = robot.config.tf_base, robot.T_world_base
    seen: list[dict[str, Any]] = []
    done = threading.Event()
    first = latest_frame()
    if first is None:
        raise RuntimeError("no frame from the wrist camera yet")
    # frames stamped before the listener's first /tf sample cannot be looked up (the image subscription
    # may connect first): only those stamped after the chain is known count
    tree.wait_chain(base, first.frame_id, 10.0)
    t_ready = time.time()

    def watch() -> None:
        last = None
        while not done.is_set():
            f = latest_frame()
            if f is not None and f.stamp != last and f.stamp > t_ready:
                last = f.stamp
                try:
                    T_new, t_new = tree.lookup(base, f.frame_id), tree.latest_time(base, f.frame_id)
                except Exception as exc:  # reported, not hidden: the test sees a frame without a pose
                    T_new, t_new = None, repr(exc)
                seen.append({"stamp": f.stamp, "arrived": time.time(), "frame_id": f.frame_id,
                             "T_newest": None if T_new is None else T_wb @ T_new, "newest_time": t_new})
            time.sleep(0.005)

    w = threading.Thread(target=watch, daemon=True)
    w.start()
    try:
        robot.follow(traj, state_timeout=1.0)
        time.sleep(0.3)
    finally:
        done.set()
        w.join(2.0)
    truth = {round(e["stamp"], 6): np.array(e["T_world_cam"]) for e in standin.events() if e["event"] == "frame"}
    for r in seen:
        r["T_true"] = truth.get(round(r["stamp"], 6))
        r["T_at_stamp"] = T_wb @ tree.lookup(base, r["frame_id"], r["stamp"])
    return [r for r in seen if r["T_true"] is not None]

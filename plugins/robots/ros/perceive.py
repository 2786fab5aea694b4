"""Object poses on the real robot from its depth cameras over ROS, through the same ``rgbd`` pipeline
as in simulation.

A camera is a namespace ``NS`` (depth image on ``NS/depth/image_rect``, ``sensor_msgs/Image``
32FC1 or 16UC1; intrinsics on ``NS/depth/camera_info``, ``sensor_msgs/CameraInfo``) and its pose
``T_world_cam`` (the optical frame in the world): given (an extrinsic calibration's file), or read
from tf (:mod:`.tf`): the optical frame the ``CameraInfo`` names (or one given) chained from the
robot's base frame (its ``tf_base``) over ``/tf_static`` and ``/tf``, placed in the world by the
model's ``T_world_base``. :func:`perceive_config` takes one frame from each camera, builds a kinematic model of
the scene (the task's scene, the arm at its measured joints holding the tool at the grasp), and asks
the ``rgbd`` perception plugin (found through the plugin manager, seeing through these cameras:
``RgbdPerception.with_frames``) for the manipulandum's pose: the model's renderings through the
cameras' calibration are the background and the self-filter, the frames the measurement. The
configuration's start is replaced by the perceived pose (among the model's symmetries, the one
nearest the goal's orientation, as :func:`tooluse.core.evaluation.perception.perceive_trial` does; turned
level and set on the table when within 5 degrees of level: the core's ``level_on_table``).
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from tooluse.core.errors import DocumentError, TaskFailed

from .camera import DepthFrame, wait


@dataclass(frozen=True)
class CameraSpec:
    """A depth camera on the robot's network: its topic namespace and its pose in the world
    (``T_world_cam`` None: from tf, the optical frame ``frame`` or, None, the CameraInfo's)."""

    namespace: str
    T_world_cam: np.ndarray | None
    frame: str | None = None

    @property
    def depth_topic(self) -> str:
        return f"{self.namespace.rstrip('/')}/depth/image_rect"

    @property
    def info_topic(self) -> str:
        return f"{self.namespace.rstrip('/')}/depth/camera_info"


CAMERA_FORMS = "/NAMESPACE[=POSE.json|=tf|=tf:OPTICAL_FRAME]"


def parse_camera(item: str) -> CameraSpec:
    """The ``--camera`` option: ``/NS=POSE.json`` (a namespace and the file of ``T_world_cam``), or
    ``/NS``, ``/NS=tf`` (the pose from tf, the CameraInfo's frame), ``/NS=tf:FRAME`` (that frame)."""
    from tooluse.core.documents import Pose, load_document

    ns, sep, path = item.partition("=")
    if not ns.startswith("/") or len(ns.strip("/")) == 0 or (sep and not path):
        raise DocumentError(f"--camera: expected {CAMERA_FORMS} (e.g. /camera=camera_pose.json or /camera), got {item!r}")
    if not sep or path == "tf":
        return CameraSpec(ns, None)
    if path.startswith("tf:"):
        if not path[3:].strip("/"):
            raise DocumentError(f"--camera {item!r}: tf:FRAME needs the optical frame's name")
        return CameraSpec(ns, None, path[3:])
    return CameraSpec(ns, load_document(Path(path), Pose).matrix())


def camera_poses(robot: Any, cameras: list[CameraSpec], frames: list[DepthFrame], tree: Any,
                 timeout: float, at_image_time: bool = True) -> tuple[list[CameraSpec], list[dict[str, Any]]]:
    """``cameras`` with every pose given (those from tf chained from ``robot``'s ``tf_base`` to the
    optical frame in ``tree``, a :class:`~.tf.TransformTree`, at the frame's stamp, waiting up to
    ``timeout`` s for transforms that recent), and a record per camera (where its pose came from, the
    tf chain, the lookup's time, ``T_world_cam``). ``at_image_time`` False chains the newest
    transforms instead (wrong for a camera on a moving link; kept to show it)."""
    from tooluse.core.documents import Pose

    out, rec = [], []
    for cam, f in zip(cameras, frames):
        r: dict[str, Any] = {"namespace": cam.namespace, "pose_from": "file"}
        T = cam.T_world_cam
        if T is None:
            optical = cam.frame or f.frame_id
            if not optical:
                raise PerceptionFailed(f"{cam.namespace}: the CameraInfo names no frame (header.frame_id); "
                                       f"give it: --camera {cam.namespace}=tf:FRAME", robot=robot.name)
            base = robot.config.tf_base
            at = f.stamp if at_image_time else None
            T_base_cam, path = tree.wait_chain(base, optical, timeout, at)
            T = robot.T_world_base @ T_base_cam
            r |= {"pose_from": "tf", "tf_base": base, "frame": optical, "tf_chain": path, "tf_time": at}
        r["T_world_cam"] = Pose.from_matrix(T).model_dump(mode="json")
        out.append(CameraSpec(cam.namespace, T, cam.frame))
        rec.append(r)
    return out, rec


def frames_with_poses(robot: Any, cameras: list[CameraSpec], tree: Any, timeout: float,
                      after: float | None = None) -> tuple[list[DepthFrame], list[CameraSpec], list[dict[str, Any]]]:
    """One frame per camera (:func:`take_frames`) and the cameras with their poses
    (:func:`camera_poses`, tf at the frames' stamps). A frame stamped before the listener's first
    transform of a moving link is too old for the buffer (the image subscription connected first):
    then frames stamped later are taken once more."""
    from .tf import TfExtrapolation

    frames = take_frames(robot, cameras, timeout, after)
    try:
        return (frames, *camera_poses(robot, cameras, frames, tree, timeout))
    except TfExtrapolation as exc:
        if exc.future:
            raise
    frames = take_frames(robot, cameras, timeout, time.time())
    return (frames, *camera_poses(robot, cameras, frames, tree, timeout))


class PerceptionFailed(TaskFailed):
    """No frame arrived, or the pipeline did not find the object: nothing moved."""


def take_frames(robot: Any, cameras: list[CameraSpec], timeout: float, after: float | None = None) -> list[DepthFrame]:
    """One frame (the latest after subscribing; with ``after``, one stamped later than that wall
    time) from each camera, over the robot's middleware."""
    from . import camera as C

    frames, subs = [], []
    try:
        for cam in cameras:
            if robot.middleware == "ros1":
                get = C.subscribe_ros1(cam.depth_topic, cam.info_topic, getattr(robot.transport, "master_uri", None))
            else:
                get = C.subscribe_ros2(cam.depth_topic, cam.info_topic, int(getattr(robot.transport, "domain_id", 0)))
            subs.append(get)
        for cam, get in zip(cameras, subs):
            f = wait(get if after is None else (lambda g=get: (lambda f: f if f is not None and f.stamp > after else None)(g())),
                     timeout)
            if f is None:
                raise PerceptionFailed(f"no depth frame with intrinsics on {cam.depth_topic} and {cam.info_topic} "
                                       f"within {timeout:g} s", robot=robot.name)
            frames.append(f)
    finally:
        for get in subs:
            close = getattr(get, "close", None)
            if close is not None:
                close()
    return frames


def perception_box(robot: Any, margin_m: float = 0.1) -> tuple[np.ndarray, np.ndarray]:
    """The box (world, m) clouds are cropped to: the robot's workspace grown by ``margin_m`` sideways,
    from 2 cm under the table up to ``margin_m`` above the workspace."""
    ws = robot.workspace
    lo, hi = np.asarray(ws.lower, float), np.asarray(ws.upper, float)
    return np.r_[lo[:2] - margin_m, -0.02], np.r_[hi[:2] + margin_m, hi[2] + margin_m]


def frame_pipeline(base: Any, robot: Any, cameras: list[CameraSpec], frames: list[DepthFrame]) -> Any:
    """The perception plugin ``base`` seeing through ``cameras`` (poses given) and their ``frames``,
    cropped to :func:`perception_box`."""
    if not hasattr(base, "with_frames"):
        raise DocumentError(f"perception {getattr(base, 'name', base)!r} cannot see through real cameras (no with_frames)")
    lower, upper = perception_box(robot)
    specs = [{"name": cam.namespace, "T_world_cam": cam.T_world_cam, "intrinsics": (f.fx, f.fy, f.cx, f.cy),
              "width": f.depth.shape[1], "height": f.depth.shape[0], "source": (lambda d=f.depth: d)}
             for cam, f in zip(cameras, frames)]
    return base.with_frames(specs, lower, upper, table_z=0.0)


@contextmanager
def model_world(robot: Any, task: Any, config: Any, grasp: np.ndarray, q: np.ndarray) -> Iterator[tuple[Any, Any, dict]]:
    """``(world, arm, scene names)``: a kinematic model of the scene (the task's scene of ``config``,
    ``robot``'s model at joints ``q`` holding the task's tool at ``grasp``), closed afterwards."""
    from tooluse.core.quiet import quiet_fd
    from tooluse.core.sim import World

    with quiet_fd(1):
        world = World(kinematic=True)
    try:
        scene = task.build_scene(world, config) or {}
        arm = world.add_robot(robot.model)
        lim = robot.limits
        arm.set_joints(np.clip(np.asarray(q, float), lim.lower, lim.upper))
        task.add_tool(world, arm.flange_pose() @ grasp, "tool")
        arm.attach_tool("tool", grasp)
        yield world, arm, scene
    finally:
        world.close()


def perceive_config(robot: Any, task: Any, config: Any, grasp: np.ndarray, cameras: list[CameraSpec],
                    frames: list[DepthFrame], q_now: np.ndarray, perception: str = "rgbd") -> tuple[Any, dict[str, Any]]:
    """``(config with the perceived start, record)`` from one frame per camera; the arm at joints
    ``q_now`` (model convention) holds the tool at ``grasp`` (``T_flange_tool``).

    The record holds the perceived pose, the pipeline's score and camera, and the seconds taken.
    :class:`PerceptionFailed` when the object is not found."""
    from tooluse.core.documents import Pose
    from tooluse.core.evaluation.perception import canonical_pose, level_on_table, manipulandum_body, symmetries
    from tooluse.core.plugins import get_plugin_manager

    t0 = time.perf_counter()
    base = get_plugin_manager().get("perception", perception)
    with model_world(robot, task, config, grasp, q_now) as (world, arm, scene):
        name, mesh = manipulandum_body(task, scene)
        try:
            est = frame_pipeline(base, robot, cameras, frames).estimate_object_pose(world, name, mesh)
        except TaskFailed as exc:
            raise PerceptionFailed(f"perception through {', '.join(c.namespace for c in cameras)}: {exc}",
                                   robot=robot.name) from None
    start = config.manipulandum_start.matrix()
    goal = config.manipulandum_goal.matrix() if config.manipulandum_goal is not None else None
    stationary = goal is None or np.allclose(goal, start, atol=1e-9)
    T_p = canonical_pose(est.T_world_obj, symmetries(mesh), None if stationary else goal[:3, :3])
    T_p, leveled = level_on_table(T_p, mesh, 0.0)  # standing level: on the table, not a sensor's mm in or above it
    update: dict[str, Any] = {"manipulandum_start": Pose.from_matrix(T_p)}
    if goal is not None and stationary:
        update["manipulandum_goal"] = Pose.from_matrix(T_p)
    record = {"perception": perception, "manipulandum": name, "cameras": [c.namespace for c in cameras],
              "perceived_start": Pose.from_matrix(T_p).model_dump(mode="json"),
              "configured_start": config.manipulandum_start.model_dump(mode="json"),
              "score": round(float(est.score), 3), "camera": est.camera, "leveled_deg": round(leveled, 3),
              "frame_stamps": [f.stamp for f in frames], "time_s": round(time.perf_counter() - t0, 3)}
    return config.model_copy(update=update), record


def perceive_for_run(robot: Any, skill_path: Path, config_path: Path | None, grasp: np.ndarray,
                     cameras: list[CameraSpec], timeout: float = 10.0) -> tuple[Any, dict[str, Any], list[CameraSpec]]:
    """What ``tooluse run --camera`` plans with: the configuration from ``config_path`` with its
    start perceived through ``cameras`` (the robot connected), the record, and the cameras with
    their poses (those from tf looked up)."""
    from tooluse.core.documents import Skill, TaskConfig, load_document
    from tooluse.core.plugins import get_plugin_manager

    if config_path is None:
        raise DocumentError("--config is needed to run a skill (its goal; the start is perceived with --camera)")
    sk = load_document(skill_path, Skill)
    cfg = load_document(config_path, TaskConfig)
    task = get_plugin_manager().get("tasks", sk.task)
    q_now = robot.joint_state(1.0)
    tree = None
    if any(c.T_world_cam is None for c in cameras):
        from .tf import listen

        tree = listen(robot)  # before the frames: the static transforms arrive meanwhile
    try:
        frames, cameras, poses = frames_with_poses(robot, cameras, tree, timeout)
    finally:
        if tree is not None:
            tree.close()
    config, record = perceive_config(robot, task, cfg, grasp, cameras, frames, q_now)
    return config, record | {"camera_poses": poses}, cameras

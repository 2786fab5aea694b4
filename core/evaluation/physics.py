"""One trial's physics: a fresh world with the task's scene, the robot holding the tool in a gripper
(held by friction, slipping past the gripper's limits), the joints driven waypoint by waypoint, and
the task's evaluator reading the outcome."""

from __future__ import annotations

import contextlib
import os
import sys
from pathlib import Path
from typing import Any, Callable

import numpy as np
import pybullet as p

from ..documents import TaskConfig
from ..errors import DocumentError
from ..interfaces import DEFAULT_SIM_PARAMS, Task, TrialResult
from ..robot import Robot
from ..sim import ROBOTIQ_2F85, Gripper, World
from . import media
from .guarded import guarded_search, joint_offset, seat_search
from .start import clear_start


def sim_params(task: Task) -> dict[str, Any]:
    """:data:`~tooluse.core.interfaces.DEFAULT_SIM_PARAMS` updated with the task's ``sim_params``."""
    return {**DEFAULT_SIM_PARAMS, **(getattr(task, "sim_params", None) or {})}


def _drive(world: World, arm: Any, joints: list[np.ndarray], labels: list[str], prm: dict[str, Any],
           monitor: Callable[[World, dict], None] | None, log: dict[str, Any],
           on_waypoint: Callable[[int], None] | None = None) -> list[np.ndarray]:
    """Drive ``arm`` through joint waypoints with position motors; the tool pose after each waypoint.

    Like :meth:`tooluse.core.sim.SimRobot.execute` (velocity limits slow fast segments down) but
    the motor targets move every physics step (linear in joint space, with the segment's velocity
    as feed-forward), so the tool moves smoothly; the task's motor settings apply, a gripper's hold
    may slip (:meth:`~tooluse.core.sim.SimRobot.update_grip`) and ``monitor`` is called after every
    physics step; ``on_waypoint(k)`` after waypoint ``k`` is reached.
    """
    c, robot = world.client, arm.robot
    vel = np.where(np.isfinite(robot.velocity_limits) & (robot.velocity_limits > 0), robot.velocity_limits, 1e9)
    per_dt = max(1, int(round(prm["dt"] / prm["time_step"])))
    forces = [float(prm["motor_force"])] * robot.dof
    gains = [float(prm["position_gain"])] * robot.dof
    q_prev = np.asarray(joints[0], dtype=float)
    reached = []
    log["t"] = 0.0
    guard, seat, shift = prm.get("guarded_contact"), prm.get("seat_search"), None

    def step_to(target: Any, qdot: list[float] | None = None) -> None:
        """One physics step holding ``target`` (the guarded and seating searches), or moving through it
        at ``qdot`` (a segment's feed-forward velocity)."""
        more = {} if qdot is None else {"targetVelocities": qdot}
        c.setJointMotorControlArray(arm.body, arm.joint_indices, p.POSITION_CONTROL, targetPositions=list(target),
                                    forces=forces, positionGains=gains, velocityGains=[1.0] * robot.dof, **more)
        c.stepSimulation()
        arm.update_grip()
        log["t"] += prm["time_step"]
        if monitor is not None:
            monitor(world, log)

    def segment(q_from: np.ndarray, q_to: np.ndarray) -> None:  # joint-space line, smooth (see above)
        m = per_dt * max(1, int(np.ceil(np.max(np.abs(q_to - q_from) / (vel * prm["dt"])))))
        qdot = ((q_to - q_from) / (m * prm["time_step"])).tolist()
        for j in range(1, m + 1):
            # a new target every physics step, with the segment's velocity as feed-forward: smooth motion
            step_to((q_from + (q_to - q_from) * j / m).tolist(), qdot)

    for k, (q, label) in enumerate(zip(joints, labels)):
        q = np.asarray(q, dtype=float)
        if seat and shift is None and k > 0 and label == "functional" and labels[k - 1] != "functional":
            # the contact pose is next: stop short of it along the tool's axis and probe for the seat
            R = np.asarray(log["commanded"])[k][:3, :3]
            lift_world = float(seat["lift_m"]) * (R @ (np.asarray(seat["axis"], dtype=float) / np.linalg.norm(seat["axis"])))
            q_above = q - joint_offset(world, arm, q, lift_world)
            segment(q_prev, q_above)
            shift, log["seat"], q_prev = seat_search(world, arm, q_above, R, seat, prm, step_to)
        if guard and shift is None and k > 0 and labels[k - 1] == "functional":
            # the first functional waypoint (the contact pose) is reached: the guarded move from there
            advanced, shift = guarded_search(world, arm, q_prev, guard, prm, step_to)
            log["guarded_advance_mm"] = advanced * 1000.0
            q_prev = q_prev + joint_offset(world, arm, q_prev, shift)
        if shift is not None:
            q = q + joint_offset(world, arm, q, shift)
        log["component"] = label
        segment(q_prev, q)
        reached.append(arm.tool_pose())
        if on_waypoint is not None:
            on_waypoint(k)
        q_prev = q
    log["component"] = "settle"
    for _ in range(int(round(prm["settle_s"] / prm["time_step"]))):
        c.stepSimulation()
        arm.update_grip()
        log["t"] += prm["time_step"]
        if monitor is not None:
            monitor(world, log)
    return reached


#: the per-trial slip figures of the gripper's hold copied into ``TrialResult.details``
SLIP_DETAILS = ("grasp_slip_mm", "grasp_slip_deg", "grasp_slip_path_mm", "grasp_slip_path_deg")


def run_trajectory(task: Task, robot: Robot, config: TaskConfig, T_flange_tool: np.ndarray,
                   joints: list[np.ndarray], labels: list[str], commanded: np.ndarray | None = None,
                   report: Any = None, condition: str = "method", image: str | Path | None = None,
                   gripper: Gripper | None = ROBOTIQ_2F85, strip: bool = False, recorder: Any = None) -> TrialResult:
    """Run joint waypoints (each (dof,)) with component ``labels`` in a fresh physics world built by
    ``task`` for ``config``, the tool held at ``T_flange_tool`` (4, 4) by ``gripper``'s friction
    (:class:`~tooluse.core.sim.Gripper`, default the Robotiq 2F-85; None: welded to the flange),
    and return the task's measurement with the tool's slip in the hand added to its details
    (:data:`SLIP_DETAILS`). ``commanded`` (N, 4, 4) are the tool poses the waypoints stand for
    (default: FK). Writes the last frame to ``image`` (PNG) when given, or with ``strip`` four
    frames side by side with the goal drawn (:mod:`.media`). ``recorder`` (a
    :class:`tooluse.core.recording.Recorder`): the world is sampled after every physics step (at the
    recorder's rate), with the commanded and reached tool paths, the goal and the strip's frames."""
    prm = sim_params(task)
    if not joints:
        raise DocumentError("run_trajectory: no joint waypoints given")
    with _quiet_stdout():  # pybullet prints "argv[0]=" on every connection
        world = World(kinematic=False, time_step=prm["time_step"])
    try:
        world.client.setPhysicsEngineParameter(numSolverIterations=int(prm["solver_iterations"]))
        scene = task.build_scene(world, config) or {}
        if "floor" not in world.bodies:  # what leaves the table lands on the floor, as in a lab
            world.add_floor()
        arm = world.add_robot(robot)
        arm.set_joints(joints[0])
        task.add_tool(world, arm.flange_pose() @ T_flange_tool, "tool")
        arm.attach_tool("tool", T_flange_tool, gripper)
        _no_arm_tool_collisions(world, arm, "tool")
        if commanded is None:
            commanded = np.array([robot.fk_world(q) @ T_flange_tool for q in joints])
        # the tool starts clear of the scene; where the plan's start is not, the arm moves in (start.py)
        executed = getattr(report, "executed", None)
        start = clear_start(world, arm, list(joints), executed is not None and len(executed) > 0 and not executed[0])
        if start.waypoints:
            joints = list(start.waypoints) + list(joints)
            labels = ["preparation"] * len(start.waypoints) + list(labels)
            commanded = np.concatenate([np.array([robot.fk_world(q) @ T_flange_tool for q in start.waypoints]),
                                        np.asarray(commanded)])
        log: dict[str, Any] = {"scene": scene, "components": list(labels), "report": report,
                               "condition": condition, "commanded": np.asarray(commanded), "robot": robot.name}
        cam = prm["camera"] or _camera(config)
        frames: dict[str, np.ndarray] = {}
        moments = media.strip_moments(list(labels)) if image is not None and strip else {}

        def shoot(k: int) -> None:
            if k in moments:
                frames[moments[k]] = world.render(**cam)
                if recorder is not None:
                    recorder.image(f"camera/{moments[k]}", log["t"], frames[moments[k]])

        monitor = getattr(task, "monitor", None)
        if recorder is not None:
            recorder.sample(world, 0.0, labels[0], force=True)
            if recorder.draw_gripper(world, arm.body, arm.flange_index, world.body("tool")):
                recorder.figures["gripper"] = "drawn, not simulated"  # the physics: a friction hold at the flange
                recorder.figures["grip_model"] = f"{gripper.name} friction hold" if gripper else "welded to the flange"
            monitor = _recording_monitor(recorder, monitor)
        reached = _drive(world, arm, joints, list(labels), prm, monitor, log, shoot if moments else None)
        log["tool_poses"] = np.array(reached)
        slip = arm.grip_slip()
        log["grasp_slip"] = slip
        result = task.evaluate(world, config, log)
        result.details.update(start.details())
        if start.waypoints:  # how far the move-in, in physics, left the tool from the plan's first pose
            n = len(start.waypoints)
            result.details["moved_in_miss_mm"] = round(float(np.linalg.norm(
                reached[n][:3, 3] - np.asarray(commanded)[n][:3, 3])) * 1000.0, 3)
        result.details.update({f"grasp_{k}": round(float(slip[k]), 3) for k in
                               ("slip_mm", "slip_deg", "slip_path_mm", "slip_path_deg")})
        if "guarded_advance_mm" in log:  # how far the guarded move went past the planned contact
            result.details["guarded_advance_mm"] = round(float(log["guarded_advance_mm"]), 3)
        if "seat" in log:  # the seating search: found or not, where, and after how many probes
            st = log["seat"]
            result.details.update({"seated": bool(st["seated"]), "seat_offset_mm": round(float(st["offset_mm"]), 3),
                                   "seat_felt_mm": round(float(st["felt_mm"]), 3), "seat_probes": int(st["probes"])})
        if recorder is not None:
            _record_paths(recorder, world, log, task, config)
        if image is not None and strip:
            frames["end"] = world.render(**cam)
            lines = media.goal_polylines(task, config)
            frames = {m: media.draw_goal(f, lines, world.client, cam) for m, f in frames.items()}
            media.write_strip(frames, image, f"{task.name} on {robot.name} ({condition})")
        elif image is not None:
            world.render_png(image, **cam)
        return result
    finally:
        world.close()


def _recording_monitor(recorder: Any, monitor: Callable[[World, dict], None] | None) -> Callable[[World, dict], None]:
    """The task's ``monitor`` followed by a sample of the world for ``recorder``."""
    def both(world: World, log: dict) -> None:
        if monitor is not None:
            monitor(world, log)
        recorder.sample(world, log["t"], log["component"])

    return both


def _record_paths(recorder: Any, world: World, log: dict[str, Any], task: Task, config: TaskConfig) -> None:
    """The last sample, the commanded and reached tool paths and the goal."""
    recorder.sample(world, log["t"], None, force=True)
    recorder.line("tool path commanded", "commanded", np.asarray(log["commanded"])[:, :3, 3])
    recorder.line("tool path reached", "reached", np.asarray(log["tool_poses"])[:, :3, 3])
    recorder.goal(media.goal_shapes(task, config))


@contextlib.contextmanager
def _quiet_stdout() -> Any:
    """Silence C-level writes to file descriptor 1 (pybullet's connection banner)."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # captured streams without a descriptor
        yield
        return
    sys.stdout.flush()
    saved = os.dup(fd)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), fd)
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def _no_arm_tool_collisions(world: World, arm: Any, tool: str) -> None:
    """The held tool does not collide with the arm (the gripper holding it is not modelled)."""
    c, tb = world.client, world.body(tool)
    for link in range(-1, c.getNumJoints(arm.body)):
        c.setCollisionFilterPair(tb, arm.body, -1, link, 0)


def _camera(config: TaskConfig) -> dict[str, Any]:
    c = np.array(config.manipulandum_start.position)
    return {"eye": tuple(c + [0.45, -0.45, 0.45]), "target": tuple(c), "width": 320, "height": 240}


__all__ = ["SLIP_DETAILS", "run_trajectory", "sim_params"]

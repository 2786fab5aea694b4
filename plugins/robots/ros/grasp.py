"""The grasp perceived on the robot: the held tool shown to the depth cameras from several wrist
views, each a real motion planned and checked like any other, and estimated by the same ``rgbd``
pipeline as in simulation (``estimate_tool_in_gripper`` through the robot's camera frames).

The views are the simulated evaluation's (:data:`tooluse.core.evaluation.perception.GRASP_VIEWS`:
the last joint turned by 0 and +-90 degrees, the third-from-last bent by 0.6 rad), taken from the
arm's current joints. Each view is an out-and-back move from there at ``--start-speed``, checked
before anything moves: joint, velocity and acceleration limits, the flange inside the workspace
box, and a collision sweep of the arm and the held tool against the table, the scene and the arm in
a kinematic copy of the scene (nothing may be touched). A view whose move fails a check is left
out (its reason recorded); none left is a :class:`~.run.Refused`. After each move the arm settles,
a frame newer than that is taken from every camera, and the tool is fitted with the arm at its
measured joints. The estimate most other views agree with (``GRASP_AGREE``), then the best
scoring, is the grasp, turned end over end when the task's offered grasps say so
(``unflip_by_grasps``), as the simulated evaluation does.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from tooluse.core import se3
from tooluse.core.errors import TaskFailed

from .motion import Timed, check_motion, concatenate, joint_move
from .perceive import CameraSpec, PerceptionFailed, frame_pipeline, model_world, take_frames
from .run import Refused, RunOptions, _flange_positions, _workspace, sweep_collision

#: s the arm is left to settle after a view's move before a frame counts
SETTLE_S = 0.4


def view_joints(robot: Any, q0: np.ndarray) -> list[np.ndarray]:
    """The views' joints from ``q0`` (the evaluation's offsets; those outside the limits left out)."""
    from tooluse.core.evaluation.perception import GRASP_VIEWS

    out = []
    for view in GRASP_VIEWS:
        q = np.asarray(q0, float).copy()
        for j, d in view.items():
            if -len(q) <= j < len(q):
                q[j] += d
        if np.all(q >= robot.lower) and np.all(q <= robot.upper):
            out.append(q)
    return out


def view_move(robot: Any, q0: np.ndarray, q_view: np.ndarray, options: RunOptions, task: Any, config: Any,
              grasp: np.ndarray) -> tuple[Timed | None, Timed | None, str]:
    """``(out, back, "")`` for a checked out-and-back move to a view, or ``(None, None, reason)``."""
    lim = robot.limits
    out, back = joint_move(q0, q_view, lim, options.start_speed), joint_move(q_view, q0, lim, options.start_speed)
    both = concatenate(out, back)
    bad = check_motion(both, lim, options.start_speed, lambda qs: _flange_positions(robot, qs), _workspace(robot, options))
    if bad:
        return None, None, "; ".join(v.message for v in bad[:2])
    hit = sweep_collision(robot, task, config, grasp, both)
    return (None, None, hit) if hit else (out, back, "")


def perceive_grasp(robot: Any, task: Any, config: Any, grasp: np.ndarray, cameras: list[CameraSpec],
                   options: RunOptions, timeout: float = 10.0, perception: str = "rgbd") -> tuple[np.ndarray, dict[str, Any]]:
    """``(T_flange_tool, record)``: the held tool's grasp seen from the views (the module docstring);
    ``grasp`` is the guess the collision sweeps hold the tool at; ``cameras`` have their poses.
    The arm ends where it started. :class:`Refused` when no view's move passes the checks,
    :class:`PerceptionFailed` when no view found the tool."""
    from tooluse.core.evaluation.perception import GRASP_AGREE, unflip_by_grasps
    from tooluse.core.plugins import get_plugin_manager

    t0 = time.perf_counter()
    base = get_plugin_manager().get("perception", perception)
    tool_mesh = task.tool_mesh() if callable(getattr(task, "tool_mesh", None)) else None
    q0 = robot.joint_state(1.0)
    kw = dict(max_tracking_error=options.max_tracking_error_rad, state_timeout=options.state_timeout_s,
              start_tolerance=options.start_tolerance_rad)
    ests, views, err = [], [], None
    for qv in view_joints(robot, q0):
        out, back, why = view_move(robot, q0, qv, options, task, config, grasp)
        rec: dict[str, Any] = {"joints": np.round(qv, 4).tolist()}
        views.append(rec)
        if out is None:
            rec["skipped"] = why
            continue
        robot.follow(out, **kw)
        time.sleep(SETTLE_S)
        frames = take_frames(robot, cameras, timeout, after=time.time())
        q = robot.joint_state(1.0)
        try:
            with model_world(robot, task, config, grasp, q) as (world, arm, _):
                est = frame_pipeline(base, robot, cameras, frames).estimate_tool_in_gripper(world, arm, "tool", tool_mesh)
            ests.append(est)
            rec |= {"score": round(float(est.score), 3), "T_flange_tool": np.round(est.T_flange_tool, 6).tolist()}
        except TaskFailed as exc:
            err, rec["failed"] = exc, str(exc)
        robot.follow(Timed(back.t, np.vstack([robot.joint_state(1.0), back.q[1:]]), back.qd), **kw)
    if not any("skipped" not in v for v in views):
        raise Refused("no grasp view's move passes the checks: " + "; ".join(v["skipped"] for v in views[:2])
                      + "; nothing moved", robot=robot.name)
    if not ests:
        raise PerceptionFailed(f"the held tool was not found from any view: {err}", robot=robot.name)

    def agrees(a: Any, b: Any) -> bool:
        dp, dr = se3.pose_distance(a.T_flange_tool, b.T_flange_tool)
        return bool(dp <= GRASP_AGREE[0] and np.degrees(dr) <= GRASP_AGREE[1])

    support = {id(e): sum(agrees(e, o) for o in ests if o is not e) for e in ests}
    best = max(ests, key=lambda e: (support[id(e)], e.score))
    T, flipped = unflip_by_grasps(np.asarray(best.T_flange_tool, float), tool_mesh, task.grasps())
    from tooluse.core.documents import Pose

    return T, {"perceived_grasp": Pose.from_matrix(T).model_dump(mode="json"),
               "given_grasp": Pose.from_matrix(grasp).model_dump(mode="json"), "views": views,
               "support": int(support[id(best)]), "score": round(float(best.score), 3), "flipped_by_prior": bool(flipped),
               "time_s": round(time.perf_counter() - t0, 3)}


"""Running a skill on a real arm, safety first: plan from the arm's current joints, time the motion
within scaled limits, check it, preview it in simulation, then move to the start slowly and run.

:func:`plan_run` does everything up to the decision to move (nothing moves); :func:`execute_run`
moves. The checks that refuse a motion (:class:`Refused`) are joint limits, velocity and
acceleration limits at ``speed`` (the move to the start at ``start_speed``), the flange inside the
robot's workspace box (grown by ``workspace_margin``) and, in the preview, collisions of the arm
and the tool with the table, the scene and the arm itself (the manipulandum may be touched by
the tool during the skill only, not on the way to its start).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tooluse.core import se3
from tooluse.core.errors import DocumentError, TaskFailed

from .backend import FollowReport, RosRobot
from .motion import Timed, Violation, check_motion, concatenate, joint_move, time_trajectory

#: default grasp T_flange_tool when none is given: the tool 10 cm along the flange's z axis
DEFAULT_GRASP = se3.transform_from(p=[0.0, 0.0, 0.10])
#: candidates considered at most (evenly thinned), as in evaluation
MAX_CANDIDATES = 72


class Refused(TaskFailed):
    """The motion breaks a safety check; nothing was moved."""


@dataclass
class RunOptions:
    """How fast and how carefully to run (see docs/real-robots.md)."""

    speed: float = 0.1
    start_speed: float = 0.05
    max_flange_speed: float = 0.1
    workspace_margin: float = 0.05
    max_tracking_error_rad: float = float(np.deg2rad(5.0))
    state_timeout_s: float = 0.3
    start_tolerance_rad: float = float(np.deg2rad(2.0))

    def check(self) -> None:
        for name in ("speed", "start_speed"):
            v = getattr(self, name)
            if not 0.0 < v <= 1.0:
                raise DocumentError(f"--{name.replace('_', '-')} must lie in (0, 1] (a fraction of the limits), got {v}")
        for name in ("max_flange_speed", "max_tracking_error_rad", "state_timeout_s"):
            if not getattr(self, name) > 0:
                raise DocumentError(f"{name} must be positive, got {getattr(self, name)}")
        if self.workspace_margin < 0:
            raise DocumentError(f"--workspace-margin must be >= 0, got {self.workspace_margin}")


@dataclass
class Plan:
    """What would run: the move to the start and the skill's motion (model joints), the labels of
    the skill's waypoints, the checks' violations, and the preview's files."""

    robot: RosRobot
    q_now: np.ndarray
    approach: Timed
    motion: Timed
    labels: list[str]
    grasp: np.ndarray
    violations: list[Violation] = field(default_factory=list)
    preview: dict[str, str] = field(default_factory=dict)
    task: Any = None
    config: Any = None

    @property
    def refused(self) -> bool:
        return bool(self.violations)

    def reason(self) -> str:
        kinds = sorted({v.check for v in self.violations})
        return f"refused ({', '.join(kinds)}): " + "; ".join(v.message for v in self.violations[:3]) + \
            (f"; and {len(self.violations) - 3} more" if len(self.violations) > 3 else "") + "; nothing moved"


def _skill_joints(robot: RosRobot, skill_path: Path, config_path: Any, grasp: np.ndarray,
                  q_now: np.ndarray, learner: str) -> tuple[list[np.ndarray], list[str], Any, Any]:
    from tooluse.core.documents import Skill, TaskConfig, load_document
    from tooluse.core.plugins import get_plugin_manager
    from tooluse.core.robot import choose_candidate

    sk = load_document(skill_path, Skill)
    if sk.content_hash is not None and not sk.verify_hash():
        raise DocumentError("content hash does not match the skill's content", file=str(skill_path))
    if config_path is None:
        raise DocumentError("--config is needed to run a skill")
    cfg = config_path if isinstance(config_path, TaskConfig) else load_document(config_path, TaskConfig)
    pm = get_plugin_manager()
    res = pm.get("learners", learner).apply(sk, cfg)
    cands = list(res.candidates)
    if len(cands) > MAX_CANDIDATES:
        cands = [cands[int(k)] for k in np.unique(np.linspace(0, len(cands), MAX_CANDIDATES, endpoint=False).astype(int))]
    choice = choose_candidate(robot.model, [(c.poses, c.components) for c in cands], grasp, q_start=q_now)
    cand = cands[choice.index]
    labels = [lb for lb, e in zip(cand.components, choice.report.executed) if e]
    try:
        task = pm.get("tasks", sk.task)
    except Exception:
        task = None
    return [np.asarray(q) for q in choice.joints], labels, task, cfg


def _trajectory_joints(robot: RosRobot, doc: dict[str, Any], path: Path) -> tuple[list[np.ndarray], list[str]]:
    from tooluse.core.documents import Trajectory

    traj = Trajectory.model_validate(doc)
    if not traj.joints:
        raise DocumentError("the trajectory holds no joints (make it with `tooluse apply --robot`)", file=str(path))
    if traj.joint_names and list(traj.joint_names) != list(robot.joint_names):
        raise DocumentError(f"the trajectory's joints {traj.joint_names} are not {list(robot.joint_names)}", file=str(path))
    q = [np.asarray(x, dtype=float) for x in traj.joints]
    if any(x.shape != (robot.dof,) for x in q):
        raise DocumentError(f"trajectory joints: expected {robot.dof} values per waypoint", file=str(path))
    return q, ["functional"] * len(q)


def plan_run(robot: RosRobot, source: Path, config: Any, grasp: np.ndarray | None, options: RunOptions,
             preview_dir: Path | None, learner: str = "tristar") -> Plan:
    """Plan, time, check and preview a run from the arm's current joints (the robot must be connected).
    Nothing moves. ``source`` is a skill (with ``config``: a task-configuration file or a
    ``TaskConfig``, e.g. one with a perceived start) or a ``tooluse.trajectory/1`` with joints."""
    options.check()
    G = DEFAULT_GRASP if grasp is None else se3.check_transform(grasp, "grasp")
    q_now = robot.joint_state(max(1.0, options.state_timeout_s))
    try:
        doc = json.loads(Path(source).read_text())
    except json.JSONDecodeError as exc:
        raise DocumentError(f"not JSON: {exc}", file=str(source)) from None
    task = cfg = None
    if isinstance(doc, dict) and doc.get("format") == "tooluse.trajectory/1":
        joints, labels = _trajectory_joints(robot, doc, Path(source))
    else:
        joints, labels, task, cfg = _skill_joints(robot, Path(source), config, G, q_now, learner)
    q = np.array(joints)
    lim = robot.limits
    flange = np.array([T[:3, 3] for T in robot.T_world_base @ robot.model.fk(np.clip(q, lim.lower, lim.upper))])
    motion = time_trajectory(q, lim, options.speed, flange, options.max_flange_speed)
    approach = approach_move(robot, q_now, q[0], options)
    plan = Plan(robot, q_now, approach, motion, labels, G, task=task, config=cfg)
    plan.violations = check_motion(approach, lim, options.start_speed) + \
        check_motion(motion, lim, options.speed, lambda qs: _flange_positions(robot, qs), _workspace(robot, options))
    if preview_dir is not None:
        plan.preview = write_preview(plan, preview_dir, options)
        coll = plan.preview.pop("_collision", None)
        if coll:
            plan.violations.append(Violation("collision", "arm", 0.0, coll))
    return plan


#: the move to the start comes down onto the first waypoint from this far above it (m)
APPROACH_LIFT_M = 0.10


def approach_move(robot: RosRobot, q_now: np.ndarray, q_start: np.ndarray, options: RunOptions) -> Timed:
    """The slow move to the start: to ``APPROACH_LIFT_M`` above the first waypoint's flange pose,
    then straight down onto it (two joint-space moves), so the tool does not sweep across the
    scene near the table; a single joint-space move when the lifted pose is out of reach."""
    lim = robot.limits
    T = robot.T_world_base @ robot.model.fk(q_start)
    T_above = T.copy()
    T_above[2, 3] += APPROACH_LIFT_M
    res = robot.model.ik_world(T_above, q_start)
    if not res.success or not robot.model.within_limits(res.q):
        return joint_move(q_now, q_start, lim, options.start_speed)
    return concatenate(joint_move(q_now, res.q, lim, options.start_speed),
                       joint_move(res.q, q_start, lim, options.start_speed))


def _flange_positions(robot: RosRobot, q: np.ndarray) -> np.ndarray:
    lim = robot.limits
    T = robot.T_world_base @ robot.model.fk(np.clip(q, lim.lower, lim.upper))
    return T[:, :3, 3]


def _workspace(robot: RosRobot, options: RunOptions) -> tuple[np.ndarray, np.ndarray] | None:
    ws = robot.workspace
    if ws is None:
        return None
    m = options.workspace_margin
    return np.asarray(ws.lower) - m, np.asarray(ws.upper) + m


# ----------------------------------------------------------------------------- preview


def write_preview(plan: Plan, folder: Path, options: RunOptions) -> dict[str, str]:
    """Simulate the whole motion (kinematic pybullet world, the task's scene when known) from the
    current joints: ``preview.png`` (start, middle and end of the skill), ``joints.png`` (joint paths
    against their limits) and ``preview.json`` (times and joints). A collision is returned under
    ``"_collision"``."""
    from tooluse.core.quiet import quiet_fd
    from tooluse.core.sim import SimError, World

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    robot = plan.robot
    full = concatenate(plan.approach, plan.motion)
    out: dict[str, str] = {}
    with quiet_fd(1):
        world = World(kinematic=True)
    try:
        allowed: set[str] = set()
        if plan.task is not None and plan.config is not None:
            names = plan.task.build_scene(world, plan.config) or {}
            allowed = {getattr(plan.task, "manipulandum_name", "")} | set(names.values())
        else:
            world.add_table()
        arm = world.add_robot(robot.model)
        lim = robot.limits
        arm.set_joints(np.clip(plan.q_now, lim.lower, lim.upper))
        if plan.task is not None:
            plan.task.add_tool(world, arm.flange_pose() @ plan.grasp, "tool")
            arm.attach_tool("tool", plan.grasp)
        frames = []
        k_mid = len(plan.approach.t) - 1 + len(plan.motion.t) // 2
        picks = {len(plan.approach.t) - 1, k_mid, len(full.t) - 1}
        first_collision = None
        cam = _camera(robot, plan)
        for k, q in enumerate(full.q):
            try:
                arm.set_joints(np.clip(q, lim.lower, lim.upper))
            except SimError:
                continue
            if first_collision is None:
                # the skill's tool may touch the manipulandum; on the way to the start nothing may be touched
                hit = _first_hit(arm, allowed if k >= len(plan.approach.t) - 1 else set())
                if hit:
                    first_collision = f"the preview collides at t = {full.t[k]:.2f} s: {hit}"
            if k in picks:
                frames.append(world.render(**cam))
        from PIL import Image

        img = np.concatenate(frames, axis=1) if frames else world.render(**cam)
        Image.fromarray(img).save(folder / "preview.png")
        out["picture"] = str(folder / "preview.png")
        if first_collision:
            out["_collision"] = first_collision
    finally:
        world.close()
    out["joints_plot"] = str(_plot_joints(full, robot, len(plan.approach.t) - 1, folder / "joints.png"))
    (folder / "preview.json").write_text(json.dumps({
        "robot": robot.name, "joint_names": list(robot.joint_names), "start_joints": plan.q_now.tolist(),
        "approach_s": plan.approach.duration, "motion_s": plan.motion.duration,
        "t": full.t.round(4).tolist(), "q": full.q.round(5).tolist(),
        "violations": [v.message for v in plan.violations]}, indent=1))
    out["joints"] = str(folder / "preview.json")
    return out


def _first_hit(arm: Any, allowed: set[str]) -> str | None:
    """``"A with B"`` for the first contact of the arm or its tool with anything but ``allowed``."""
    hits = [c for c in arm.collisions(allowed=allowed)
            if not (c.body_a == "tool" and c.body_b == arm.name)]  # the gripper is not modelled
    if not hits:
        return None
    h = hits[0]
    return f"{h.body_a} {h.link_a}".strip() + " with " + f"{h.body_b} {h.link_b}".strip()


def sweep_collision(robot: RosRobot, task: Any, config: Any, grasp: np.ndarray, traj: Timed) -> str | None:
    """The first contact (nothing may be touched) of the arm and the tool held at ``grasp`` along
    ``traj`` in a kinematic model of the task's scene, as the preview checks it; None when clear."""
    from tooluse.core.sim import SimError

    from .perceive import model_world

    lim = robot.limits
    with model_world(robot, task, config, grasp, traj.q[0]) as (_, arm, _scene):
        for t, q in zip(traj.t, traj.q):
            try:
                arm.set_joints(np.clip(q, lim.lower, lim.upper))
            except SimError:
                continue
            hit = _first_hit(arm, set())
            if hit:
                return f"collides at t = {t:.2f} s: {hit}"
    return None


def _camera(robot: RosRobot, plan: Plan) -> dict[str, Any]:
    if plan.config is not None:
        c = np.array(plan.config.manipulandum_start.position)
    else:
        c = _flange_positions(robot, plan.motion.q).mean(axis=0)
        c[2] = 0.0
    return {"eye": tuple(c + [0.55, -0.65, 0.55]), "target": tuple(c), "width": 320, "height": 240}


def _plot_joints(traj: Timed, robot: RosRobot, split: int, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = robot.dof
    fig, axes = plt.subplots(n, 1, figsize=(7, 1.3 * n + 0.6), sharex=True)
    for j, ax in enumerate(np.atleast_1d(axes)):
        ax.plot(traj.t, traj.q[:, j], lw=1.2)
        for b in (robot.lower[j], robot.upper[j]):
            ax.axhline(b, color="r", ls="--", lw=0.8)
        ax.axvline(traj.t[split], color="0.5", lw=0.8)
        lo, hi = traj.q[:, j].min(), traj.q[:, j].max()
        pad = max(0.1, 0.2 * (hi - lo))
        ax.set_ylim(max(robot.lower[j], lo - pad) - 0.05, min(robot.upper[j], hi + pad) + 0.05)
        ax.set_ylabel(robot.joint_names[j], fontsize=7)
    np.atleast_1d(axes)[-1].set_xlabel("time (s): move to start | skill")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


# ----------------------------------------------------------------------------- execution


@dataclass
class RunReport:
    """The two follows (move to start, skill) and the stop, when there was one."""

    approach: FollowReport | None = None
    motion: FollowReport | None = None
    stop_reason: str | None = None
    stopped_at: float | None = None


def execute_run(plan: Plan, options: RunOptions, report: RunReport | None = None) -> RunReport:
    """Move to the start slowly, then run the skill, watching both (raises on a stop)."""
    if plan.refused:
        raise Refused(plan.reason(), robot=plan.robot.name)
    rep = report or RunReport()

    def on_stop(reason: str, at: float) -> None:
        rep.stop_reason, rep.stopped_at = reason, at

    kw = dict(max_tracking_error=options.max_tracking_error_rad, state_timeout=options.state_timeout_s,
              on_stop=on_stop)
    rep.approach = plan.robot.follow(plan.approach, start_tolerance=options.start_tolerance_rad, **kw)
    rep.motion = plan.robot.follow(plan.motion, start_tolerance=options.start_tolerance_rad, **kw)
    return rep


# ----------------------------------------------------------------------------- recording


def record_run(plan: Plan, report: RunReport, path: Path) -> Path:
    """A recording (``tooluse view``) of a run on the real arm: the joint states it received (the
    move to the start, then the skill), replayed in a kinematic world with the task's scene when
    known; the commanded and reached flange (or tool) paths; the stop and the figures."""
    from tooluse.core.quiet import quiet_fd
    from tooluse.core.recording import Recorder
    from tooluse.core.sim import World

    robot = plan.robot
    lim = robot.limits
    rec = Recorder("run", f"{robot.name}: run of {plan.task.name if plan.task is not None else 'a trajectory'}",
                   rate_hz=30.0, contacts=False)
    with quiet_fd(1):
        world = World(kinematic=True)
    try:
        if plan.task is not None and plan.config is not None:
            plan.task.build_scene(world, plan.config)
        else:
            world.add_table()
        arm = world.add_robot(robot.model)
        arm.set_joints(np.clip(plan.q_now, lim.lower, lim.upper))
        if plan.task is not None:
            plan.task.add_tool(world, arm.flange_pose() @ plan.grasp, "tool")
            arm.attach_tool("tool", plan.grasp)
        rec.sample(world, 0.0, "move to start", force=True)
        reached = []
        t0 = 0.0
        for name, follow, timed in (("move to start", report.approach, plan.approach), ("skill", report.motion, plan.motion)):
            if follow is None:
                continue
            labels = plan.labels if name == "skill" and len(plan.labels) == len(timed.t) else None
            for t, q in follow.samples:
                arm.set_joints(np.clip(np.asarray(q, dtype=float), lim.lower, lim.upper))
                label = name if labels is None else labels[int(np.clip(np.searchsorted(timed.t, t), 0, len(labels) - 1))]
                if rec.sample(world, t0 + float(t), label):
                    reached.append(arm.tool_pose()[:3, 3] if plan.task is not None else arm.flange_pose()[:3, 3])
            t0 = rec.times[-1] if rec.times else t0
        commanded = []
        for q in np.concatenate([plan.approach.q, plan.motion.q]):
            arm.set_joints(np.clip(q, lim.lower, lim.upper))
            commanded.append(arm.tool_pose()[:3, 3] if plan.task is not None else arm.flange_pose()[:3, 3])
        rec.line("commanded path", "commanded", np.array(commanded))
        rec.line("reached path", "reached", np.array(reached))
        if plan.task is not None and plan.config is not None:
            goal = getattr(plan.task, "goal_geometry", None)
            if callable(goal):
                rec.goal(goal(plan.config))
    finally:
        world.close()
    m = report.motion
    rec.figures.update({"robot": robot.name, "stop_reason": report.stop_reason or "",
                        "approach_s": round(plan.approach.duration, 3), "skill_s": round(plan.motion.duration, 3),
                        "max_tracking_error_deg": None if m is None else round(float(np.rad2deg(m.max_tracking_error_rad)), 3),
                        "joint_state_samples": sum(len(f.samples) for f in (report.approach, report.motion) if f is not None)})
    return rec.save(path)

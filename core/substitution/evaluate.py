"""Trials with substitute objects in physics (section 3.3.2): the method against the baseline.

* :class:`SubstituteTask` wraps a task plugin so its scene holds the substitutes: the tool body is
  the substitute tool (a compound of convex parts), the manipulandum body is replaced by the
  substitute under the same name, and the grasps are the substitute's. Task-specific measuring
  (where the striking face is, how wide the bowl is) can be replaced by ``monitor`` /
  ``evaluate`` / ``build_scene`` callables; without them the task's own are used.
* :func:`baseline_skill`: section 3.3.2's baseline, a random contact area and contact pose on the
  substitute (a random surface point and orientation put where the source's contact area was);
  the trajectory is generated the same way as the method's.
* :func:`evaluate_substitute`: ``trials`` trials of one substitute pair in one condition, with the
  configurations, grasps and seeds of :mod:`tooluse.core.evaluation`.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any, Callable

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from .. import se3
from ..documents import Pose, Skill, TaskConfig
from ..errors import TaskFailed
from ..evaluation import RunResult, Trial, run_trajectory, trial_rng
from ..evaluation.trials import save_trial_recording, trial_recorder
from ..interfaces import TrialResult
from ..robot import Robot, choose_candidate
from ..tristar import apply_skill
from .frame import parts_centre_of_mass
from .skill import SubstituteResult, transform_skill


def write_compound_obj(parts: list[trimesh.Trimesh], path: str | Path) -> Path:
    """Convex parts as one OBJ file with an ``o`` group each (pybullet makes a compound of their hulls)."""
    lines, off = [], 1
    for i, m in enumerate(parts):
        lines.append(f"o part{i}")
        lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in np.asarray(m.vertices)]
        lines += [f"f {a + off} {b + off} {c + off}" for a, b, c in np.asarray(m.faces)]
        off += len(m.vertices)
    out = Path(path)
    out.write_text("\n".join(lines) + "\n")
    return out


def parts_inertia(parts: list[trimesh.Trimesh], mass: float) -> tuple[np.ndarray, np.ndarray]:
    """The principal moments (3,) and axes (3x3, columns, det +1) of a body of convex ``parts`` of one
    density and total ``mass`` (kg), about its centre of mass (:func:`~.frame.parts_centre_of_mass`):
    each part's tensor moved there (parallel axes), summed, scaled to the mass."""
    com = parts_centre_of_mass(parts)
    J, vol = np.zeros((3, 3)), 0.0
    for m in parts:
        v = abs(m.volume) if m.is_volume else 0.0
        if v <= 0:
            continue
        d = np.asarray(m.center_mass) - com
        J += np.abs(m.volume) / m.volume * np.asarray(m.moment_inertia) + v * (d @ d * np.eye(3) - np.outer(d, d))
        vol += v
    if vol <= 0:
        raise ValueError("the parts have no volume")
    w, R = np.linalg.eigh(J * mass / vol)
    if np.linalg.det(R) < 0:
        R[:, 2] *= -1
    return np.maximum(w, 1e-12), R


def add_compound(world: Any, name: str, parts: list[trimesh.Trimesh], T_world_body: np.ndarray, mass: float,
                 rgba: tuple[float, ...] = (0.2, 0.6, 0.9, 1.0), friction: float = 0.6,
                 visual: trimesh.Trimesh | None = None, exact_inertia: bool = False) -> int:
    """A body of convex ``parts`` (collision) and ``visual`` (default: the parts) in ``world``,
    its frame the parts' frame; the centre of mass is the parts' (volume-weighted centroids; it was
    the frame's origin before issue 14, which for a tool stored in a random frame is anywhere within
    5 cm, so the same tool in two frames swung differently); ``mass=0`` makes it static.
    ``exact_inertia``: the inertia tensor is the parts' own (uniform density, :func:`parts_inertia`,
    on its principal axes) instead of pybullet's, which takes a mesh's inertia from its bounding box in
    the body frame: a block written in a turned frame then had up to twice the inertia of the same block
    written square (and pushed differently)."""
    import pybullet as p

    c = world.client
    with tempfile.TemporaryDirectory() as tmp:
        col = c.createCollisionShape(p.GEOM_MESH, fileName=str(write_compound_obj(parts, Path(tmp) / "col.obj")))
    vm = visual if visual is not None else trimesh.util.concatenate(parts)
    vis = c.createVisualShape(p.GEOM_MESH, vertices=np.asarray(vm.vertices).tolist(),
                              indices=np.asarray(vm.faces).reshape(-1).tolist(), rgbaColor=list(rgba))
    pos, quat = se3.pq_from_transform(se3.check_transform(T_world_body))
    com = parts_centre_of_mass(parts)
    if name in world.bodies:
        raise ValueError(f"a body named {name!r} already exists")
    if exact_inertia and mass > 0:
        diag, R_p = parts_inertia(parts, mass)
        body = c.createMultiBody(mass, col, vis, pos.tolist(), quat.tolist(), baseInertialFramePosition=com.tolist(),
                                 baseInertialFrameOrientation=se3.pq_from_transform(se3.transform_from(R_p))[1].tolist())
        c.changeDynamics(body, -1, lateralFriction=friction, localInertiaDiagonal=diag.tolist())
    else:
        body = c.createMultiBody(mass, col, vis, pos.tolist(), quat.tolist(), baseInertialFramePosition=com.tolist())
        c.changeDynamics(body, -1, lateralFriction=friction)
    # pybullet keeps the base at the centre of mass: the world remembers the offset (as add_mesh does)
    # so world.pose(name) stays T_world_body and the gripper holds the body frame where asked
    info = c.getDynamicsInfo(body, -1)
    world._T_com_frame[body] = se3.inv(se3.transform_from_pq(info[3], info[4]))
    world._set_frame(body, se3.check_transform(T_world_body))
    world.bodies[name] = body
    return body


class ConventionPoses:
    """``world`` with one body's pose given for another frame of it: ``pose(name) @ inv(T_frame_body)``
    for ``name`` (a substitute manipulandum's convention frame, the truth), every other call the
    world's own."""

    def __init__(self, world: Any, name: str, T_frame_body: np.ndarray) -> None:
        self._world, self._name, self._inv = world, name, se3.inv(T_frame_body)

    def pose(self, name: str) -> np.ndarray:
        T = self._world.pose(name)
        return T @ self._inv if name == self._name else T

    def __getattr__(self, attr: str) -> Any:
        return getattr(self._world, attr)


class SubstituteTask:
    """A task plugin whose scene holds substitute objects (see the module docstring).

    ``tool_parts`` / ``man_parts`` are convex pieces in the substitute's frame (``None`` keeps the
    source object); ``man_body`` names the manipulandum's body in the task's scene (default: the
    scene dict's first value naming a body); ``man_mass`` its mass (``None``: the replaced
    body's). The optional callables take the wrapped task's arguments plus this object last.
    ``T_conv_man``: the substitute manipulandum's own frame (that of ``man_parts``) in the task's
    convention frame, the frame the configurations give its start and goal of (default: the identity).
    It is the truth, for physics and the evaluators only: the scene puts the body at
    ``start @ T_conv_man``; the method never reads it (it plans in the frame it estimates, see
    :func:`evaluate_substitute`).
    """

    def __init__(self, task: Any, tool_parts: list[trimesh.Trimesh] | None = None, grasps: list[np.ndarray] | None = None,
                 man_parts: list[trimesh.Trimesh] | None = None, man_body: str | None = None, man_mass: float | None = None,
                 tool_mass: float = 0.2, build_scene: Callable | None = None, monitor: Callable | None = None,
                 evaluate: Callable | None = None, add_tool: Callable | None = None, info: dict | None = None,
                 label: str = "", T_conv_man: np.ndarray | None = None) -> None:
        self.task, self.tool_parts, self.man_parts = task, tool_parts, man_parts
        self.T_conv_man = np.eye(4) if T_conv_man is None else se3.check_transform(np.asarray(T_conv_man, dtype=float))
        self._grasps, self.man_body, self.man_mass, self.tool_mass = grasps, man_body, man_mass, tool_mass
        self._build, self._monitor, self._evaluate, self._add_tool = build_scene, monitor, evaluate, add_tool
        self.info = info or {}
        for attr in ("name", "metric", "unit", "higher_is_better", "tool", "manipulandum"):
            setattr(self, attr, getattr(task, attr))
        self.sim_params = getattr(task, "sim_params", None)
        self.success_label = getattr(task, "success_label", "success")
        self.label = label or task.name
        if monitor is not None or getattr(task, "monitor", None) is not None:
            self.monitor = self._run_monitor

    def demonstrate(self, n: int = 20, seed: int = 0) -> Any:
        """The source task's demonstrations (skills are learned with the source objects)."""
        return self.task.demonstrate(n, seed)

    def training_grasp(self) -> np.ndarray:
        """The first of the substitute's grasps."""
        return self.grasps()[0]

    def grasps(self) -> list[np.ndarray]:
        """The substitute tool's grasps (the task's when the tool is the source's)."""
        return [g.copy() for g in self._grasps] if self._grasps else self.task.grasps()

    def sample_config(self, rng: np.random.Generator, workspace: Any | None = None) -> TaskConfig:
        """The task's configurations (the substitute manipulandum is put at the start pose)."""
        return self.task.sample_config(rng, workspace)

    def build_scene(self, world: Any, config: TaskConfig) -> dict:
        """The task's scene with the manipulandum replaced (or the given ``build_scene``)."""
        if self._build is not None:
            return self._build(world, config, self) or {}
        scene = self.task.build_scene(world, config) or {}
        if self.man_parts is not None:
            name = self.man_body or self._own_body(scene, world) or next(
                (v for v in scene.values() if isinstance(v, str) and v in world.bodies), None)
            if name is None:
                raise TaskFailed(f"{self.task.name}: cannot tell which body is the manipulandum")
            c = world.client
            mass = c.getDynamicsInfo(world.body(name), -1)[0] if self.man_mass is None else self.man_mass
            world.remove(name)
            self._man_name = name
            add_compound(world, name, self.man_parts, self.body_pose(config), mass, (0.3, 0.7, 0.4, 1.0), 0.8,
                         exact_inertia=True)
        return scene

    def _own_body(self, scene: dict, world: Any) -> str | None:
        """The manipulandum's body as the wrapped task names it (its ``manipulandum_body(scene)``, e.g.
        the stir's bowl, which its scene dict does not name), when it has one and the world holds it."""
        own = getattr(self.task, "manipulandum_body", None)
        name = str(own(scene)[0]) if callable(own) else None
        return name if name in world.bodies else None

    def body_pose(self, config: TaskConfig) -> np.ndarray:
        """``T_world_man`` of the substitute manipulandum's body (its own frame) at ``config``'s start:
        ``start @ T_conv_man`` (physics; what a ground-truth perception of the body reports)."""
        return config.manipulandum_start.matrix() @ self.T_conv_man

    def add_tool(self, world: Any, T_world_tool: np.ndarray, name: str = "tool") -> None:
        """The substitute tool (or the task's) at ``T_world_tool``; a task plugin's ``tool_dynamics(world,
        name)``, where it has one, is applied to the substitute's body as to its own tool."""
        if self.tool_parts is None:
            self.task.add_tool(world, T_world_tool, name)
        else:
            add_compound(world, name, self.tool_parts, T_world_tool, self.tool_mass, (0.9, 0.45, 0.1, 1.0), 0.5)
            own = getattr(self.task, "tool_dynamics", None)  # what the task needs of any tool body (the screw's margin)
            if callable(own):
                own(world, name)
        if self._add_tool is not None:
            self._add_tool(world, name, self)

    def manipulandum_body(self, scene: dict) -> tuple[str, Any]:
        """The manipulandum's body and its model (the substitute's surface, its frame), for perception."""
        if self.man_parts is None:
            own = getattr(self.task, "manipulandum_body", None)
            if callable(own):
                return own(scene)
            return self.man_body or self.task.manipulandum.name, None
        name = self.man_body or next((v for v in scene.values() if isinstance(v, str)), self.task.manipulandum.name)
        return name, trimesh.util.concatenate(self.man_parts)

    def tool_mesh(self) -> Any:
        """The tool's model (the substitute's convex parts as one surface, its frame), for perception."""
        if self.tool_parts is None:
            own = getattr(self.task, "tool_mesh", None)
            return own() if callable(own) else None
        return trimesh.util.concatenate(self.tool_parts)

    def judged(self, world: Any) -> Any:
        """``world`` as the task's own monitor and evaluator see it: the substitute manipulandum's pose
        given for its convention frame (``pose(name) @ inv(T_conv_man)``, the truth), so they judge it
        in the frame the configuration is given for; ``world`` itself when the body's frame is that one."""
        name = getattr(self, "_man_name", None)
        if name is None or np.allclose(self.T_conv_man, np.eye(4)):
            return world
        return ConventionPoses(world, name, self.T_conv_man)

    def _run_monitor(self, world: Any, log: dict) -> None:
        if self._monitor is not None:
            self._monitor(world, log, self)
        else:
            self.task.monitor(self.judged(world), log)

    def evaluate(self, world: Any, config: TaskConfig, log: dict) -> TrialResult:
        """The given ``evaluate`` or the task's (judging through :meth:`judged`)."""
        if self._evaluate is not None:
            return self._evaluate(world, config, log, self)
        return self.task.evaluate(self.judged(world), config, log)


def random_alignment(points: np.ndarray, c_src: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """``T_src_sub`` of the baseline: a random point of ``points`` (the substitute's surface, its
    frame) put on ``c_src`` at a random orientation."""
    R = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
    q = points[int(rng.integers(len(points)))]
    return se3.transform_from(R, c_src - R @ q)


def baseline_skill(sub: SubstituteResult, rng: np.random.Generator) -> Skill:
    """Section 3.3.2's baseline: the source skill with a random contact area and contact pose on the
    substitute tool, and on the substitute manipulandum when it was aligned (an unaligned one keeps
    the method's transform), trajectories generated the same way as the method's."""
    cl = sub.clouds
    c_tool = cl["src_tool"].points[sub.src_tool_contact].mean(axis=0)
    A = random_alignment(cl["sub_tool"].points, c_tool, rng)
    M = sub.T_srcman_subman
    if sub.manipulandum is not None:
        c_man = cl["src_man"].points[sub.src_man_contact].mean(axis=0) * sub.functional_scale
        M = random_alignment(cl["sub_man"].points, c_man, rng)
    return transform_skill(sub.source, A, M, sub.functional_scale, c_tool)


def plan_config(cfg: TaskConfig, T_world_body: np.ndarray, T_conv_man_est: np.ndarray | None,
                symmetries: list[np.ndarray] | None = None) -> TaskConfig:
    """The configuration the method plans with, from the manipulandum's body as seen (``T_world_body``,
    its own frame) and the frame the method estimates for it, ``T_conv_man_est`` (its mesh frame in the
    task's convention frame).

    * start: ``T_world_body @ inv(T_conv_man_est)``; a task that does not move the object gets it as
      its goal too;
    * goal of a task that moves the object: the task's goal position (given for the convention frame),
      turned as the task asks (the goal's rotation relative to the start's, applied to the start as
      estimated). A substitute's turn about the vertical is often not told by its shape against the
      source's (a block against a cube): the goal's absolute orientation would then ask for a turn
      nobody wanted.

    ``symmetries`` (the body's, ``T_obj_obj`` in its own frame, e.g.
    :func:`~tooluse.core.evaluation.perception.symmetries`; given when the pose was perceived): a sensor
    cannot tell a symmetric body from its equivalents ``T_world_body @ S`` (a block upside down), and
    which one it reports is the fit's. The start is taken among them as
    :func:`~tooluse.core.evaluation.perception.canonical_pose` takes it for a body in its convention
    frame, but in the frame the method plans in: the equivalent whose estimated convention frame is the
    most upright (ties keep the pose as seen). Without this, a random-frame block seen upside down is
    planned for with its convention frame upside down.

    ``T_conv_man_est=None`` (before issue 14: the body's frame is the convention's): the start as seen,
    the task's goal unchanged (the start's for a task that does not move the object)."""
    start = cfg.manipulandum_start.matrix()
    goal = cfg.manipulandum_goal.matrix() if cfg.manipulandum_goal is not None else None
    stationary = goal is None or np.allclose(goal, start, atol=1e-9)
    T = np.asarray(T_world_body, dtype=float)
    if T_conv_man_est is not None:
        T_est = np.asarray(T_conv_man_est, dtype=float)
        T = T @ se3.inv(T_est)
        if symmetries is not None and len(symmetries) > 1:
            from ..evaluation.perception import canonical_pose

            T = canonical_pose(T, [T_est @ S @ se3.inv(T_est) for S in symmetries])
    update: dict[str, Any] = {"manipulandum_start": Pose.from_matrix(T)}
    if goal is not None and stationary:
        update["manipulandum_goal"] = Pose.from_matrix(T)
    elif goal is not None and T_conv_man_est is not None:
        update["manipulandum_goal"] = Pose.from_matrix(se3.transform_from(goal[:3, :3] @ start[:3, :3].T @ T[:3, :3], goal[:3, 3]))
    return cfg.model_copy(update=update)


def evaluate_substitute(task: SubstituteTask, robot: Robot, skill: Skill | None, trials: int = 10, seed: int = 0,
                        condition: str = "method", baseline: Callable[[np.random.Generator], Skill] | None = None,
                        image_dir: str | Path | None = None, record: Callable[[int], str | Path] | None = None,
                        record_rate_hz: float | None = 30.0, perception: Any = None,
                        T_conv_man_est: np.ndarray | None = None) -> RunResult:
    """``trials`` trials of a substitute pair: ``method`` applies ``skill`` (the substitute skill);
    ``baseline`` draws a skill per trial from ``baseline(rng)``. Configurations and grasps are
    those of :func:`tooluse.core.evaluation.evaluate_task` for the same seed. ``record``: trial
    index -> file, each trial's physics recorded there (the substitute's own body) as
    :func:`~tooluse.core.evaluation.evaluate_task` records its trials. ``perception`` (a perception
    back-end, e.g. the ``rgbd`` plugin of ``--realism paper``): both conditions plan with the
    substitute manipulandum's pose and the substitute tool's grasp it perceives (their own meshes as
    models; the baseline's trajectories are generated as the method's), physics runs the true ones;
    a trial it cannot perceive fails with the reason ("not perceived: ...").

    The manipulandum is planned for as seen (perceived, or its body's true pose without ``perception``:
    ideal perception) in the frame the method estimated for it, ``T_conv_man_est`` (its mesh frame in
    the task's convention frame, e.g. :func:`~.frame.estimate_frame`; the skill must have been made
    with the substitute's mesh in that frame): :func:`plan_config`. ``None`` takes the body's own frame
    for the convention's, right only when ``task.T_conv_man`` is the identity."""
    from ..evaluation.perception import PERCEPTION_DETAILS
    from ..evaluation.trials import NOT_PERCEIVED, _perceived

    t_run = time.perf_counter()
    grasps = task.grasps()
    syms = None
    if perception is not None and T_conv_man_est is not None:
        from ..evaluation.perception import symmetries

        syms = symmetries(task.manipulandum_body({})[1]) if task.man_parts is not None else None
    out = RunResult(task.name, robot.name, condition, task.metric, task.unit, task.higher_is_better, seed, [])
    img = Path(image_dir) if image_dir is not None else None
    if img is not None:
        img.mkdir(parents=True, exist_ok=True)
    for i in range(trials):
        t0 = time.perf_counter()
        rng = trial_rng(seed, task.name, i)
        cfg = task.sample_config(rng, robot.workspace)
        g = i % len(grasps)
        trial = Trial(i, g, TrialResult(float("nan"), False, False), 0.0,
                      config=cfg.model_dump(mode="json", exclude_none=True, exclude={"format"}))
        image = str(img / f"trial_{i:02d}.png") if img is not None else None
        rec = trial_recorder(record, f"{task.name} on {robot.name} with a substitute ({condition}), seed {seed}, trial {i}",
                             record_rate_hz)
        try:
            T_body, plan_grasp = task.body_pose(cfg), grasps[g]
            if perception is not None:  # as evaluate_task's trials: reseeded per trial, a failure recorded
                got, _ = _perceived({}, i, task, robot, cfg, grasps[g], perception, seed)
                if isinstance(got, dict):
                    trial.perception = got
                    raise TaskFailed(f"{NOT_PERCEIVED}{got['error']}")
                seen, plan_grasp, trial.perception = got
                T_body = seen.manipulandum_start.matrix()
            plan_cfg = plan_config(cfg, T_body, T_conv_man_est, syms if trial.perception is not None else None)
            sk = skill if condition == "method" else baseline(np.random.default_rng([seed, i, 7]))
            res = apply_skill(sk, plan_cfg)
            choice = choose_candidate(robot, [(c.poses, c.components) for c in res.candidates], plan_grasp)
            cand = res.candidates[choice.index]
            mask = choice.report.executed
            labels = [lb for lb, e in zip(cand.components, mask) if e]
            trial.candidate = choice.index
            trial.result = run_trajectory(task, robot, cfg, grasps[g], choice.joints, labels, cand.poses[mask],
                                          choice.report, condition, image, recorder=rec)
            if trial.perception is not None:
                trial.result.details.update({k: trial.perception[k] for k in PERCEPTION_DETAILS})
            trial.image = Path(image).name if image else None
        except TaskFailed as exc:
            trial.reason = str(exc)
        if rec is not None:
            trial.recording = str(save_trial_recording(rec, record(i), task, trial, condition))
        trial.time_s = time.perf_counter() - t0
        out.trials.append(trial)
    out.time_s = time.perf_counter() - t_run
    return out


__all__ = ["ConventionPoses", "SubstituteTask", "add_compound", "baseline_skill", "parts_inertia", "evaluate_substitute", "plan_config", "random_alignment",
           "write_compound_obj"]

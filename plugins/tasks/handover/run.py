"""A handover in simulation: grasp the tool on the table, present it, and let the receiver use it.

:func:`plan_handover` computes both conditions (ours and the typical baseline) for one tool, task,
manipulandum pose and robot; :func:`simulate` runs one of them in a kinematic pybullet world (the
robot moves through joint waypoints from home to above the tool, the grasp, back up and to the
presentation, the tool fixed to the flange from the grasp on), measures the presented tool pose
in the world and renders the receiver's view; then the simulated person takes the tool and does
the next task in physics (:mod:`.next_task`), which gives the figures that count: the wrist's
motion from taking to the task's contact pose, RULA, and the task's own verdict. The old
``adjustment`` (presented orientation against the usage orientations ours aims at) is kept as
``aim_rotation_deg``: it measures the method against its own objective, so it is not evidence.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from tooluse.core import se3
from tooluse.core.documents import TaskConfig
from tooluse.core.errors import TaskFailed
from tooluse.core.plugins import get_plugin_manager
from tooluse.core.robot import Robot
from tooluse.core.sim import World

from .alignment import ToolAlignment, align_tool
from .cases import CONFIG_SEED, DEFAULT_SETUP, SETUPS, Setup, case_config, receiver_config, receiver_task_xy, xylophone_config
from .configure import (FINGER_LENGTH_M, FINGER_THICK_M, FINGER_WIDTH_M, PALM_M, Grasp, Presentation, baseline_grasp,
                        baseline_orientation, grasp_configuration, present, primary_axis, table_pose, usage_poses)
from .next_task import ReceiverResult, flipped, receive
from .receiver import Adjustment, Receiver, adjustment, task_handle
from .source import SourceSkill, source_skill
from .tools import HandoverTool, load_tool, xylophone_mesh

__all__ = ["HandoverPlan", "Condition", "plan_handover", "simulate", "run_handover", "make_robot"]


@dataclass
class Condition:
    """One way of handing over (``ours`` or ``baseline``): grasp, presentation, and after simulating,
    the presented tool pose, the adjustment, the picture and collisions at the presentation."""

    name: str
    grasp: Grasp
    presentation: Presentation
    T_world_tool_presented: np.ndarray | None = None
    adjustment: Adjustment | None = None
    picture: Path | None = None
    collisions: list[str] = field(default_factory=list)
    receiver: ReceiverResult | None = None


@dataclass
class HandoverPlan:
    """Everything about one handover: inputs, alignment, usage poses and the two conditions."""

    tool: HandoverTool
    source: SourceSkill
    alignment: ToolAlignment
    robot: Robot
    setup: Setup
    config: TaskConfig
    T_world_tool_table: np.ndarray
    usage: np.ndarray
    ours: Condition
    baseline: Condition
    T_world_xylophone: np.ndarray | None = None

    @property
    def receiver(self) -> Receiver:
        """The person of this robot's setup."""
        return Receiver(self.setup.eye, self.setup.handover)


def make_robot(name: str) -> Robot:
    """A robot from its plugin (``ur5e``, ``baxter`` (left arm), ``youbot``, ...)."""
    return get_plugin_manager().get("robots", name).create()


#: the flange comes down onto the grasp from this far above it (m)
ABOVE_M = 0.05

_ALIGNMENTS: dict[tuple, ToolAlignment] = {}

#: the cut's alignment: ``"thinnest"``, of Star 2's kept hypotheses the one with the sharpest edge along
#: the contact line (:func:`.cut_edge.cut_alignment`), or ``"star2"``, Star 2's own choice (the best box
#: score; the handover's before stop 21, kept for ``bench_handover.py --cut-edge star2``)
CUT_EDGE = "thinnest"
#: the stir's alignment: ``"star2"``, Star 2's own choice (the best box score), or of Star 2's kept
#: hypotheses the one whose working end faces most (``"face-on"``) or least (``"edge-on"``) as the source
#: spatula's blade does (:func:`.stir_face.stir_alignment`; ``bench_handover.py --stir-face``)
STIR_FACE = "star2"


def tool_alignment(src: SourceSkill, tool: HandoverTool, method: str = "star2") -> ToolAlignment:
    """The alignment of ``tool`` to the source tool of ``src`` (computed once per process); with
    ``method="star2"``, a cut's as :data:`CUT_EDGE` says and a stir's as :data:`STIR_FACE` says."""
    v = np.asarray(tool.mesh.vertices)
    choice = CUT_EDGE if method == "star2" and src.skill.task == "cut" and hasattr(src.task, "edge") else ""
    if method == "star2" and src.skill.task == "stir" and STIR_FACE != "star2":
        choice = STIR_FACE
    key = (src.skill.task, tool.name, method, choice, len(v), round(float(v.sum()), 9))
    if key not in _ALIGNMENTS:
        if choice == "thinnest":
            from .cut_edge import cut_alignment

            _ALIGNMENTS[key] = cut_alignment(src, tool.mesh)
        elif choice in ("face-on", "edge-on"):
            from .stir_face import stir_alignment

            _ALIGNMENTS[key] = stir_alignment(src, tool.mesh, choice)
        else:
            _ALIGNMENTS[key] = align_tool(src.skill, src.tool_mesh, src.contact_points, src.man_mesh, tool.mesh, method)
    return _ALIGNMENTS[key]


def plan_handover(task: str, tool: HandoverTool | str, robot: Robot | str, T_world_man: np.ndarray | None = None,
                  xylophone: str | None = None, method: str = "star2", seed: int = CONFIG_SEED) -> HandoverPlan:
    """Grasps and presentations of both conditions (no simulation yet). The next task's manipulandum
    stands in front of the receiver (:func:`.cases.receiver_config`, configuration ``seed``) unless
    ``T_world_man`` (4, 4) puts it elsewhere; ``xylophone`` (``flat``/``upright``) replaces it by the
    xylophone's bar, in front of the receiver too; ``method`` is the alignment (``star2`` or the
    ``stand-in``)."""
    tool = load_tool(tool) if isinstance(tool, str) else tool
    robot = make_robot(robot) if isinstance(robot, str) else robot
    setup = SETUPS.get(robot.name, DEFAULT_SETUP)
    src = source_skill(task)
    al = tool_alignment(src, tool, method)
    T_xylo = None
    if xylophone is not None:
        config, T_xylo = xylophone_config(src, xylophone, receiver_task_xy(setup), seed)
    elif T_world_man is None:
        config = receiver_config(src, setup, seed)
    else:
        config = case_config(src, T_world_man, seed)
    usage = usage_poses(src, al, config)
    T_table = table_pose(tool.mesh, setup.tool_xy, setup.tool_yaw)
    c_tool = primary_axis(tool.mesh)[0][:3, 3]
    p = np.asarray(setup.handover, dtype=float)
    T_tool_box = primary_axis(tool.mesh)[0]
    handle = (T_tool_box @ np.array([task_handle(tool.mesh, al.contact_points)[0], 0.0, 0.0, 1.0]))[:3]
    eye = np.asarray(setup.eye, dtype=float)
    with _Checker(robot, tool, T_xylo) as check:
        g = grasp_configuration(tool.mesh, T_table, al.contact_points)
        ours = Condition("ours", g, present(robot, g, usage[:, :3, :3], p, c_tool, handle, eye, check))
        gb = baseline_grasp(tool.mesh, T_table, tool.handle_sign)
        R_base = baseline_orientation(tool.mesh, tool.handle_sign, Receiver(setup.eye, setup.handover).toward)
        base = Condition("baseline", gb, present(robot, gb, R_base[None], p, c_tool, handle, eye, check))
    return HandoverPlan(tool, src, al, robot, setup, config, T_table, usage, ours, base, T_xylo)


class _Checker:
    """``collides(q, T_flange_tool)``: the robot at ``q`` holding the tool, in a kinematic world with the
    table (and the xylophone), touches something (self, table, tool against the arm; 5 mm margin)."""

    def __init__(self, robot: Robot, tool: HandoverTool, T_xylo: np.ndarray | None) -> None:
        self.world = World(kinematic=True)
        self.world.add_table()
        self.world.add_mesh("tool", tool.mesh, se3.transform_from(p=[0.0, 0.0, -1.0]))
        if T_xylo is not None:
            self.world.add_mesh("xylophone", xylophone_mesh(), T_xylo, mass=0.0)
        self.arm = self.world.add_robot(robot)

    def __call__(self, q: np.ndarray, T_flange_tool: np.ndarray) -> bool:
        self.arm.set_joints(q)
        self.arm.attach_tool("tool", T_flange_tool)
        return bool(self.arm.collisions(margin=0.005))

    def __enter__(self) -> "_Checker":
        return self

    def __exit__(self, *exc: object) -> None:
        self.world.close()


def _reach(robot: Robot, T_world_flange: np.ndarray, seed: np.ndarray, what: str) -> np.ndarray:
    res = robot.ik_world(T_world_flange, seed)
    if not res.success:
        raise TaskFailed(f"{robot.name} cannot reach the {what} (IK residual {res.position_error_m * 1000:.1f} mm, "
                         f"{np.degrees(res.rotation_error_rad):.1f} deg)", robot=robot.name)
    return res.q


def _path(a: np.ndarray, b: np.ndarray, n: int = 10) -> list[np.ndarray]:
    return [a + (b - a) * k / n for k in range(1, n + 1)]


def _add_gripper(world: World, T_world_flange: np.ndarray, opening_m: float) -> None:
    """The gripper's palm and fingers as static boxes (for pictures only; not in collision checks)."""
    grey = (0.25, 0.25, 0.28, 1.0)
    world.add_box("gripper_palm", tuple(x / 2 for x in PALM_M), T_world_flange @ se3.transform_from(p=[0, 0, PALM_M[2] / 2]),
                  mass=0.0, rgba=grey)
    length = FINGER_LENGTH_M - PALM_M[2]
    for side, name in ((1.0, "a"), (-1.0, "b")):
        y = side * (opening_m / 2 + FINGER_THICK_M / 2)
        T = T_world_flange @ se3.transform_from(p=[0.0, y, PALM_M[2] + length / 2])
        world.add_box(f"gripper_{name}", (FINGER_WIDTH_M / 2, FINGER_THICK_M / 2, length / 2), T, mass=0.0, rgba=grey)


def simulate(plan: HandoverPlan, cond: Condition, out_dir: Path | None = None, size: tuple[int, int] = (480, 360),
             use: bool = False, recorder: Any = None) -> Condition:
    """Run one condition in a kinematic world (see the module docstring); fills in the presented pose,
    the adjustment, collisions at the presentation and, with ``out_dir``, the receiver's-view PNG;
    with ``use`` the receiver then takes the tool and does the task (``cond.receiver``). ``recorder``
    (a ``tooluse.core.recording.Recorder``) records the robot grasping and presenting the tool (every
    step of ``SimRobot.execute``, 0.05 s each), the receiver's eye and handover point, then the
    receiver doing the task in physics."""
    robot, g = plan.robot, cond.grasp
    G = cond.presentation.T_flange_tool  # the table grasp, perhaps with the fingers the other way round
    T_world_flange_grasp = plan.T_world_tool_table @ se3.inv(G)
    with World(kinematic=True) as world:
        world.add_table()
        world.add_mesh("tool", plan.tool.mesh, plan.T_world_tool_table, rgba=plan.tool.rgba)
        if plan.T_world_xylophone is not None:
            world.add_mesh("xylophone", xylophone_mesh(), plan.T_world_xylophone, mass=0.0, rgba=(0.55, 0.35, 0.6, 1.0))
        arm = world.add_robot(robot)
        above = se3.transform_from(p=[0.0, 0.0, ABOVE_M]) @ T_world_flange_grasp
        q_above = _reach(robot, above, robot.home, "pose above the tool")
        q_grasp = _reach(robot, T_world_flange_grasp, q_above, "grasp")
        clock = _Clock(recorder, world)
        clock.label = "grasp"
        arm.execute(_path(robot.home, q_above) + _path(q_above, q_grasp, 5), check_collisions=False, on_step=clock)
        arm.attach_tool("tool", G)
        clock.label = "present"
        arm.execute(_path(q_grasp, q_above, 5) + _path(q_above, cond.presentation.q, 20), check_collisions=False,
                    on_step=clock)
        if recorder is not None:
            _record_receiver(recorder, plan, world, clock)
        cond.T_world_tool_presented = world.pose("tool")
        allowed = {"xylophone"} if plan.T_world_xylophone is not None else set()
        cond.collisions = sorted({f"{c.body_a}/{c.link_a}-{c.body_b}" for c in arm.collisions(allowed=allowed)})
        if out_dir is not None:
            ext = primary_axis(plan.tool.mesh)[1]
            _add_gripper(world, arm.flange_pose(), float(ext[1]))
            out = Path(out_dir)
            out.mkdir(parents=True, exist_ok=True)
            name = f"handover-{plan.source.skill.task}-{plan.tool.name}-{robot.name}"
            if plan.T_world_xylophone is not None:
                name += f"-{'upright' if plan.T_world_xylophone[2, 2] < 0.5 else 'flat'}"
            cond.picture = world.render_png(out / f"{name}-{cond.name}.png", width=size[0], height=size[1],
                                            eye=plan.setup.eye, target=plan.setup.handover, fov_deg=45.0)
    cond.adjustment = adjustment(plan.tool.mesh, plan.alignment.contact_points, cond.T_world_tool_presented,
                                 plan.usage[:, :3, :3], g.s_m)
    if use:
        if recorder is not None:
            recorder.new_phase()
        cond.receiver = receive(plan, cond.T_world_tool_presented, g.s_m, recorder=recorder)
    return cond


class _Clock:
    """``SimRobot.execute``'s ``on_step``: advances a recorder's clock and samples ``world``."""

    def __init__(self, recorder: Any, world: World) -> None:
        self.recorder, self.world, self.t, self.label = recorder, world, 0.0, ""
        if recorder is not None:
            recorder.sample(world, 0.0, "grasp", force=True)

    def __call__(self, dt: float) -> None:
        self.t += dt
        if self.recorder is not None:
            self.recorder.sample(self.world, self.t, self.label)


def _record_receiver(recorder: Any, plan: HandoverPlan, world: World, clock: _Clock) -> None:
    """The presented tool's last sample, the receiver's eye and the handover point (markers, the line of sight)."""
    recorder.sample(world, clock.t + 0.05, "present", force=True)
    eye, point = np.asarray(plan.setup.eye, dtype=float), np.asarray(plan.setup.handover, dtype=float)
    recorder.marker("receiver/eye", "receiver", se3.transform_from(p=eye), 0.08)
    recorder.marker("receiver/handover point", "receiver", se3.transform_from(p=point), 0.05)
    recorder.line("receiver/line of sight", "receiver", np.array([eye, point]))
    recorder.line("presented tool path", "reached", np.array([plan.T_world_tool_table[:3, 3], world.pose("tool")[:3, 3]]))


#: how a tool is presented wrongly on purpose, per task: end over end (a bowl-up spoon, a blade-up
#: screwdriver) or turned about its axis (the edge of a cutting spoon towards the receiver)
FLIPS = {"cut": "axis"}


def flipped_condition(plan: HandoverPlan, cond: Condition, use: bool = True) -> Condition:
    """``cond`` (simulated) presented flipped (:data:`FLIPS`, default end over end): the same grasp and
    place, the tool turned half a turn; the receiver then takes it and does the task."""
    about = FLIPS.get(plan.source.skill.task, "end")
    T = flipped(plan.tool.mesh, cond.T_world_tool_presented, about)
    out = Condition(f"{cond.name}-flipped", cond.grasp, cond.presentation, T)
    out.adjustment = adjustment(plan.tool.mesh, plan.alignment.contact_points, T, plan.usage[:, :3, :3], cond.grasp.s_m)
    if use:
        out.receiver = receive(plan, T, cond.grasp.s_m)
    return out


def run_handover(task: str, tool: HandoverTool | str, robot: Robot | str, T_world_man: np.ndarray | None = None,
                 xylophone: str | None = None, out_dir: Path | None = None, method: str = "star2",
                 use: bool = True, seed: int = CONFIG_SEED, record: str | Path | None = None) -> HandoverPlan:
    """Plan and simulate both conditions (and with ``use`` let the receiver do the task after each);
    returns the plan with results filled in. ``record``: each condition recorded (see :func:`simulate`)
    to ``record`` with ``-ours`` / ``-baseline`` before its suffix."""
    from tooluse.core.recording import Recorder, recording_path

    plan = plan_handover(task, tool, robot, T_world_man, xylophone, method, seed)
    for cond in (plan.ours, plan.baseline):
        rec = None if record is None else Recorder("handover", f"handover of {plan.tool.name} for {task} on "
                                                               f"{plan.robot.name}: {cond.name}")
        simulate(plan, cond, out_dir, use=use, recorder=rec)
        if rec is not None:
            rec.figures.update(_figures(summary(plan).get(cond.name, {})))
            rec.save(recording_path(str(record), cond.name))
    return plan


def _figures(d: dict[str, Any]) -> dict[str, Any]:
    """The plain figures of one condition's summary (numbers, flags, text)."""
    return {k: v for k, v in d.items() if v is None or isinstance(v, (bool, int, float, str))}


def summary(plan: HandoverPlan, extra: tuple[Condition, ...] = ()) -> dict[str, Any]:
    """Per condition (``ours``, ``baseline`` and any ``extra``): the receiver's figures
    (:meth:`.next_task.ReceiverResult.as_dict`) and ``aim_rotation_deg``, the presented orientation's
    distance to the usage orientations ours aims at (not evidence; see the module docstring)."""
    out: dict[str, Any] = {}
    for c in (plan.ours, plan.baseline) + tuple(extra):
        d = c.receiver.as_dict() if c.receiver is not None else {}
        if c.adjustment is not None:
            d["aim_rotation_deg"] = c.adjustment.as_dict()["rotation_deg"]
        out[c.name] = d
    return out

"""The receiver takes the presented tool and does the next task with it, in physics.

1. **Take.** The handle comes from the tool's shape (:func:`.human.find_handle`), never from the
   skill's contact area. The hand closes around it where the robot's fingers leave room (an
   :data:`.receiver.HAND_M` grip :data:`.receiver.HAND_CLEARANCE_M` from them, nearest the handle's
   middle); of the grips around the handle (every 45 degrees of roll, square or oblique across the palm, thumb towards either end) the
   person takes one their arm reaches (IK within the joint limits, 5 mm and 3 degrees). People
   choose a grip for the comfort of the action that follows (the end-state comfort effect,
   Rosenbaum et al. 1990), so grips from which the arm also reaches the task's contact pose (checked
   on :data:`LOOKAHEAD_CANDIDATES` of the skill's candidates) come first, by the sum of RULA at taking
   and at contact; then RULA at taking and the least joint motion from a relaxed posture. With no
   such grip the person takes the most comfortable one and the task will fail.
2. **Use.** The tool slides in the hand to where it is held for the task (``slide_m``): the
   handle's middle, unless the hand there would cover the tool's part that meets the manipulandum
   (:func:`use_position`); the grip then stays. The person leans as in the contact posture they foresaw for that grip and
   holds the trunk and shoulder girdle there (within :data:`.human.LEAN_PLAY_DEG`), working with the
   arm: left free, the IK bows the trunk to strike or to turn a screw, a lever of a metre that the
   physics cannot follow at a strike's speed (35 mm behind at the knock, so it never lands). The skill (learned with the task plugin's source tool, carried to this tool
   by the alignment) is applied to the task's configuration and, of its candidates that keep the
   held tool out of the table (:func:`out_of_table`; raised onto it where the tool would dip below its
   top, :func:`table_lift`), the one the receiver's arm can
   execute with that grip, with the least joint motion from the taking posture, is chosen by the
   core (:func:`tooluse.core.robot.choose_candidate`); the
   trajectory runs in the task plugin's physics with the arm, and the plugin's own evaluator judges it
   (:func:`tooluse.core.evaluation.run_trajectory`). The tool's body has the source tool's frame under
   the alignment (as in ``tooluse eval --tool``), and where the evaluator measures a feature of the
   tool (the knock's face, the cut's edge) it is this tool's own (:func:`measured_as_substitute`). The
   hand holds the tool with a person's power grip (:data:`.human.POWER_GRIP`), not a robot gripper's.
3. **Measured.** The wrist's rotation (degrees) and translation (m) from the grip pose at taking to
   the grip pose at the first functional pose of the task (the contact pose), the rotation without
   turns about the tool's own symmetry axis (:func:`wrist_rotation_deg`); RULA at taking and
   the worst RULA over the functional part; the task's success and value.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from tooluse.core import se3
from tooluse.core.errors import TaskFailed

from .configure import FINGER_WIDTH_M, primary_axis
from .human import FIST_BREADTH_M, HANDLE_WIDTH_M, POWER_GRIP, Handle, Rula, find_handle, receiver_arm, rula, symmetric_turns
from .receiver import HAND_CLEARANCE_M, HAND_M

__all__ = ["ReceiverResult", "receive", "wrist_rotation_deg", "use_position", "grip_options", "take_position", "flipped",
           "LOOKAHEAD_CANDIDATES", "measured_as_substitute", "out_of_table", "table_box", "table_lift", "floor_lift",
           "container_of", "receiver_task", "true_surface", "TOOL_MARGIN_M"]

ROLLS_DEG = np.arange(0.0, 360.0, 45.0)
#: how obliquely the handle may lie across the palm (degrees about the palm's normal): a power grip
#: holds a handle anywhere from square across the palm to diagonal, from the hypothenar to the index
TILTS_DEG = (-25.0, 0.0, 25.0)
TAKE_POS_TOL_M = 0.005
TAKE_ROT_TOL_RAD = np.deg2rad(3.0)


@dataclass
class ReceiverResult:
    """What happened to the receiver: whether they could take the tool (``reason`` if not), the grip,
    the wrist's motion to the contact pose, RULA at taking and during the task, and the task's outcome."""

    took: bool
    reason: str = ""
    roll_deg: float = float("nan")
    thumb: int = 0
    tilt_deg: float = float("nan")
    s_take_m: float = float("nan")
    slide_m: float = float("nan")
    rotation_deg: float = float("nan")
    translation_m: float = float("nan")
    rula_take: Rula | None = None
    rula_task: Rula | None = None
    success: bool = False
    value: float = float("nan")
    details: dict[str, Any] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """The figures for JSON and reports (NaN as None)."""
        f = lambda x: None if x is None or (isinstance(x, float) and not np.isfinite(x)) else round(float(x), 4)  # noqa: E731
        return {"took": self.took, "reason": self.reason, "wrist_rotation_deg": f(self.rotation_deg),
                "wrist_rotation_raw_deg": f(self.details.get("wrist_rotation_raw_deg")),
                "wrist_translation_m": f(self.translation_m), "slide_m": f(self.slide_m),
                "rula_take": self.rula_take.grand if self.rula_take else None,
                "rula_task": self.rula_task.grand if self.rula_task else None,
                "task_success": bool(self.success), "task_value": f(self.value)}


def take_position(handle: Handle, s_gripper_m: float) -> float:
    """Where along the primary axis (m, box frame) the hand closes: the point of the handle nearest its
    middle that keeps clear of the robot's fingers at ``s_gripper_m``; off the handle if it must."""
    keep = HAND_M / 2 + FINGER_WIDTH_M / 2 + HAND_CLEARANCE_M
    if abs(handle.s_mid - s_gripper_m) >= keep:
        return handle.s_mid
    lo, hi = handle.s_lo + HAND_M / 4, handle.s_hi - HAND_M / 4
    options = np.linspace(min(lo, hi), max(lo, hi), 81)
    free = options[np.abs(options - s_gripper_m) >= keep]
    if len(free):
        return float(free[np.argmin(np.abs(free - handle.s_mid))])
    # no room on the handle: beside the fingers, on the handle's side
    side = 1.0 if handle.s_mid >= s_gripper_m else -1.0
    return float(s_gripper_m + side * keep)


def use_position(handle: Handle, T_tool_box: np.ndarray, contact_points: np.ndarray) -> float:
    """Where along the primary axis (m, box frame) the hand holds the tool for the task: the handle's
    middle, or, where the closed hand (:data:`.human.FIST_BREADTH_M`, and
    :data:`.receiver.HAND_CLEARANCE_M` beside it: the curled fingers stand out of the handle and hit the
    bell with no margin, measured) there would cover the part of the tool that touches the manipulandum (``contact_points`` (K, 3), tool frame: the alignment's
    contact area), the point of the handle nearest its middle that keeps the hand off it, as one
    chokes up on a hammer. When the contact area takes the whole handle (the screwdriver pushing
    with its handle's side), the hand holds the tool elsewhere: the point nearest the handle's middle
    on any segment of the tool's profile a hand can close around (:data:`.human.HANDLE_WIDTH_M`,
    the shaft), as one holds a screwdriver by its shaft to push with its handle; the middle if the
    tool has no such point (the hand then covers the contact area, and the task will tell)."""
    c = (se3.inv(T_tool_box) @ np.c_[contact_points, np.ones(len(contact_points))].T)[0]
    half = FIST_BREADTH_M / 2 + HAND_CLEARANCE_M

    def clear_of_contact(s: np.ndarray) -> np.ndarray:
        return s[(s - half >= c.max()) | (s + half <= c.min())]

    if abs(handle.s_mid - np.clip(handle.s_mid, c.min() - half, c.max() + half)) > 0:
        return handle.s_mid
    clear = clear_of_contact(np.linspace(handle.s_lo, handle.s_hi, 101))
    if not len(clear):
        lo, hi = HANDLE_WIDTH_M
        clear = clear_of_contact(np.concatenate([np.linspace(a, b, 41) for a, b, w in handle.segments if lo <= w <= hi]
                                                or [np.empty(0)]))
    if not len(clear):
        return handle.s_mid
    return float(clear[np.argmin(np.abs(clear - handle.s_mid))])


def grip_options(mesh, s_m: float) -> tuple[np.ndarray, np.ndarray]:  # noqa: ANN001
    """``T_tool_grip`` (N, 4, 4) of the power grips at ``s_m`` on the primary axis (every roll in
    :data:`ROLLS_DEG`, every tilt in :data:`TILTS_DEG`, thumb towards either end) and their
    (roll_deg, thumb, tilt_deg) labels (N, 3)."""
    T_tool_box, _ = primary_axis(mesh)
    out, labels = [], []
    for thumb in (1, -1):
        z = np.array([float(thumb), 0.0, 0.0])
        for roll in ROLLS_DEG:
            a = np.deg2rad(roll)
            x = np.array([0.0, np.cos(a), np.sin(a)])
            R = np.column_stack([x, np.cross(z, x), z])
            for tilt in TILTS_DEG:
                R_tilt = se3.so3_exp([np.deg2rad(tilt), 0.0, 0.0])   # about the palm's normal (grip x)
                out.append(T_tool_box @ se3.transform_from(R @ R_tilt, [s_m, 0.0, 0.0]))
                labels.append((roll, thumb, tilt))
    return np.array(out), np.array(labels, dtype=float)


def flipped(mesh, T_world_tool: np.ndarray, about: str = "end") -> np.ndarray:  # noqa: ANN001
    """The tool turned half a turn through its box centre: ``end`` over end (about the box's second
    axis: a bowl-up spoon, a blade-up screwdriver) or about its primary ``axis`` (a knife's edge
    turned the other way)."""
    T_tool_box, _ = primary_axis(mesh)
    w = {"end": [0.0, np.pi, 0.0], "axis": [np.pi, 0.0, 0.0]}[about]
    return T_world_tool @ T_tool_box @ se3.transform_from(se3.so3_exp(w)) @ se3.inv(T_tool_box)


#: usage candidates checked per grip when the receiver looks ahead (evenly spaced)
LOOKAHEAD_CANDIDATES = 12


def _contact_poses(plan: Any, cfg: Any) -> np.ndarray:
    """``T_world_srctool`` (M, 4, 4): the first functional pose of evenly spaced candidates of the skill."""
    from tooluse.core.tristar import apply_skill

    cands = apply_skill(plan.source.skill, cfg).candidates
    idx = np.unique(np.linspace(0, len(cands) - 1, min(LOOKAHEAD_CANDIDATES, len(cands))).round().astype(int))
    out = []
    for c in (cands[i] for i in idx):
        f = [i for i, comp in enumerate(c.components) if comp == "functional"]
        out.append(c.poses[f[0] if f else 0])
    return np.array(out)


def _take(arm, T_world_tool: np.ndarray, mesh, s_take: float, A: np.ndarray | None = None,  # noqa: ANN001
          contact: np.ndarray | None = None, shift: np.ndarray | None = None):
    """The grip the receiver takes: reachable grips first; with ``contact`` poses (the end-state comfort
    of a person who knows the next task) those that also reach a contact pose, by the sum of RULA at
    taking and at contact; then RULA at taking and the least joint motion."""
    T_tool_grip, labels = grip_options(mesh, s_take)
    T_base = se3.inv(arm.T_world_base)
    targets = T_base[None] @ T_world_tool[None] @ T_tool_grip
    sol = arm.ik_many(targets, np.repeat(arm.home[None], len(targets), axis=0))
    ok = (sol.position_error_m <= TAKE_POS_TOL_M) & (sol.rotation_error_rad <= TAKE_ROT_TOL_RAD)
    if not ok.any():
        return None
    ahead: dict[int, float] = {}
    q_ahead: dict[int, np.ndarray] = {}
    if contact is not None and A is not None:
        keep = np.flatnonzero(ok)
        T_use = T_tool_grip[keep] if shift is None else shift[None] @ T_tool_grip[keep]
        # flange at contact: T_world_src @ A @ T_tool_grip, for every (grip, candidate) pair
        tg = T_base[None, None] @ contact[None] @ A[None, None] @ T_use[:, None]
        n, m = tg.shape[:2]
        s2 = arm.ik_track(tg.reshape(-1, 4, 4), np.repeat(sol.q[keep], m, axis=0))   # from the taking posture
        good = ((s2.position_error_m <= TAKE_POS_TOL_M) & (s2.rotation_error_rad <= TAKE_ROT_TOL_RAD)).reshape(n, m)
        for j, k in enumerate(keep):
            if good[j].any():
                best, i = min((rula(arm, s2.q[j * m + i]).grand, i) for i in np.flatnonzero(good[j]))
                ahead[int(k)] = float(best)
                q_ahead[int(k)] = s2.q[j * m + i].copy()
    scored = []
    for k in np.flatnonzero(ok):
        r = rula(arm, sol.q[k])
        look = (0, ahead[int(k)] + r.grand) if int(k) in ahead else (1, 0.0)
        scored.append(((look, r.grand, r.score_a, float(np.abs(sol.q[k] - arm.home).sum())), int(k), r))
    _, k, r = min(scored, key=lambda t: t[0])
    return sol.q[k].copy(), T_tool_grip[k], labels[k], r, q_ahead.get(int(k))


#: at most this many of the skill's candidates are offered to the receiver's arm (evenly spaced)
MAX_USE_CANDIDATES = 72
#: the receiver keeps the held tool out of the table: a candidate whose tool dips more than this (m)
#: into the table's box anywhere along it is not offered (the typical handover's grip on the upright
#: xylophone chose one with the screwdriver 11-15 cm through the table all the way, measured)
TABLE_DIP_M = 0.01


def table_box(task: Any, cfg: Any) -> np.ndarray | None:
    """The task scene's table as its axis-aligned box ((2, 3): lower and upper corner, world, m), from
    the task plugin's own scene built in a kinematic world; None if the scene has no ``table``."""
    from tooluse.core.sim import World

    with World(kinematic=True) as world:
        task.build_scene(world, cfg)
        if "table" not in world.bodies:
            return None
        return np.array(world.client.getAABB(world.body("table")), dtype=float)


def out_of_table(cands: list, tool_points: np.ndarray, box: np.ndarray | None) -> list[int]:
    """Indices of the candidates (each with ``poses`` (N, 4, 4), ``T_world_srctool``) along which the
    tool's ``tool_points`` (P, 3, source tool frame) never come :data:`TABLE_DIP_M` into the table's
    ``box`` (:func:`table_box`); all of them when none does, or without a table."""
    if box is None:
        return list(range(len(cands)))
    lo, hi = box[0] + [0.0, 0.0, -1.0], box[1] - [0.0, 0.0, TABLE_DIP_M]
    keep = []
    for i, c in enumerate(cands):
        w = _points_at(np.asarray(c.poses), tool_points)
        if not np.all((w >= lo) & (w <= hi), axis=-1).any():
            keep.append(i)
    return keep or list(range(len(cands)))


def _points_at(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """``points`` (P, 3, a tool's frame) at each of the poses ``T`` (N, 4, 4): (N, P, 3)."""
    return np.einsum("nij,pj->npi", T[:, :3, :3], points) + T[:, None, :3, 3]


def _lowest_over(T: np.ndarray, tool_points: np.ndarray, source_points: np.ndarray,
                 over: Any) -> tuple[float, float] | None:
    """At the pose of ``T`` (N, 4, 4) where the held tool's point lowest over a region is lowest:
    ``(its height, the source tool's lowest point's height there)`` (``tool_points`` (P, 3) and
    ``source_points`` (Q, 3) in the source tool's frame; ``over(w)`` (N, P) says which of the held
    tool's points ``w`` (N, P, 3) are over the region); None when none is."""
    w = _points_at(T, tool_points)
    z = np.where(over(w), w[..., 2], np.inf).min(axis=1)
    k = int(np.argmin(z))
    if not np.isfinite(z[k]):
        return None
    return float(z[k]), float((source_points @ T[k, :3, :3].T + T[k, :3, 3])[:, 2].min())


def table_lift(poses: np.ndarray, tool_points: np.ndarray, source_points: np.ndarray, box: np.ndarray | None) -> float:
    """How far (m) to raise a candidate's poses (N, 4, 4, ``T_world_srctool``) so that the held tool
    (``tool_points`` (P, 3), source tool frame) is nowhere lower over the table's ``box`` than the source
    tool (``source_points`` (Q, 3)) is at the pose where the held tool is lowest, when the held tool
    would go below the table's top (else 0): the skill keeps the source's rake 3.7 mm over the table,
    and Star 2's alignment, which matches the tools where they meet the block, leaves the spoon's and
    the screwdriver's bodies 4.5 and 6.4 mm below its top (the hand slipped 6.3 mm, the tool dragged on
    the table at 155 N and the block turned 21.6 degrees, measured)."""
    if box is None:
        return 0.0
    low = _lowest_over(np.asarray(poses, dtype=float), tool_points, source_points,
                       lambda w: np.all((w[..., :2] >= box[0][:2]) & (w[..., :2] <= box[1][:2]), axis=-1))
    if low is None or low[0] >= box[1][2]:
        return 0.0
    return float(max(low[1], box[1][2]) - low[0])


def floor_lift(poses: np.ndarray, tool_points: np.ndarray, source_points: np.ndarray, T_world_man: np.ndarray,
               inside: Any) -> float:
    """How far (m) to raise a candidate's poses (N, 4, 4, ``T_world_srctool``) so that the held tool
    (``tool_points`` (P, 3), source tool frame) comes nowhere nearer the floor of a container's inside
    (``inside``: a ``tooluse.core.substitution.Container`` in the manipulandum's frame ``T_world_man``)
    than the source tool (``source_points`` (Q, 3)) does at the pose where the held tool comes nearest
    (else 0): the table's rule (:func:`table_lift`) for the floor the skill works over. The stir's
    spatula keeps its blade 2.8 mm over the bowl's floor, and the spoon seated at its tip came 0.8 mm
    lower: it dragged on the floor in every step of the stir (6.5 N on average, peaks of 52 N), the
    hand's torque limit was reached and the grip slipped 3 degrees (measured, stop 22)."""
    M = se3.inv(np.asarray(T_world_man, dtype=float)) @ np.asarray(poses, dtype=float)
    low = _lowest_over(M, tool_points, source_points, lambda w: inside.inside(w.reshape(-1, 3), np.inf).reshape(w.shape[:2]))
    if low is None:
        return 0.0
    return float(max(0.0, low[1] - low[0]))


def container_of(task: Any, cfg: Any) -> tuple[np.ndarray, Any] | None:
    """``(T_world_man, inside)`` of a task that judges its manipulandum's inside (a task plugin's
    ``container()``, the stir's bowl: ``tooluse.core.substitution.Container``), at ``cfg``'s start; None
    for a task without one."""
    own = getattr(task, "container", None)
    if not callable(own):
        return None
    return cfg.manipulandum_start.matrix(), own()


def _plan_use(plan: Any, arm: Any, cfg: Any, T_grip_src: np.ndarray, q_take: np.ndarray,
              tool_points: np.ndarray | None = None, box: np.ndarray | None = None) -> tuple:
    """The skill's candidate the receiver's arm executes with the grip, with the least joint motion from
    the posture in which they took the tool (the core's candidate choice, started there); with
    ``tool_points`` (P, 3, source tool frame) only candidates that keep the tool out of the table's
    ``box`` (:func:`out_of_table`), each raised where the held tool would dip below the table's top
    (:func:`table_lift`), and raised where it would come nearer a container's floor than the source tool
    does (:func:`floor_lift`, the stir's bowl)."""
    from tooluse.core.robot import choose_candidate
    from tooluse.core.tristar import apply_skill

    cands = apply_skill(plan.source.skill, cfg).candidates
    if len(cands) > MAX_USE_CANDIDATES:
        idx = np.unique(np.linspace(0, len(cands), MAX_USE_CANDIDATES, endpoint=False).astype(int))
        cands = [cands[int(k)] for k in idx]
    poses = [np.asarray(c.poses, dtype=float) for c in cands]
    if tool_points is not None:
        keep = out_of_table(cands, tool_points, box)
        cands = [cands[k] for k in keep]
        src_pts = np.asarray(plan.source.tool_mesh.vertices, dtype=float)
        poses = [poses[k] for k in keep]
        poses = [P + _lift(table_lift(P, tool_points, src_pts, box)) for P in poses]
        inside = container_of(plan.source.task, cfg)
        if inside is not None:
            poses = [P + _lift(floor_lift(P, tool_points, src_pts, *inside)) for P in poses]
    choice = choose_candidate(arm, [(P, c.components) for P, c in zip(poses, cands)], T_grip_src, q_start=q_take)
    cand = cands[choice.index]
    mask = choice.report.executed
    labels = [lb for lb, e in zip(cand.components, mask) if e]
    return choice.joints, labels, poses[choice.index][mask], choice.report


def _lift(dz: float) -> np.ndarray:
    """What to add to poses (4, 4) to raise them by ``dz`` (m) along world z."""
    out = np.zeros((4, 4))
    out[2, 3] = dz
    return out


def wrist_rotation_deg(mesh, T_tool_grip: np.ndarray, T_world_grip_take: np.ndarray,  # noqa: ANN001
                       T_world_grip_contact: np.ndarray) -> tuple[float, float]:
    """The wrist's rotation (degrees) from taking to contact, without turns about the tool's own
    symmetry axis (:func:`.human.symmetric_turns`): the tool at contact turned by one of its
    symmetries is the same placement, so the least rotation to any of them counts; and the raw angle.
    ``T_tool_grip`` (4, 4) is the grip held during the task."""
    R_take = T_world_grip_take[:3, :3]
    T_world_tool = T_world_grip_contact @ se3.inv(T_tool_grip)
    angles = [se3.rotation_angle(R_take.T @ (T_world_tool @ G @ T_tool_grip)[:3, :3]) for G in symmetric_turns(mesh)]
    raw = se3.rotation_angle(R_take.T @ T_world_grip_contact[:3, :3])
    return float(np.degrees(min(angles))), float(np.degrees(raw))


#: the collision margin (m) of the receiver's tool in the task's physics: pybullet gives every convex piece of a
#: mesh 1 mm, so the tool's surface stood 1 mm proud of its shape against the beads and 2 mm against a
#: triangle mesh such as the stir's bowl (the source spatula, a box, 0 and 1 mm; measured with
#: ``getClosestPoints``), and the spoon's 1.5 mm sheet was 3.5 mm thick; the screw's driver had the same
#: figure from its task plugin (``Screw.tool_dynamics``)
TOOL_MARGIN_M = 1e-4


def true_surface(world: Any, name: str, task: Any = None) -> None:
    """Give the body ``name`` in ``world`` the collision margin :data:`TOOL_MARGIN_M` (``SubstituteTask``'s
    ``add_tool`` callback: after the tool is added and its task's own ``tool_dynamics``)."""
    world.client.changeDynamics(world.body(name), -1, collisionMargin=TOOL_MARGIN_M)


#: the handover tool's mass in the task's physics (kg; the core's SubstituteTask default) when the tool
#: states none (``HandoverTool.mass_kg``: the spoon's is its steel's)
TOOL_MASS_KG = 0.2


def measured_as_substitute(task: Any, parts: list, contact: np.ndarray, mass_kg: float) -> Any:
    """The task plugin ``task`` judging a substitute tool as ``tooluse eval --tool`` does (the knock
    plugin's docstring: "a substitute tool's path sets its own"): where the evaluator measures a
    feature of the tool in the tool frame, it is the substitute's own, from ``parts`` (convex pieces
    in the source tool's frame) and the alignment's ``contact`` area (J, 3, same frame): the knock's
    striking face with the substitute's mass behind a strike, the cut's edge and its thickness (taken
    along the contact area only, as the face is: over the whole spoon the lowest points were 10 cm
    from where it meets the putty, measured); the task's thresholds unchanged. The stir's tip is not redirected (its monitor is the plugin's own
    here). Without it the screwdriver's side was judged by the hammer's 2.5 cm face on a 4 cm bell:
    pybullet's contact points on the bell's rim fell outside that face, so a strike counted only by
    chance. A copy of ``task`` (or ``task`` itself) is returned."""
    import trimesh
    from tooluse.core.cli.substitute_eval import measured_task

    pts = np.vstack([trimesh.util.concatenate(parts).sample(4000, seed=0)] + [m.vertices for m in parts])
    if getattr(task, "name", "") == "cut" and hasattr(task, "edge") and len(contact):
        # the edge where the tool meets the material: along the contact area, 5 mm around
        d = np.asarray(task.edge[1], float) - np.asarray(task.edge[0], float)
        d /= np.linalg.norm(d)
        u, uc = pts @ d, np.asarray(contact) @ d
        near = pts[(u >= uc.min() - 0.005) & (u <= uc.max() + 0.005)]
        pts = near if len(near) >= 10 else pts
    return measured_task(task, pts, contact, mass_kg)


#: the leans a person tries (degrees): trunk flexion, and turning towards the task; no side bend, the
#: shoulder girdle neutral (their play, :data:`.human.LEAN_PLAY_DEG`, is left to the arm)
LEAN_FLEXION_DEG = (0.0, 10.0, 20.0, 30.0, 40.0, 55.0)
LEAN_TURN_DEG = (-15.0, 0.0, 15.0)


def _functional_parts(plan: Any, cfg: Any) -> list[np.ndarray]:
    """``T_world_srctool`` (F, 4, 4) per evenly spaced candidate of the skill: its functional poses
    (every third and the last; the first pose if it has no functional part)."""
    from tooluse.core.tristar import apply_skill

    cands = apply_skill(plan.source.skill, cfg).candidates
    idx = np.unique(np.linspace(0, len(cands) - 1, min(LOOKAHEAD_CANDIDATES, len(cands))).round().astype(int))
    out = []
    for c in (cands[i] for i in idx):
        f = [i for i, comp in enumerate(c.components) if comp == "functional"] or [0]
        keep = sorted(set(f[::3]) | {f[-1]})
        out.append(np.asarray(c.poses)[keep])
    return out


def choose_lean(plan: Any, cfg: Any, T_src_grip: np.ndarray, q_take: np.ndarray) -> Any:
    """The receiver holding the lean (trunk flexion and turn, :data:`LEAN_FLEXION_DEG` x
    :data:`LEAN_TURN_DEG`) from which the arm follows the whole functional part of most of the
    skill's candidates (:func:`_functional_parts`: the contact pose by global IK, the rest tracked
    from it) with the grip ``T_src_grip`` (the grip in the source tool's frame), then the best RULA
    at contact, then the least lean; None if no lean follows one (the trunk then moves freely)."""
    parts = _functional_parts(plan, cfg)
    handover = np.asarray(plan.setup.handover, dtype=float)
    best = None
    for flex in LEAN_FLEXION_DEG:
        for turn in LEAN_TURN_DEG:
            arm = receiver_arm(handover, np.deg2rad([flex, 0.0, turn, 0.0, 0.0]))
            T_base = se3.inv(arm.T_world_base)
            first = np.array([p[0] for p in parts])
            seed = np.clip(q_take, arm.lower, arm.upper)
            sol = arm.ik_many(T_base[None] @ first @ T_src_grip[None], np.repeat(seed[None], len(first), axis=0))
            ok = (sol.position_error_m <= TAKE_POS_TOL_M) & (sol.rotation_error_rad <= TAKE_ROT_TOL_RAD)
            followed, scores = 0, []
            for i in np.flatnonzero(ok):
                q = sol.q[i]
                good = True
                for T in parts[i][1:]:
                    st = arm.ik_track((T_base @ T @ T_src_grip)[None], q[None])
                    if st.position_error_m[0] > TAKE_POS_TOL_M or st.rotation_error_rad[0] > TAKE_ROT_TOL_RAD:
                        good = False
                        break
                    q = st.q[0]
                if good:
                    followed += 1
                    scores.append(rula(arm, sol.q[i]).grand)
            if not followed:
                continue
            key = (-followed, min(scores), abs(flex) + abs(turn))
            if best is None or key < best[0]:
                best = (key, arm)
    return None if best is None else best[1]


def receiver_task(plan: Any, T_grip_src: np.ndarray) -> Any:
    """The task the receiver does with the handed tool (a ``tooluse.core.substitution.SubstituteTask``): the
    plan's source task with the tool's convex parts (placed in the source tool's frame by the alignment),
    its mass (:data:`TOOL_MASS_KG` if it states none), the grip ``T_grip_src`` (``T_flange_tool`` for the
    source tool's frame), judged as a substitute (:func:`measured_as_substitute`) and with the tool's true
    surface (:func:`true_surface`)."""
    from tooluse.core.substitution.evaluate import SubstituteTask

    A = plan.alignment.T_srctool_subtool
    parts = [m.apply_transform(A) for m in plan.tool.convex_parts()]
    mass = TOOL_MASS_KG if plan.tool.mass_kg is None else float(plan.tool.mass_kg)
    judged = measured_as_substitute(plan.source.task, parts, plan.alignment.contact_points @ A[:3, :3].T + A[:3, 3], mass)
    return SubstituteTask(judged, parts, [T_grip_src], tool_mass=mass, add_tool=true_surface)


def receive(plan: Any, T_world_tool: np.ndarray, s_gripper_m: float, run_task: bool = True,
            config: Any = None, look_ahead: bool = True, recorder: Any = None, lean: bool = True) -> ReceiverResult:
    """The receiver of ``plan`` (a :class:`.run.HandoverPlan`) takes the tool presented at
    ``T_world_tool`` (4, 4), held by the robot at ``s_gripper_m`` (box frame), and does the task
    (``config``: default the plan's); see the module docstring. ``recorder``: the task's physics is
    recorded (``tooluse.core.recording.Recorder``). ``lean``: the task is done with the trunk and
    girdle held near the lean of the foreseen contact posture (:func:`.human.receiver_arm`); without
    it (or with no foreseen contact) every joint moves freely."""
    from tooluse.core.evaluation import run_trajectory

    mesh = plan.tool.mesh
    arm = receiver_arm(np.asarray(plan.setup.handover, dtype=float))
    handle = find_handle(mesh)
    s_take = take_position(handle, s_gripper_m)
    cfg = plan.config if config is None else config
    A = plan.alignment.T_srctool_subtool
    T_tool_box, _ = primary_axis(mesh)
    # after taking, the tool slides in the hand to the handle's middle (the robot has let go)
    s_use = use_position(handle, T_tool_box, plan.alignment.contact_points)
    shift = T_tool_box @ se3.transform_from(p=[s_use - s_take, 0.0, 0.0]) @ se3.inv(T_tool_box)
    contact = _contact_poses(plan, cfg) if look_ahead else None
    took = _take(arm, np.asarray(T_world_tool, dtype=float), mesh, s_take, A, contact, shift)
    if took is None:
        return ReceiverResult(False, "the receiver's arm cannot reach a grip on the presented tool", s_take_m=s_take)
    q_take, T_tool_grip_take, (roll, thumb, tilt), r_take, q_contact = took
    foresaw = q_contact is not None
    T_world_grip_take = T_world_tool @ T_tool_grip_take
    T_tool_grip = shift @ T_tool_grip_take
    res = ReceiverResult(True, roll_deg=float(roll), thumb=int(thumb), tilt_deg=float(tilt), s_take_m=s_take,
                         slide_m=abs(s_use - s_take), rula_take=r_take)
    res.details["grip_reaches_the_task"] = foresaw
    if not run_task:
        return res
    T_grip_src = se3.inv(A @ T_tool_grip)   # T_flange_tool for a body in the source tool's frame
    arms = [arm]
    if foresaw and lean:
        # the person leans for the task and does it with the arm; if the whole trajectory (approach
        # and retreat too) is out of reach from the lean, they move the trunk as well
        chosen = choose_lean(plan, cfg, A @ T_tool_grip, q_take)
        if chosen is not None:
            arms.insert(0, chosen)
    tool_points = np.asarray(mesh.vertices) @ A[:3, :3].T + A[:3, 3]   # the held tool, source tool frame
    box = table_box(plan.source.task, cfg)
    for k, arm in enumerate(arms):
        try:
            joints, labels, commanded, rep = _plan_use(plan, arm, cfg, T_grip_src, np.clip(q_take, arm.lower, arm.upper),
                                                       tool_points, box)
        except TaskFailed as exc:
            if k + 1 < len(arms):
                continue
            res.reason = f"the receiver cannot do the task with this grip: {exc}"
            return res
        if k + 1 < len(arms):
            res.details["lean_deg"] = [round(float(x), 1) for x in np.degrees(arm.home[:5])]
        break
    func = [i for i, lb in enumerate(labels) if lb == "functional"] or [0]
    T_world_grip_contact = arm.fk_world(joints[func[0]])
    res.rotation_deg, res.details["wrist_rotation_raw_deg"] = wrist_rotation_deg(
        mesh, T_tool_grip, T_world_grip_take, T_world_grip_contact)
    res.translation_m = float(np.linalg.norm(T_world_grip_contact[:3, 3] - T_world_grip_take[:3, 3]))
    res.rula_task = max((rula(arm, joints[i]) for i in func), key=lambda r: (r.grand, r.score_a))
    task = receiver_task(plan, T_grip_src)
    try:
        out = run_trajectory(task, arm, cfg, T_grip_src, joints, labels, commanded, rep, "receiver", recorder=recorder,
                             gripper=POWER_GRIP)
    except TaskFailed as exc:
        res.reason = f"the task failed to run: {exc}"
        return res
    res.success, res.value = bool(out.success), float(out.value)
    res.details.update(out.details)
    return res

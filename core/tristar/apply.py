"""Star 1 application: tool trajectories for a new configuration (section 3.2.3).

One candidate trajectory per contact pose of the learned class (a range sampled every degree).
Every candidate is built relative to its functional start ``T_world_fs`` and placed in the world:

* non-pose-based: the functional template, from ``T_world_fs = T_world_man @ inv(T_tool_man)``;
  ``circles`` repeats a periodic template, ``scale`` scales theta of translational segments and v
  of the others, ``rotation_deg`` turns the functional start about the world's +z axis;
* finite effects: the learned effect axis, its angle set by the goal (translation along the axis
  over the pitch, or the rotation for a pitchless axis), the tool riding with the manipulandum;
* infinite effects: the contact pose in the goal-directed frame, and a screw interpolation from the
  functional start to where the tool must be when the manipulandum is at its goal.

Preparation, contact and finishing come from the learned transforms; they are the same relative
to every candidate's functional start (or end) and are built once. All candidates' functional
paths come from one batched SE(3) exponential; a unique contact class is one candidate, not an
enumeration.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import se3
from ..se3 import inv_many
from ..documents import Pose, Skill, TaskConfig, Trajectory, TrajectoryPose
from ..errors import DocumentError
from .contact import contact_poses, sample_angles
from .frames import goal_directed_frame
from .settings import DEFAULT, LearnSettings


@dataclass
class Candidate:
    """One candidate tool trajectory: ``poses`` (N, 4, 4) T_world_tool and a component per pose."""

    poses: np.ndarray
    components: list[str]
    contact_angle: float
    index: int

    def functional_slice(self) -> slice:
        """Index range of the functional component."""
        idx = [i for i, c in enumerate(self.components) if c == "functional"]
        return slice(idx[0], idx[-1] + 1) if idx else slice(0, 0)


@dataclass
class ApplyResult:
    """Every candidate of an application, the skill it came from and the manipulandum's motion."""

    skill: Skill
    candidates: list[Candidate]
    #: finite and infinite effects: the manipulandum's pose at the end, per the rigid model
    T_world_man_end: np.ndarray | None = None
    info: dict = field(default_factory=dict)

    def trajectory(self, i: int = 0) -> Trajectory:
        """Candidate ``i`` as a ``tooluse.trajectory/1`` document."""
        return to_document(self.candidates[i], self.skill, len(self.candidates))


def to_document(c: Candidate, skill: Skill, n_candidates: int) -> Trajectory:
    """A candidate as a trajectory document."""
    poses = []
    for T, comp in zip(c.poses, c.components):
        p, q = se3.pq_from_transform(T)
        poses.append(TrajectoryPose(position=p.tolist(), quaternion=q.tolist(), component=comp))
    return Trajectory(
        poses=poses, skill=f"{skill.name}@{skill.version}", candidates=n_candidates, chosen_candidate=c.index,
        contact_angle_rad=c.contact_angle,
    )


def _chain(segments: list[tuple[np.ndarray, float]], s: LearnSettings) -> list[np.ndarray]:
    """Dense poses of a chain of body screw segments starting at the identity (start included)."""
    out = [np.eye(4)]
    for S, th in segments:
        out.extend(se3.interpolate_screw(out[-1], S, th, s.max_step_m, s.max_step_rad, include_start=False))
    return out


def _scaled_segments(skill: Skill, scale: float, circles: int) -> list[tuple[np.ndarray, float]]:
    segs = []
    for seg in skill.trajectory.functional:
        S = np.array(seg.screw, dtype=float)
        th = float(seg.theta)
        if np.linalg.norm(S[:3]) < 0.5:
            th *= scale  # translation only: scale the distance
        else:
            S = np.concatenate([S[:3], S[3:] * scale])  # rotation: scale v (the axis offset and pitch)
        segs.append((S, th))
    return segs * circles


def _shared_pieces(skill: Skill, s: LearnSettings) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What every candidate shares: preparation and contact poses relative to the functional start
    (each (n, 4, 4)) and the finishing relative to the functional end (starting after it)."""
    tpl = skill.trajectory
    P0, P1 = tpl.T_fs_prep_start.matrix(), tpl.T_fs_prep_end.matrix()
    prep = np.array(se3.interpolate_poses(P0, P1, s.max_step_m, s.max_step_rad))
    dp, dr = se3.pose_distance(P1, np.eye(4))
    contact = (np.zeros((0, 4, 4)) if dp < 1e-6 and dr < 1e-6 else
               np.array(se3.interpolate_poses(P1, np.eye(4), s.max_step_m, s.max_step_rad, include_start=False)[:-1]))
    X = tpl.T_fe_fin_end.matrix()
    fin = np.array(se3.interpolate_poses(np.eye(4), X, s.max_step_m, s.max_step_rad, include_start=False))
    return prep, contact.reshape(-1, 4, 4), fin


def _labels(n_prep: int, n_contact: int, n_func: int, n_fin: int) -> list[str]:
    return (["preparation"] * n_prep + ["contact"] * n_contact + ["functional"] * n_func
            + ["finishing"] * n_fin)


def _screw_paths(xi: np.ndarray, s: LearnSettings) -> tuple[np.ndarray, np.ndarray]:
    """Dense poses along ``exp(xi_k t)``, t in [0, 1], for K twists (K, 6), in one batch: as
    :func:`se3.interpolate_screw` per twist (start included). Returns the poses of all paths
    stacked (sum n_k + 1, 4, 4) and each path's number of poses (K,)."""
    w, v = xi[:, :3], xi[:, 3:]
    rot, dist = np.linalg.norm(w, axis=1), np.linalg.norm(v, axis=1)
    # as se3.screw_path_length: |v| theta travelled, |omega| theta turned (here xi = S theta)
    n = se3.screw_steps(dist, rot, s.max_step_m, s.max_step_rad)
    t = np.concatenate([np.linspace(0.0, 1.0, k + 1) for k in n])
    return se3.exp6_many(np.repeat(xi, n + 1, axis=0) * t[:, None]), n + 1


def _place(fs: np.ndarray, rel_func: np.ndarray, sizes: np.ndarray, shared: tuple[np.ndarray, ...],
           angles: np.ndarray) -> list[Candidate]:
    """Candidates from functional starts ``fs`` (K, 4, 4) and their relative functional paths
    (stacked, ``sizes`` (K,) poses each), with the shared preparation, contact and finishing."""
    prep, contact, fin = shared
    head = np.concatenate([prep, contact])
    ends = np.cumsum(sizes)
    world_head = fs[:, None] @ head[None]
    world_func = np.repeat(fs, sizes, axis=0) @ rel_func
    fe = world_func[ends - 1]
    world_fin = fe[:, None] @ fin[None]
    out = []
    for k in range(len(fs)):
        F = world_func[ends[k] - sizes[k]:ends[k]]
        poses = np.concatenate([world_head[k], F, world_fin[k]])
        out.append(Candidate(poses, _labels(len(prep), len(contact), len(F), len(fin)), float(angles[k]), k))
    return out


def finite_effect_angle(skill: Skill, T_start: np.ndarray, T_goal: np.ndarray) -> float:
    """The angle along the learned effect axis that takes the manipulandum from start to goal.

    A translation: the goal's offset along the axis. A rotation: the goal's turn about the axis, unwrapped
    (whole turns added) nearest the turn the axis's pitch reads from the goal's advance, ``axial / pitch``,
    or, without a pitch or an advance, nearest the demonstrated mean. The advance only picks the whole
    turns: the learned pitch carries the demonstrations' noise (the screw's, seeds 0-9: -6 to +8 %, so
    ``axial / pitch`` asked 0.94-1.08 of the goal's turn), the goal's rotation none."""
    assert skill.effect is not None
    S = np.array(skill.effect.screw)
    E = se3.inv(T_start) @ T_goal
    p = E[:3, 3]
    w, v = S[:3], S[3:]
    if np.linalg.norm(w) < 0.5:
        return float(v @ p)
    pitch = float(w @ v)
    axial = float(w @ p)
    near = axial / pitch if abs(pitch) > 1e-7 and abs(axial) > 1e-6 else float(skill.effect.theta_mean)
    a = float(se3.so3_log(E[:3, :3]) @ w)
    k = np.round((near - a) / (2 * np.pi))
    return a + 2 * np.pi * k


def apply_skill(skill: Skill, config: TaskConfig, settings: LearnSettings = DEFAULT) -> ApplyResult:
    """Every candidate trajectory of ``skill`` for ``config`` (see the module docstring)."""
    s = settings
    T_start = config.manipulandum_start.matrix()
    T_goal = config.manipulandum_goal.matrix() if config.manipulandum_goal is not None else None
    prm = config.params
    if skill.task_type != "non_pose_based" and T_goal is None:
        raise DocumentError(f"manipulandum_goal is required to apply a {skill.task_type} skill", skill=skill.name)
    if prm.circles is not None and prm.circles != 1 and not skill.trajectory.periodic:
        raise DocumentError("params.circles needs a skill whose functional part is periodic", skill=skill.name)
    if skill.task_type != "non_pose_based" and (prm.scale not in (None, 1.0) or prm.circles not in (None, 1)):
        raise DocumentError("params.scale and params.circles apply to non_pose_based skills only", skill=skill.name)

    cc = skill.contact
    angles = sample_angles(cc.kind, cc.angles, s.range_step)
    C = contact_poses(cc.origin.matrix(), np.array(cc.axis), angles)  # (N, 4, 4) T_tool_man
    C_inv = inv_many(C)
    info: dict = {"contact_kind": cc.kind}
    T_man_end = None

    shared = _shared_pieces(skill, s)
    if skill.task_type == "non_pose_based":
        rel_func = np.array(_chain(_scaled_segments(skill, prm.scale or 1.0, prm.circles or 1), s))
        prep, contact, fin = shared
        rel = np.concatenate([prep, contact, rel_func, rel_func[-1] @ fin])
        comps = _labels(len(prep), len(contact), len(rel_func), len(fin))
        fs = T_start @ C_inv
        if prm.rotation_deg:
            Rz = se3.transform_from(se3.so3_exp([0.0, 0.0, np.deg2rad(prm.rotation_deg)]))
            fs[:, :3, :3] = np.einsum("ij,njk->nik", Rz[:3, :3], fs[:, :3, :3])
        world = se3.compose_all(fs, rel)
        cands = [Candidate(world[i], comps, float(a), i) for i, a in enumerate(angles)]
    elif skill.task_type == "finite_effects":
        theta = finite_effect_angle(skill, T_start, T_goal)
        S_eff = np.array(skill.effect.screw)
        info["theta"] = theta
        T_man_end = T_start @ se3.se3_exp(S_eff, theta)
        S_body = se3.adjoint_many(C) @ S_eff  # the effect axis in each candidate's tool frame
        rel_func, sizes = _screw_paths(S_body * theta, s)
        cands = _place(T_start @ C_inv, rel_func, sizes, shared, angles)
    else:
        gd = goal_directed_frame(T_start, T_goal)
        T_man_end = T_goal
        fs = gd @ C_inv
        M = se3.inv_many(fs) @ (T_goal @ se3.inv(T_start) @ fs)  # each functional end in its start's frame
        rel_func, sizes = _screw_paths(se3.log6_many(M), s)
        ends = np.cumsum(sizes) - 1
        rel_func[ends] = M  # the path ends exactly where the manipulandum's goal puts the tool
        cands = _place(fs, rel_func, sizes, shared, angles)
    return ApplyResult(skill=skill, candidates=cands, T_world_man_end=T_man_end, info=info)


def trajectory_document(result: ApplyResult, index: int = 0) -> Trajectory:
    """Candidate ``index`` of an application as a document (see :meth:`ApplyResult.trajectory`)."""
    return result.trajectory(index)


__all__ = ["ApplyResult", "Candidate", "apply_skill", "finite_effect_angle", "to_document", "Pose"]

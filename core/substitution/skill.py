"""A learned skill made into the skill of a substitute tool and manipulandum (section 3.2.4).

The paper turns the equivalent source trajectory into the substitute's, pose by pose:
``T_subman_subtool = inv(T_srcman_subman) @ T_srcman_srctool @ T_srctool_subtool``. Every part of
a skill is a relative transform, so the same change of frames applied to the skill itself gives
the same trajectories from the unchanged applier (:func:`tooluse.core.tristar.apply_skill`):

* contact class: ``origin' = inv(A) @ origin @ M`` and ``axis' = Ad(inv(M)) @ axis``, with
  ``A = T_srctool_subtool`` and ``M = T_srcman_subman``;
* preparation, finishing (tool-frame transforms ``X``): ``inv(A) @ X @ A``; functional body
  screws: ``Ad(inv(A)) @ S``; the learned effect (manipulandum frame): ``Ad(inv(M)) @ S``.

Non-pose-based tasks scale with the manipulandum: ``s`` = the ratio of the substitute's size to the
source's; the functional part is scaled by ``s`` (as ``params.scale`` would) and the tool's contact
point is moved by ``s`` about the manipulandum's origin, and the substitute is aligned to the source
manipulandum scaled by ``s`` (a bowl twice as wide gets a stir twice as wide, around its own centre).
The size is the longest box side (the paper's rule), except between two containers (:data:`SCALE_RULE`,
docs/star2.md): there the functional part acts inside the cavity, so ``s`` is the ratio of the
cavities' inner radii above the floor (:meth:`~.cavity.Container.inner_radius`; a mug's handle or a
square box's diagonal is not the size of what is stirred), the alignment's translation puts the source's
cavity axis and floor on the substitute's (:func:`cavity_frame`: the stir about the substitute's own
axis), and the tool is set as far above the floor at its lowest as the source tool was
(:func:`lowest_point`: a substitute that reaches further past its contact area than the source, a
whisk's wires, does not plough into the floor). Infinite-effects manipulanda are not aligned (the goal decides):
``M`` is the identity, moved along the direction of motion when the substitute is larger or
smaller, so the tool still meets its back face ("shifted").
"""

from __future__ import annotations

import re
import time
from dataclasses import dataclass

import numpy as np
import trimesh

from .. import se3
from ..documents import ObjectRef, Pose, Skill
from ..errors import DocumentError
from ._geometry import DEFAULT, AlignSettings, contact_area, diagonal, oriented_box
from .align import Alignment, Cloud, align
from .cavity import Container, container
from .model import MAX_CONTACT_POINTS, AlignedPose, ObjectAlignment, Substitution

#: the goal-directed frame has z down; a manipulandum pushed face-on stands in it turned about x
T_GD_MAN = se3.transform_from(np.diag([1.0, -1.0, -1.0]))

#: the size a non-pose-based skill is scaled by (see the module docstring): ``"cavity"``, the cavities' inner
#: radii when both manipulanda are containers (else the longest sides), or ``"longest"``, the longest box
#: sides always (the paper's rule as written, section 3.2.4; before issue 14's stop 20)
SCALE_RULE = "cavity"


@dataclass
class SubstituteResult:
    """The substitute skill and what made it: the alignments (``None`` when not aligned), the
    clouds in their own frames, and the source contact areas (indices into the source clouds)."""

    skill: Skill
    tool: Alignment
    manipulandum: Alignment | None
    clouds: dict[str, Cloud]
    src_tool_contact: np.ndarray
    src_man_contact: np.ndarray
    T_srctool_subtool: np.ndarray
    T_srcman_subman: np.ndarray
    functional_scale: float
    source: Skill
    #: how the substitute manipulandum's frame was found when it came in a frame of its own (the
    #: ``tooluse eval --manipulandum`` path's record; None: given in the convention frame)
    manipulandum_frame: dict | None = None


def _chain(skill: Skill, step_m: float = 0.01, step_rad: float = 0.08) -> list[np.ndarray]:
    out = [np.eye(4)]
    for seg in skill.trajectory.functional:
        out.extend(se3.interpolate_screw(out[-1], np.array(seg.screw), seg.theta, step_m, step_rad, include_start=False))
    return out


def source_contact(skill: Skill, tool: Cloud, man: Cloud, settings: AlignSettings = DEFAULT) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Contact areas of the source tool and manipulandum (point indices) and ``T_man_tool`` where
    they first come within 3 mm of their closest approach: along the functional part for
    non-pose-based tasks (a knock touches at the end of the swing, a knife at the start of the
    cut), at its start otherwise (the contact pose). Manipulandum points are taken
    in the contact class's frame (goal-directed: :data:`T_GD_MAN`)."""
    T_man_fs = se3.inv(skill.contact.origin.matrix())
    rel = _chain(skill) if skill.task_type == "non_pose_based" else [np.eye(4)]
    man_pts = man.points
    if skill.contact.frame == "goal_directed":
        man_pts = man_pts @ T_GD_MAN[:3, :3].T
    from scipy.spatial import cKDTree

    tree = cKDTree(man_pts)
    sub = tool.points[:: max(1, len(tool.points) // 300)]
    Ts = [T_man_fs @ X for X in rel[:: max(1, len(rel) // 80)] + [rel[-1]]]
    d = np.array([tree.query(sub @ T[:3, :3].T + T[:3, 3])[0].min() for T in Ts])
    # the first pose within 3 mm of the closest approach: where the tool first touches (a knife
    # passing through the putty must not count its deepest pose)
    best_T = Ts[int(np.flatnonzero(d <= d.min() + 0.003)[0])]
    tool_in_man = tool.points @ best_T[:3, :3].T + best_T[:3, 3]
    size = min(diagonal(tool.points), diagonal(man.points))
    t_idx = contact_area(tool_in_man, man_pts, settings.contact_margin * size)
    m_idx = contact_area(man_pts, tool_in_man, settings.contact_margin * size)
    return t_idx, m_idx, best_T


def approach_direction(skill: Skill, point: np.ndarray) -> np.ndarray | None:
    """How ``point`` (source tool frame: the contact area's centre) moves into the contact, as a
    unit vector in the tool frame at the functional start: from the end of the preparation to the
    contact pose, or along the first functional segment when the two coincide; None if it does
    not move."""
    c = np.asarray(point, dtype=float)
    P1 = skill.trajectory.T_fs_prep_end.matrix()
    d = c - (P1[:3, :3] @ c + P1[:3, 3])
    if np.linalg.norm(d) < 1e-3 and skill.trajectory.functional:
        seg = skill.trajectory.functional[0]
        X = se3.se3_exp(np.array(seg.screw), min(float(seg.theta), 0.05 if np.linalg.norm(seg.screw[:3]) < 0.5 else 0.2))
        d = (X[:3, :3] @ c + X[:3, 3]) - c
    n = float(np.linalg.norm(d))
    return d / n if n >= 1e-3 else None


def _conj(X: np.ndarray, A: np.ndarray) -> np.ndarray:
    return se3.inv(A) @ X @ A


def _pose(T: np.ndarray) -> Pose:
    return Pose.from_matrix(T)


def _aligned(T: np.ndarray) -> AlignedPose:
    p, q = se3.pq_from_transform(T)
    return AlignedPose(position=p.tolist(), quaternion=q.tolist())


def _points(pts: np.ndarray) -> list[list[float]]:
    pts = pts[:: max(1, int(np.ceil(len(pts) / MAX_CONTACT_POINTS)))]
    return np.round(pts, 5).tolist()


def transform_skill(skill: Skill, A: np.ndarray, M: np.ndarray, scale: float = 1.0,
                    tool_contact: np.ndarray | None = None) -> Skill:
    """``skill`` in the frames of a substitute tool ``A = T_srctool_subtool`` and manipulandum
    ``M = T_srcman_subman`` (see the module docstring); ``scale`` (non-pose-based) scales the
    functional part and moves the tool's contact point ``tool_contact`` (source tool frame) by
    ``scale`` about the manipulandum's origin. The result has no hash and no substitution record."""
    cc = skill.contact
    origin, axis = cc.origin.matrix(), np.array(cc.axis, dtype=float)
    segs = []
    for seg in skill.trajectory.functional:
        S, th = np.array(seg.screw, dtype=float), float(seg.theta)
        if scale != 1.0:
            if np.linalg.norm(S[:3]) < 0.5:
                th *= scale
            else:
                S = np.concatenate([S[:3], S[3:] * scale])
        segs.append({"screw": (se3.adjoint(se3.inv(A)) @ S).tolist(), "theta": th})
    if scale != 1.0:
        c = np.zeros(3) if tool_contact is None else np.asarray(tool_contact, dtype=float)
        T_man_tool = se3.inv(origin)
        p_c = T_man_tool[:3, :3] @ c + T_man_tool[:3, 3]
        T_man_tool[:3, 3] = scale * p_c - T_man_tool[:3, :3] @ c
        origin = se3.inv(T_man_tool)
        if np.linalg.norm(axis[:3]) > 0.5:
            axis = np.concatenate([axis[:3], axis[3:] * scale])
    tpl = skill.trajectory
    new_tpl = tpl.model_copy(update={
        "T_fs_prep_start": _pose(_conj(tpl.T_fs_prep_start.matrix(), A)),
        "T_fs_prep_end": _pose(_conj(tpl.T_fs_prep_end.matrix(), A)),
        "T_fe_fin_end": _pose(_conj(tpl.T_fe_fin_end.matrix(), A)),
        "functional": [type(tpl.functional[0])(**s) for s in segs] if segs else [],
    })
    new_cc = cc.model_copy(update={"origin": _pose(se3.inv(A) @ origin @ M),
                                   "axis": (se3.adjoint(se3.inv(M)) @ axis).tolist()})
    update = {"trajectory": new_tpl, "contact": new_cc, "content_hash": None}
    if skill.effect is not None:
        S = se3.adjoint(se3.inv(M)) @ np.array(skill.effect.screw)
        update["effect"] = skill.effect.model_copy(update={"screw": S.tolist()})
    aff = skill.affordances
    if aff.frame == "manipulandum":
        axes = [a.model_copy(update={"screw": (se3.adjoint(se3.inv(M)) @ np.array(a.screw)).tolist()}) for a in aff.axes]
        update["affordances"] = aff.model_copy(update={"axes": axes})
    return skill.model_copy(update=update)


def _push_shift(src_man: Cloud, sub_man: Cloud) -> np.ndarray:
    """``M`` for an infinite-effects substitute: the tool moved back by the difference of the back
    faces along the motion, and up or down by the difference of the origins' heights."""
    a = src_man.points @ T_GD_MAN[:3, :3].T
    b = sub_man.points @ T_GD_MAN[:3, :3].T
    dx = float(-b[:, 0].min() + a[:, 0].min())
    dz = float(b[:, 2].max() - a[:, 2].max())
    return se3.transform_from(p=[dx, 0.0, -dz])


def _horizontal(skill: Skill) -> bool:
    """True when the learned motions of the manipulandum are horizontal translations (a push),
    where moving the contact along the motion keeps the tool on the substitute's back face."""
    aff = skill.affordances
    screws = [np.array(a.screw) for a in aff.axes] + [np.array(s) for s in aff.span]
    return all(np.linalg.norm(S[:3]) > 0.5 or abs(S[5]) < 0.3 for S in screws)


def containers(src_man: trimesh.Trimesh | Cloud, sub_man: trimesh.Trimesh) -> tuple[Container, Container] | None:
    """The insides of the source and substitute manipulanda (each in its convention frame, z up) when both
    are containers under :data:`SCALE_RULE` ``"cavity"``; None otherwise (a scanned source comes as a
    cloud, which has no surface to measure the inside of)."""
    if SCALE_RULE != "cavity" or not isinstance(src_man, trimesh.Trimesh):
        return None
    a, b = container(src_man), container(sub_man)
    return (a, b) if a.has_inside and b.has_inside and a.inner_radius() > 0.0 else None


def cavity_frame(M: np.ndarray, src: Container, sub: Container, scale: float) -> np.ndarray:
    """``M = T_srcman_subman`` with its rotation kept and its translation set so that the substitute's
    cavity axis at its floor lands on the source's scaled by ``scale`` (the point the source's stir
    circles above): ``M @ [sub.centre, sub.floor] == scale * [src.centre, src.floor]``."""
    p_src = scale * np.r_[src.centre, src.floor]
    p_sub = np.r_[sub.centre, sub.floor]
    out = np.array(M, dtype=float)
    out[:3, 3] = p_src - out[:3, :3] @ p_sub
    return out


def functional_scale(src_man: np.ndarray, sub_man: np.ndarray, boxes: tuple[Container, Container] | None = None) -> float:
    """``s`` of a non-pose-based skill (see the module docstring): the ratio of the substitute's inner radius to
    the source's when both are containers (``boxes``, from :func:`containers`), else of the longest sides of the
    manipulanda's minimum-volume boxes (points (N, 3) of each)."""
    if boxes is not None:
        return float(boxes[1].inner_radius() / boxes[0].inner_radius())
    longest = [oriented_box(P, "min_volume")[1][0] for P in (sub_man, src_man)]
    return float(longest[0] / longest[1])


def _extreme_points(obj: trimesh.Trimesh | Cloud) -> np.ndarray:
    """The points a tool's lowest point is among: a mesh's vertices (a linear height is least at one), a
    cloud's points."""
    return np.asarray(obj.vertices if isinstance(obj, trimesh.Trimesh) else obj.points, dtype=float)


def lowest_point(skill: Skill, points: np.ndarray) -> float:
    """The lowest height (m; the manipulandum frame's z) that ``points`` (K, 3; the skill's tool frame)
    reach over the skill's functional part, from its contact origin. The contact class turns about the
    vertical for a stir, which leaves heights alone."""
    T_man_fs = se3.inv(skill.contact.origin.matrix())
    P = np.asarray(points, dtype=float)
    return float(min((P @ T[2, :3] + T[2, 3]).min() for T in (T_man_fs @ X for X in _chain(skill))))


def clearance_lift(skill: Skill, new: Skill, src_tool: trimesh.Trimesh | Cloud, sub_tool: trimesh.Trimesh | Cloud,
                   boxes: tuple[Container, Container]) -> float:
    """How far (m, up the substitute's z) to raise the substitute skill ``new`` so that the substitute tool's
    lowest point over the functional part is as far above the substitute's floor as the source tool's is
    above the source's (``skill``; ``boxes``: the source's and the substitute's insides)."""
    gap = lowest_point(skill, _extreme_points(src_tool)) - boxes[0].floor
    return float(boxes[1].floor + gap - lowest_point(new, _extreme_points(sub_tool)))


def _name(ref: ObjectRef | str) -> ObjectRef:
    return ref if isinstance(ref, ObjectRef) else ObjectRef(name=ref)


def substitute_skill(skill: Skill, src_tool: trimesh.Trimesh | Cloud, sub_tool: trimesh.Trimesh | Cloud,
                     src_man: trimesh.Trimesh | Cloud | None = None, sub_man: trimesh.Trimesh | None = None,
                     sub_tool_ref: ObjectRef | str = "substitute-tool", sub_man_ref: ObjectRef | str | None = None,
                     settings: AlignSettings = DEFAULT, seed: int = 0,
                     held: tuple[np.ndarray, np.ndarray] | None = None) -> SubstituteResult:
    """The skill of a substitute tool (a mesh, or a :class:`Cloud` from a depth view) and,
    optionally, a substitute manipulandum; the source tool and manipulandum (meshes, or clouds from
    a scan) are in the frames the skill was learned in; ``src_man`` is needed to find the contact
    areas. ``held``: where each tool is held (the source's and the substitute's points under the
    flange, each in its own frame; e.g. ``inv(T_flange_tool)[:3, 3]`` of a grasp) turns on the
    grasp cue of the tool's alignment (:func:`~.align.held_rule`)."""
    t0 = time.perf_counter()
    if settings.seed_free:  # deterministic given the meshes (AlignSettings.seed_free)
        seed = 0
    if src_man is None:
        raise DocumentError("the source manipulandum's mesh is needed to find the contact areas", skill=skill.name)
    clouds = {"src_tool": src_tool if isinstance(src_tool, Cloud) else Cloud.from_mesh(src_tool, settings, seed),
              "src_man": src_man if isinstance(src_man, Cloud) else Cloud.from_mesh(src_man, settings, seed, segmented=False)}
    partial = isinstance(sub_tool, Cloud)
    clouds["sub_tool"] = sub_tool if partial else Cloud.from_mesh(sub_tool, settings, seed + 1)
    t_idx, m_idx, T_man_tool = source_contact(skill, clouds["src_tool"], clouds["src_man"], settings)
    c_tool = clouds["src_tool"].points[t_idx].mean(axis=0)
    approach = approach_direction(skill, c_tool)
    # towards the manipulandum at the contact: against the mean outward normal of its contact area
    R_man = T_GD_MAN[:3, :3] if skill.contact.frame == "goal_directed" else np.eye(3)
    n_man = se3.inv(T_man_tool)[:3, :3] @ R_man @ clouds["src_man"].normals[m_idx].mean(axis=0)
    toward = -n_man / np.linalg.norm(n_man) if np.linalg.norm(n_man) > 0.3 else None
    tool_al = align(clouds["src_tool"], clouds["sub_tool"], t_idx, settings, seed, approach=approach, toward=toward, held=held)
    A = tool_al.T_src_sub
    M, scale, man_al, boxes = np.eye(4), 1.0, None, None
    man_ref = _name(sub_man_ref) if sub_man_ref is not None else skill.manipulandum
    method = "identity"
    if sub_man is not None:
        clouds["sub_man"] = Cloud.from_mesh(sub_man, settings, seed + 2, segmented=False)
        if skill.task_type == "infinite_effects":
            M = _push_shift(clouds["src_man"], clouds["sub_man"]) if _horizontal(skill) else np.eye(4)
            method = "shifted" if np.linalg.norm(M[:3, 3]) > 1e-4 else "identity"
        else:
            boxes = containers(src_man, sub_man) if skill.task_type == "non_pose_based" else None
            if skill.task_type == "non_pose_based":
                scale = functional_scale(clouds["src_man"].points, clouds["sub_man"].points, boxes)
            src_scaled = Cloud(clouds["src_man"].points * scale, clouds["src_man"].normals)
            man_al = align(src_scaled, clouds["sub_man"], m_idx, settings, seed, upright=True)
            M, method = man_al.T_src_sub, "three_step"
            if boxes is not None:
                M = cavity_frame(M, *boxes, scale)
    new = transform_skill(skill, A, M, scale, c_tool)
    if sub_man is not None and boxes is not None:  # the tool as far above the floor as the source's
        M = M @ se3.transform_from(p=[0.0, 0.0, -clearance_lift(skill, new, src_tool, sub_tool, boxes)])
        new = transform_skill(skill, A, M, scale, c_tool)
    tool_ref = _name(sub_tool_ref)
    sub_rec = Substitution(
        source_skill=f"{skill.name}@{skill.version}", source_hash=skill.content_hash,
        tool=ObjectAlignment(name=tool_ref.name, mesh=tool_ref.mesh, source=skill.tool.name, method="three_step",
                             step=tool_al.step, T_src_sub=_aligned(A), score_m=float(tool_al.score),
                             scale=tool_al.scale, contact_area=_points(clouds["sub_tool"].points[tool_al.sub_contact]),
                             from_partial_view=partial),
        manipulandum=ObjectAlignment(name=man_ref.name, mesh=man_ref.mesh, source=skill.manipulandum.name, method=method,
                                     step=man_al.step if man_al else None, T_src_sub=_aligned(M),
                                     score_m=float(man_al.score) if man_al else None, scale=man_al.scale if man_al else 1.0,
                                     contact_area=_points(clouds["sub_man"].points[man_al.sub_contact]) if man_al else []),
        functional_scale=scale, time_s=round(time.perf_counter() - t0, 3))
    tag = re.sub(r"[^A-Za-z0-9_.\-]+", "-", tool_ref.name)[:40].strip("-") or "sub"
    new = new.model_copy(update={
        "tool": tool_ref, "manipulandum": man_ref, "version": f"{skill.version}+{tag}"[:64],
        "provenance": skill.provenance.model_copy(update={"tool": tool_ref.name, "manipulandum": man_ref.name}),
        "substitution": sub_rec})
    return SubstituteResult(new.with_hash(), tool_al, man_al, clouds, t_idx, m_idx, A, M, scale, skill)


__all__ = ["SCALE_RULE", "SubstituteResult", "T_GD_MAN", "approach_direction", "cavity_frame", "clearance_lift", "containers", "functional_scale",
           "lowest_point",
           "source_contact", "substitute_skill", "transform_skill"]

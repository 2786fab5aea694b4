"""Where a novel tool's working part is: aligning it to the source tool of a learned skill.

The handover needs two things from object substitution (Star 2): ``T_srctool_subtool``, the novel
tool's frame in the source tool's frame when it is used the same way, and the novel tool's
contact area (points in its own frame). :func:`align_tool` is the one entry point; it returns a
:class:`ToolAlignment` whose ``method`` says which implementation produced it.

By default it is Star 2's three-step alignment (``tooluse.core.substitution.substitute_skill``:
segmentation, global and local steps, choice), :data:`STAR2`. The source contact area it uses is
its own (``source_contact``), found from the source tool and manipulandum meshes.

A STAND-IN, :func:`principal_axis_alignment`, written before Star 2 landed, is kept for
comparison (``method="stand-in"``); it is never the default. Both tools'
minimum bounding boxes are matched axis to axis (longest to longest), the four proper sign
choices are scored by how well the points agree once the boxes are stretched to the same size,
and the best one is kept; the source's contact area is carried over through the stretched boxes.
It is Star 2's global step without its ICP and without the local (functional part) step, so it
is cruder than Star 2 and is labelled ``"stand-in: principal axes"`` wherever it is used.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from tooluse.core import se3
from tooluse.core.documents import Skill

__all__ = ["ToolAlignment", "align_tool", "principal_axis_alignment", "star2_alignment", "placed_hypotheses", "oriented_box", "STAND_IN",
           "STAR2", "METHODS", "refine_roll", "lay_flat", "seat_tip"]

STAND_IN = "stand-in: principal axes"
STAR2 = "star2: three-step"
#: points sampled on each tool
SAMPLES = 2000
#: the substitute's contact area: its points within this share of its diagonal of a carried-over point
CONTACT_RADIUS = 0.03


@dataclass
class ToolAlignment:
    """``T_srctool_subtool`` (4, 4), the substitute's contact area ``contact_points`` (K, 3, its own
    frame), the ``score`` of the match (m, mean nearest-point distance after stretching; lower is
    better) and the ``method`` that produced it."""

    T_srctool_subtool: np.ndarray
    contact_points: np.ndarray
    score: float
    method: str


def oriented_box(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The minimum-volume box of ``points`` (N, 3): ``T_obj_box`` (4, 4), axes sorted longest first
    (a right-handed frame), and its full extents (3,) in that order."""
    to_origin, ext = trimesh.bounds.oriented_bounds(np.asarray(points, dtype=float))
    T = np.linalg.inv(to_origin)
    order = np.argsort(-np.asarray(ext), kind="stable")
    R = T[:3, :3][:, order]
    if np.linalg.det(R) < 0:
        R[:, 2] = -R[:, 2]
    return se3.transform_from(R, T[:3, 3]), np.asarray(ext, dtype=float)[order]


def _flips() -> list[np.ndarray]:
    return [np.diag(s) for s in ((1, 1, 1), (-1, -1, 1), (-1, 1, -1), (1, -1, -1))]


def _in(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Points (N, 3) in the frame of ``T`` (given in the points' frame)."""
    Ti = se3.inv(T)
    return pts @ Ti[:3, :3].T + Ti[:3, 3]


def principal_axis_alignment(source_mesh: trimesh.Trimesh, source_contact: np.ndarray, tool_mesh: trimesh.Trimesh,
                             seed: int = 0) -> ToolAlignment:
    """STAND-IN alignment by minimum bounding boxes (see the module docstring).

    ``source_contact`` (K, 3) is the source tool's contact area in its frame. Returns the
    substitute's pose in the source tool's frame with the two contact areas' centres made to
    coincide, and the substitute's contact area.
    """
    src, _ = trimesh.sample.sample_surface(source_mesh, SAMPLES, seed=seed)
    sub, _ = trimesh.sample.sample_surface(tool_mesh, SAMPLES, seed=seed + 1)
    src, sub = np.asarray(src), np.asarray(sub)
    B_src, e_src = oriented_box(src)
    B_sub, e_sub = oriented_box(sub)
    e_src, e_sub = np.maximum(e_src, 1e-4), np.maximum(e_sub, 1e-4)
    src_n = _in(B_src, src) / e_src  # unit boxes
    tree = cKDTree(src_n)
    best = None
    for F in _flips():
        sub_n = (_in(B_sub, sub) @ F.T) / e_sub
        d1 = tree.query(sub_n)[0].mean()
        d2 = cKDTree(sub_n).query(src_n)[0].mean()
        score = 0.5 * (d1 + d2) * float(np.linalg.norm(e_src))
        if best is None or score < best[0]:
            best = (score, F)
    score, F = best
    # the source contact area carried into the substitute's frame through the stretched boxes
    c_box = _in(B_src, np.asarray(source_contact, dtype=float)) / e_src * e_sub
    c_sub = (c_box @ F) @ B_sub[:3, :3].T + B_sub[:3, 3]
    radius = CONTACT_RADIUS * float(np.linalg.norm(e_sub))
    near = cKDTree(c_sub).query(sub)[0] <= radius
    contact = sub[near] if near.any() else c_sub
    R = B_src[:3, :3] @ F @ B_sub[:3, :3].T
    centre_src = np.asarray(source_contact).mean(axis=0)
    t = centre_src - R @ contact.mean(axis=0)
    return ToolAlignment(se3.transform_from(R, t), contact, float(score), STAND_IN)


def star2_alignment(skill: Skill, source_mesh: trimesh.Trimesh, man_mesh: trimesh.Trimesh,
                    tool_mesh: trimesh.Trimesh, seed: int = 0) -> ToolAlignment:
    """Star 2's three-step alignment of ``tool_mesh`` to the skill's source tool (the manipulandum
    is not substituted here: the caller places the skill's manipulandum frame)."""
    from tooluse.core.substitution import substitute_skill

    res = substitute_skill(skill, source_mesh, tool_mesh, src_man=man_mesh, seed=seed)
    pts = res.clouds["sub_tool"].points[res.tool.sub_contact]
    return ToolAlignment(res.T_srctool_subtool.copy(), np.asarray(pts, dtype=float), float(res.tool.score),
                         f"{STAR2} ({res.tool.step} step)")


def placed_hypotheses(skill: Skill, source_mesh: trimesh.Trimesh, man_mesh: trimesh.Trimesh,
                      tool_mesh: trimesh.Trimesh) -> tuple[np.ndarray, np.ndarray, list[tuple]]:
    """Every box-to-box hypothesis of Star 2's global step aligning ``tool_mesh`` to the skill's source
    tool ``source_mesh`` (learned on ``man_mesh``), best box score first, each placed as the alignment
    places its choice (:func:`tooluse.core.substitution.align.placed`): ``(source contact points (K, 3,
    source tool frame), the substitute's cloud points (M, 3, its own frame), [(candidate,
    T_srctool_subtool (4, 4))])``; a candidate's ``contact`` indexes the cloud points. Deterministic given
    the meshes (seed 0, as Star 2's ``seed_free``)."""
    from tooluse.core.substitution import DEFAULT, Cloud, source_contact
    from tooluse.core.substitution.align import global_hypotheses, placed

    src = Cloud.from_mesh(source_mesh, DEFAULT, 0)
    man = Cloud.from_mesh(man_mesh, DEFAULT, 0, segmented=False)
    sub = Cloud.from_mesh(tool_mesh, DEFAULT, 1)
    t_idx, _, _ = source_contact(skill, src, man, DEFAULT)
    contact = np.asarray(src.points[t_idx], dtype=float)
    centre = contact.mean(axis=0)
    return contact, np.asarray(sub.points, dtype=float), [(c, placed(c, centre))
                                                          for c in global_hypotheses(src, sub, t_idx, DEFAULT, 0)]


#: the working end's cross-section: surface samples this far (m) back from the contact area's far end
END_DEPTH_M = 0.005
#: a cross-section has a direction when its principal second moments differ by this factor
FLAT_RATIO = 4.0
#: the roll refinement corrects at most this (rad), unless the roll is free (:data:`FREE_ROLL_M`)
MAX_ROLL_RAD = np.deg2rad(30.0)
#: the roll is free when the tool's surface samples, turned by it about the primary axis, lie on
#: average within this (m) of its surface: the turn moves only the working end (a round screwdriver
#: with a flat blade), so the shape did not set the roll and any turn that matches the ends is taken
#: (issue 14: another sampling left the screwdriver 48 degrees off, past :data:`MAX_ROLL_RAD`)
FREE_ROLL_M = 0.0005


def roll_moves(tool_mesh: trimesh.Trimesh, angle: float, n: int = 1000) -> float:
    """How far (m, mean) the tool's surface samples move off its surface when turned by ``angle`` (rad)
    about its primary axis through its box centre: near zero for a tool round about its axis."""
    from .configure import primary_axis

    T_tool_box, _ = primary_axis(tool_mesh)
    pts = np.asarray(trimesh.sample.sample_surface(tool_mesh, n, seed=5)[0])
    T = T_tool_box @ se3.transform_from(se3.so3_exp([angle, 0.0, 0.0])) @ se3.inv(T_tool_box)
    return float(np.mean(tool_mesh.nearest.on_surface(pts @ T[:3, :3].T + T[:3, 3])[1]))


def _end_direction(mesh: trimesh.Trimesh, T: np.ndarray, contact: np.ndarray, p0: np.ndarray, axis: np.ndarray,
                   basis: np.ndarray) -> float | None:
    """The principal direction (rad, in ``basis`` (2, 3) across ``axis``) of the cross-section of
    ``mesh`` placed by ``T`` (4, 4) within :data:`END_DEPTH_M` of the far end of ``contact`` along
    ``axis``; None if round. The section's second moment is the exact one of the surface's triangles
    there (the mesh clipped to the window), not of random samples: fifty samples of a 5.5 x 1 mm blade
    put its direction a few degrees off, differently for each draw."""
    t_far = float(((contact - p0) @ axis).max())
    lo, hi = t_far - END_DEPTH_M, t_far + 1e-3
    v, f = np.asarray(mesh.vertices, dtype=float) @ T[:3, :3].T + T[:3, 3], np.asarray(mesh.faces)
    for n, o in ((axis, p0 + lo * axis), (-axis, p0 + hi * axis)):   # keep the side of each plane inside the window
        if len(f) == 0:
            return None
        v, f = trimesh.intersections.slice_faces_plane(v, f, n, o)[:2]
    tri = np.asarray(v, dtype=float)[np.asarray(f, dtype=int)] if len(f) else np.zeros((0, 3, 3))
    if len(tri) < 2:
        return None
    from tooluse.core.substitution import surface_moments

    _, M3, a = surface_moments(tri)
    M = basis @ M3 @ basis.T * a.sum()   # the section's second moment in the plane across the axis
    w, V = np.linalg.eigh(M)
    if w[1] < FLAT_RATIO * max(w[0], 1e-18):
        return None
    return float(np.arctan2(V[1, 1], V[0, 1]))


def refine_roll(al: ToolAlignment, source_mesh: trimesh.Trimesh, source_contact: np.ndarray,
                tool_mesh: trimesh.Trimesh) -> ToolAlignment:
    """Turn the aligned tool about its own primary axis so that its working end's flat cross-section
    (a screwdriver's blade) lies along the source's: for a tool nearly round along its length the
    global alignment leaves this roll to chance, and a blade 13 degrees off a 1.2 mm slot cannot
    enter it. Both ends' cross-sections (the surface's triangles within :data:`END_DEPTH_M` of the contact
    area's far end) must be flat (:data:`FLAT_RATIO`); the smaller of the two turns matching their
    principal directions is applied if within :data:`MAX_ROLL_RAD`, or if the roll is free (the turn
    moves the tool's surface off itself by less than :data:`FREE_ROLL_M` on average: the shape did not
    set it); otherwise ``al`` is returned."""
    from .configure import primary_axis

    A = al.T_srctool_subtool
    T_tool_box, _ = primary_axis(tool_mesh)
    axis = A[:3, :3] @ T_tool_box[:3, 0]
    p0 = A[:3, :3] @ T_tool_box[:3, 3] + A[:3, 3]
    c_sub = al.contact_points @ A[:3, :3].T + A[:3, 3]
    if (c_sub.mean(axis=0) - p0) @ axis < 0:
        axis = -axis
    u = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    basis = np.array([u, np.cross(axis, u)])
    a_src = _end_direction(source_mesh, np.eye(4), np.asarray(source_contact, dtype=float), p0, axis, basis)
    a_sub = _end_direction(tool_mesh, A, c_sub, p0, axis, basis)
    if a_src is None or a_sub is None:
        return al
    d = (a_src - a_sub + np.pi / 2) % np.pi - np.pi / 2   # a direction is a line: modulo a half turn
    if abs(d) < 1e-4 or (abs(d) > MAX_ROLL_RAD and roll_moves(tool_mesh, d) > FREE_ROLL_M):
        return al
    T_turn = se3.transform_from(p=p0) @ se3.transform_from(se3.so3_exp(axis * d)) @ se3.transform_from(p=-p0)
    return ToolAlignment(T_turn @ A, al.contact_points, al.score, f"{al.method}, roll refined {np.degrees(d):+.1f} deg")


#: a source contact area is a flat face when its points' spread in their best plane (the smaller
#: in-plane sd, m) is at least :data:`FACE_SPREAD_M` and their thickness across it (sd) at most
#: :data:`FACE_FLATNESS` of that (the area takes points a few mm deep: a hammer's face 0.21, a rake's
#: bar 0.14; a spoon's tip 0.95, a knife's edge 0.39, a screwdriver's blade 0.65)
FACE_SPREAD_M = 0.003
FACE_FLATNESS = 0.3
#: laying the contact area flat turns the tool by at most this (rad)
MAX_TILT_RAD = np.deg2rad(15.0)
#: the tilt grid (per in-plane axis, from -MAX_TILT_RAD to +MAX_TILT_RAD)
TILT_STEPS = 121
#: the slices along the tool's axis in which the contact area's outermost point is taken (m)
SLICE_M = 0.005


def _face_normal(source_mesh: trimesh.Trimesh, source_contact: np.ndarray) -> tuple[np.ndarray, float] | None:
    """The outward normal (3,) of the source's contact area and its outermost level along it (m),
    if the area is a flat face (:data:`FACE_SPREAD_M`, :data:`FACE_FLATNESS`); else None."""
    c = np.asarray(source_contact, dtype=float)
    if len(c) < 10:
        return None
    w, V = np.linalg.eigh(np.cov((c - c.mean(axis=0)).T))
    sd = np.sqrt(np.maximum(w, 0.0))
    if sd[1] < FACE_SPREAD_M or sd[0] > FACE_FLATNESS * sd[1]:
        return None
    n = V[:, 0]
    if (c.mean(axis=0) - source_mesh.center_mass) @ n < 0:   # outward: away from the tool's body
        n = -n
    return n, float((c @ n).max())


def lay_flat(al: ToolAlignment, source_mesh: trimesh.Trimesh, source_contact: np.ndarray,
             tool_mesh: trimesh.Trimesh) -> ToolAlignment:
    """Lay the aligned tool's contact area flat on the source's, where the source's is a flat face
    (a hammer's striking face, a rake's bar; :func:`_face_normal`): the tilt of the tool's primary
    axis against the face (about the axis across both, through the contact area's centre, within
    :data:`MAX_TILT_RAD`; the roll about the tool's own axis is :func:`refine_roll`'s) that makes the
    contact area's outermost line (its highest point across the face in each :data:`SLICE_M` slice
    along the axis) most even, then the shift along the face's normal that puts the
    area's outermost point on the face's level. Star 2's global step leaves a round tool's side
    tilted (the screwdriver knocking: 8.8 degrees, the butt's edge meets the bell before the side
    does and the strike is spent on it); where nothing is to be done ``al`` is returned."""
    from .configure import primary_axis

    face = _face_normal(source_mesh, source_contact)
    if face is None:
        return al
    n, level = face
    A = al.T_srctool_subtool
    axis = A[:3, :3] @ primary_axis(tool_mesh)[0][:3, 0]
    across = np.cross(n, axis)
    if np.linalg.norm(across) < 0.2:   # the tool's axis along the face's normal: no tilt to lay flat
        return al
    across /= np.linalg.norm(across)
    c = al.contact_points @ A[:3, :3].T + A[:3, 3]
    centre = c.mean(axis=0)
    # the area's outermost line along the tool's axis: the highest point (along n) in each slice
    s_ax = (c - centre) @ axis
    bins = np.floor((s_ax - s_ax.min()) / SLICE_M).astype(int)
    full = [b for b in np.unique(bins) if np.count_nonzero(bins == b) >= 3]
    if len(full) < 3:
        return al

    def unevenness(a: float) -> float:
        d = (c - centre) @ se3.so3_exp(a * across).T @ n
        return float(np.ptp([d[bins == b].max() for b in full]))

    _, a = min(((round(unevenness(a), 6), abs(a), a) for a in np.linspace(-MAX_TILT_RAD, MAX_TILT_RAD, TILT_STEPS)))[::2]
    if abs(a) >= MAX_TILT_RAD - 1e-9:   # no tilt in the range lays it flat: not a case of a tilted side
        return al
    R = se3.so3_exp(a * across)
    c2 = (c - centre) @ R.T + centre
    shift = (level - float((c2 @ n).max())) * n
    if abs(a) < 1e-6 and np.linalg.norm(shift) < 1e-4:
        return al
    T = se3.transform_from(p=centre + shift) @ se3.transform_from(R) @ se3.transform_from(p=-centre)
    return ToolAlignment(T @ A, al.contact_points, al.score,
                         f"{al.method}, laid flat {np.degrees(a):+.1f} deg, {1000 * float(shift @ n):+.1f} mm")


#: a source contact area is the tool's tip when it ends within :data:`TIP_END_TOL_M` of the source tool's
#: far end along the substitute's primary axis and spans at most :data:`TIP_LENGTH_M` along it (a
#: screwdriver's blade 7.5 mm, a spatula's end 6 mm; a spoon pushing with its side 44 mm, a hammer's face
#: seen along a screwdriver's axis 25 mm, a knife's edge ends 55 mm short of its point)
TIP_LENGTH_M = 0.01
TIP_END_TOL_M = 0.001


def seat_tip(al: ToolAlignment, source_mesh: trimesh.Trimesh, source_contact: np.ndarray,
             tool_mesh: trimesh.Trimesh) -> ToolAlignment:
    """Shift the aligned tool along its primary axis so that its tip (its furthest surface point along
    the axis, towards the contact area) lies where the source tool's does, where the source's contact
    area is its tip (:data:`TIP_LENGTH_M`, :data:`TIP_END_TOL_M`): the skill's contact pose puts the
    source's tip on the manipulandum (the screwdriver's at the slot's bottom), and Star 2's contact
    match leaves the substitute's 0.83 mm longer, which the arm then drives into the slot's bottom
    (measured on the receiver: 380 N at the 90th percentile, the hand's grip slips 1.6 mm and 2.5
    degrees and the blade walks out of the slot). Otherwise ``al`` is returned."""
    from .configure import primary_axis

    A = al.T_srctool_subtool
    axis = A[:3, :3] @ primary_axis(tool_mesh)[0][:3, 0]
    c_sub = al.contact_points @ A[:3, :3].T + A[:3, 3]
    sub = np.asarray(tool_mesh.vertices) @ A[:3, :3].T + A[:3, 3]
    if (c_sub.mean(axis=0) - sub.mean(axis=0)) @ axis < 0:
        axis = -axis
    c_src = np.asarray(source_contact, dtype=float) @ axis
    end_src = float((np.asarray(source_mesh.vertices) @ axis).max())
    if len(c_src) == 0 or end_src - c_src.max() > TIP_END_TOL_M or np.ptp(c_src) > TIP_LENGTH_M:
        return al
    d = end_src - float((sub @ axis).max())
    if abs(d) < 1e-6:
        return al
    return ToolAlignment(se3.transform_from(p=d * axis) @ A, al.contact_points, al.score,
                         f"{al.method}, tip seated {1000 * d:+.2f} mm")


METHODS = ("star2", "stand-in")


def align_tool(skill: Skill, source_mesh: trimesh.Trimesh, source_contact: np.ndarray, man_mesh: trimesh.Trimesh,
               tool_mesh: trimesh.Trimesh, method: str = "star2", seed: int = 0) -> ToolAlignment:
    """``T_srctool_subtool`` and the contact area of ``tool_mesh`` for ``skill``, learned with
    ``source_mesh`` on ``man_mesh`` (``source_contact`` (K, 3): the source's contact area, used by
    the stand-in). ``method`` is ``"star2"`` (default) or ``"stand-in"`` (see the module docstring);
    either is followed by :func:`refine_roll`, :func:`lay_flat` and :func:`seat_tip`."""
    if method == "star2":
        al = star2_alignment(skill, source_mesh, man_mesh, tool_mesh, seed)
    elif method == "stand-in":
        al = principal_axis_alignment(source_mesh, source_contact, tool_mesh, seed)
    else:
        raise ValueError(f"alignment method: expected one of {', '.join(METHODS)}, got {method!r}")
    al = lay_flat(refine_roll(al, source_mesh, source_contact, tool_mesh), source_mesh, source_contact, tool_mesh)
    return seat_tip(al, source_mesh, source_contact, tool_mesh)

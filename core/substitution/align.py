"""The three-step alignment of a substitute object to a source object (section 3.2.4).

Inputs are :class:`Cloud` s: surface points in the object's own frame, their normals and,
when the object was segmented, the segment of each point. ``src_contact`` indexes the source
points of its contact area (where it touches the other object in the learned contact pose).

1. **Global**: both clouds in their boxes (axes sorted longest first; ``global_box``: principal
   axes, or the minimum-volume box for near-isotropic shapes); for each of the 24 ways to lay the
   substitute's box axes onto the source's, the substitute is rescaled disproportionally so the
   boxes match and scored by the symmetric mean nearest-point distance, centres aligned; the best
   is kept (near-ties within ``global_tie`` may be decided by the contact fit, off by default).
   The substitute's contact area is what lies near the source's; the segment holding most of it
   is the action part (when no segment holds ``segment_share`` of it, the contact area itself is:
   the method does not rely on the segmentation being right).
2. **Local**: the two action parts, the substitute's rescaled proportionally (ratio of box
   diagonals), are laid box onto box (``local_box``: minimum-volume boxes) in the 24 ways; the
   best ``icp_starts`` are registered with point-to-plane ICP (open3d); the best result wins,
   near-ties going to the orientation closest to step 1's (so a symmetric action part keeps the
   global orientation).
3. **Choice**: of the two candidates, the one whose contact area fits the source's better
   (symmetric mean nearest-point distance between the contact areas and the other object).

The local candidate must score ``local_margin`` (0.9) times the global one or better (on a tie
the whole shape decides). The result's rigid ``T_src_sub`` (4, 4) takes the rotation of the
chosen candidate and puts the substitute's point that the (scaled) map sends to the centre of the
source's contact area on that centre; then, given the direction towards the other object
(``toward``), it moves the substitute along it until its surface facing that object is where the
source's is (a larger substitute would otherwise reach past the contact).

Beyond the paper, for tools with a cavity (a scoop, a mug; :mod:`.cavity`) and a skill whose
contact area moves into the contact (``approach``): orientations whose opening faces the approach
less than the source's does are not considered in either step (shape alone lays a mug standing
as readily as lying), and the result is moved forwards along the approach, within the contact
surface, until the cavity's rim reaches at least as far ahead of the contact as the source's.
``global_box="both"`` (the default) takes the best orientation of the principal-axes boxes and
of the minimum-volume boxes and keeps the one whose contact area fits better (a mug's handle
tilts its principal axes by 9 degrees; its minimum box follows the cup).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from ..errors import DocumentError
from ..optional import open3d
from ._geometry import DEFAULT, AlignSettings, box_rotations, canonical_axes, canonical_mesh, diagonal, mean_nearest, oriented_box, prepare, sample, similarity, spacing
from .cavity import Cavity, cavity
from .segment import Segmentation, segment

_ROTATIONS = box_rotations()


@dataclass
class Cloud:
    """A surface point cloud in the object's frame: points (N, 3), normals (N, 3), segment labels
    (N,) or None, and the segmentation it came from (if any)."""

    points: np.ndarray
    normals: np.ndarray
    labels: np.ndarray | None = None
    segmentation: Segmentation | None = None
    #: where the object's cavity opens (from its mesh); None for clouds without a mesh
    cavity: Cavity | None = None
    #: ``T_obj_can`` (4, 4) of the mesh's canonical frame the cloud was computed in
    #: (``AlignSettings.canonical_clouds``; :func:`~._geometry.canonical_mesh`), else None
    T_obj_can: np.ndarray | None = None

    @classmethod
    def from_mesh(cls, mesh: trimesh.Trimesh, settings: AlignSettings = DEFAULT, seed: int = 0,
                  segmented: bool = True) -> "Cloud":
        """Points spread over ``mesh`` with face normals and (``segmented``) SDF segment labels."""
        T = np.eye(4)
        if settings.canonical_clouds:  # the same cloud whatever frame the mesh came in
            mesh, T = canonical_mesh(mesh)
        m = prepare(mesh, settings)
        seg = segment(m, settings, seed, prepared=True) if segmented else None
        pts, faces = sample(m, settings.points, seed)
        cav = cavity(m, seed=seed)
        R, c = T[:3, :3], T[:3, 3]
        if seg is not None and settings.canonical_clouds:
            seg.mesh = seg.mesh.copy().apply_transform(T)
        return cls(pts @ R.T + c, m.face_normals[faces] @ R.T, seg.labels[faces] if seg is not None else None, seg,
                   Cavity(cav.share, R @ cav.opening, cav.openness), T if settings.canonical_clouds else None)

    @classmethod
    def from_points(cls, points: np.ndarray, normals: np.ndarray | None = None, viewpoint: np.ndarray | None = None) -> "Cloud":
        """A cloud from points alone (a depth view); normals estimated by open3d and turned towards
        ``viewpoint`` (object frame) when given. No segments: the contact area is the action part."""
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 20:
            raise DocumentError(f"a point cloud needs at least 20 points (N, 3), got shape {pts.shape}")
        if normals is None:
            normals = estimate_normals(pts, viewpoint)
        return cls(pts, np.asarray(normals, dtype=float))


def estimate_normals(points: np.ndarray, viewpoint: np.ndarray | None = None, k: int = 20) -> np.ndarray:
    """Unit normals (N, 3) from the ``k`` nearest neighbours (open3d), towards ``viewpoint`` if given."""
    o3d = open3d()
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(points, dtype=float)))
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamKNN(k))
    if viewpoint is not None:
        pc.orient_normals_towards_camera_location(np.asarray(viewpoint, dtype=float))
    return np.asarray(pc.normals)


@dataclass
class Candidate:
    """A map substitute -> source ``p -> L @ p + t`` with its rotation ``R``, the substitute's
    contact area and action part (indices), and scores."""

    step: str
    L: np.ndarray
    t: np.ndarray
    R: np.ndarray
    contact: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    action: np.ndarray = field(default_factory=lambda: np.zeros(0, int))
    shape_score: float = np.inf
    score: float = np.inf

    def apply(self, pts: np.ndarray) -> np.ndarray:
        """The substitute's points mapped into the source frame."""
        return pts @ self.L.T + self.t


@dataclass
class Alignment:
    """Result: ``T_src_sub`` (rigid), the step chosen, both candidates, the substitute's contact
    area and action part (indices into its cloud), the source's, the score (m) and the time (s)."""

    T_src_sub: np.ndarray
    step: str
    chosen: Candidate
    candidates: dict[str, Candidate]
    sub_contact: np.ndarray
    src_contact: np.ndarray
    src_action: np.ndarray
    score: float
    time_s: float
    #: the CPU time of this process spent in it (s; wall time is load on a shared machine)
    cpu_s: float = float("nan")

    @property
    def scale(self) -> float:
        """The chosen candidate's mean scale (substitute -> source)."""
        return float(abs(np.linalg.det(self.chosen.L)) ** (1 / 3))


def action_part(cloud: Cloud, contact: np.ndarray, share: float) -> np.ndarray:
    """The segment holding at least ``share`` of ``contact`` (point indices), else ``contact``."""
    if cloud.labels is None or len(contact) == 0:
        return contact
    counts = np.bincount(cloud.labels[contact], minlength=int(cloud.labels.max()) + 1)
    best = int(np.argmax(counts))
    if counts[best] >= share * len(contact):
        return np.flatnonzero(cloud.labels == best)
    return contact


def _contact_on_sub(mapped: np.ndarray, src_contact_pts: np.ndarray, radius: float) -> np.ndarray:
    d, _ = cKDTree(src_contact_pts).query(mapped, k=1)
    idx = np.flatnonzero(d <= radius)
    return idx if len(idx) >= 5 else np.argsort(d)[: min(10, len(d))]


def _subsample(n: int, m: int, seed: int) -> np.ndarray:
    return np.sort(np.random.default_rng(seed).choice(n, size=min(n, m), replace=False))


def _icp(src_pts: np.ndarray, tgt_pts: np.ndarray, tgt_normals: np.ndarray, T0: np.ndarray, max_dist: float,
         iterations: int, plane: bool = True) -> np.ndarray:
    """Rigid ICP (open3d) of ``src_pts`` onto the target from ``T0``; returns the 4x4 transform."""
    o3d = open3d()
    a = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(src_pts))
    b = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(tgt_pts))
    b.normals = o3d.utility.Vector3dVector(tgt_normals)
    reg = o3d.pipelines.registration
    est = reg.TransformationEstimationPointToPlane() if plane else reg.TransformationEstimationPointToPoint()
    res = reg.registration_icp(a, b, max_dist, T0, est, reg.ICPConvergenceCriteria(max_iteration=iterations))
    return np.asarray(res.transformation)


def _box_candidates(A: np.ndarray, B: np.ndarray, uniform: bool, seed: int,
                    kind: str = "auto", T_b: np.ndarray | None = None) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(score, L, t, R) of the 24 box-to-box maps of cloud ``B`` onto ``A``, best first, with boxes
    of ``kind`` (see :func:`~._geometry.oriented_box`); ``T_b``: ``B``'s canonical frame (``Cloud.T_obj_can``),
    in which its box is found (trimesh's minimum box is not found alike in every frame), or None."""
    Ta, ea = oriented_box(A, kind)
    if T_b is None:
        Tb, eb = oriented_box(B, kind)
    else:
        Tb_can, eb = oriented_box((B - T_b[:3, 3]) @ T_b[:3, :3], kind)
        Tb = T_b @ Tb_can
    ia, ib = _subsample(len(A), 400, seed), _subsample(len(B), 400, seed + 1)
    A_box = (A[ia] - Ta[:3, 3]) @ Ta[:3, :3]
    B_box = (B[ib] - Tb[:3, 3]) @ Tb[:3, :3]
    tree = cKDTree(A_box)
    out = []
    for Rk in _ROTATIONS:
        ext = np.abs(Rk) @ eb
        if uniform:
            sc = np.full(3, np.linalg.norm(ea) / max(np.linalg.norm(eb), 1e-9))
        else:
            sc = ea / np.maximum(ext, 1e-9)
            g = float(np.exp(np.mean(np.log(sc))))
            sc = np.clip(sc, g / 3, g * 3)  # a flat axis must not blow up
        q = (B_box @ Rk.T) * sc
        s = 0.5 * (mean_nearest(q, A_box, tree) + mean_nearest(A_box, q))
        L = Ta[:3, :3] @ np.diag(sc) @ Rk @ Tb[:3, :3].T
        t = Ta[:3, 3] - L @ Tb[:3, 3]
        out.append((s, L, t, Ta[:3, :3] @ Rk @ Tb[:3, :3].T))
    return _tie_order(out, canonical_axes(B))


#: box scores within this relative difference are the same score (a symmetric shape's equivalent
#: orientations score equal up to rounding, and rounding must not choose between them)
SAME_SCORE = 1e-6


def _tie_order(out: list, C: np.ndarray) -> list:
    """``out`` (score, L, t, R, ...) best first; scores within :data:`SAME_SCORE` of each other ordered
    by the rotation's action on the mapped cloud's canonical axes ``C`` (3, 3; :func:`~._geometry.canonical_axes`):
    ``R @ C`` read row by row, largest first. ``C`` comes from the cloud's shape, so the order does not
    depend on the frame the cloud came in (nor does a frame's rounding decide it)."""
    out = sorted(out, key=lambda x: x[0])
    res, i = [], 0
    while i < len(out):
        j = i + 1
        while j < len(out) and out[j][0] <= out[i][0] * (1 + SAME_SCORE) + 1e-12:
            j += 1
        res += sorted(out[i:j], key=lambda x: tuple(-np.round((x[3] @ C).ravel(), 6)))
        i = j
    return res


def _finish(c: Candidate, src: Cloud, sub: Cloud, src_contact: np.ndarray, s: AlignSettings, diag: float) -> Candidate:
    mapped = c.apply(sub.points)
    c.contact = _contact_on_sub(mapped, src.points[src_contact], s.contact_radius * diag)
    c.score = 0.5 * (mean_nearest(src.points[src_contact], mapped) + mean_nearest(mapped[c.contact], src.points))
    return c


def _pick(cands: list, upright: bool) -> tuple:
    """The best candidate; with ``upright`` only those keeping z within 60 degrees of up count (an
    object standing on the table stays standing: a cylinder's top is not its bottom) and, of
    those within 10 % of the best, the one keeping z most nearly up."""
    if not upright:
        return cands[0]
    up = [c for c in cands if c[-1][2, 2] > 0.5] or cands
    best = up[0][0]
    near = [c for c in up if c[0] <= best * 1.1 + 1e-4]
    return max(near, key=lambda c: c[-1][2, 2])


def _allowed(boxes: list, ok: Callable[[np.ndarray], bool] | None) -> list:
    """The candidates whose rotation passes ``ok`` (all of them when none does or no ``ok``)."""
    if ok is None:
        return boxes
    return [b for b in boxes if ok(b[-1])] or boxes


def opening_rule(src: Cloud, sub: Cloud, approach: np.ndarray | None,
                 s: AlignSettings = DEFAULT) -> Callable[[np.ndarray], bool] | None:
    """The opening cue as a test of a rotation ``R`` (substitute -> source), or None when it does
    not apply: both tools must have a cavity (``cavity_share``) and the skill an approach
    direction (unit, source tool frame: how the contact area moves into the contact). A cavity
    takes things in along the approach, so the substitute's opening, turned by ``R``, must face
    the approach no less than the source's does, less ``opening_margin``."""
    if approach is None or src.cavity is None or sub.cavity is None:
        return None
    if min(src.cavity.share, sub.cavity.share) < s.cavity_share or not np.any(sub.cavity.opening):
        return None
    d = np.asarray(approach, dtype=float)
    need = float(src.cavity.opening @ d) - s.opening_margin
    return lambda R: float(sub.cavity.rotated(R) @ d) >= need


def held_rule(src: Cloud, held: tuple[np.ndarray, np.ndarray] | None,
              s: AlignSettings = DEFAULT) -> Callable[[np.ndarray, np.ndarray], bool] | None:
    """The grasp cue as a test of a map ``(L, t)`` (substitute -> source), or None without ``held``
    (the source's and the substitute's held points, each in its own frame): the substitute's held
    point must land within ``held_radius`` of the source's diagonal of the source's."""
    if held is None:
        return None
    src_h, sub_h = (np.asarray(h, dtype=float) for h in held)
    r = s.held_radius * diagonal(src.points)
    return lambda L, t: float(np.linalg.norm(L @ sub_h + t - src_h)) <= r


def global_step(src: Cloud, sub: Cloud, src_contact: np.ndarray, s: AlignSettings = DEFAULT, seed: int = 0,
                upright: bool = False, ok: Callable[[np.ndarray], bool] | None = None,
                hold: Callable[[np.ndarray, np.ndarray], bool] | None = None) -> Candidate:
    """Step 1 (see the module docstring); ``ok`` (:func:`opening_rule`) rules orientations out, and
    so does ``hold`` (:func:`held_rule`)."""
    kinds = ("auto", "min_volume") if s.global_box == "both" else (s.global_box,)
    ties = []
    for kind in kinds:  # with ``both``: each box kind's best, the contact fit deciding
        boxes = _allowed(_box_candidates(src.points, sub.points, uniform=False, seed=seed, kind=kind, T_b=sub.T_obj_can), ok)
        if hold is not None:
            boxes = [b for b in boxes if hold(b[1], b[2])] or boxes
        first = _pick(boxes, upright)
        # near-ties of the whole shape (a bent rod fits a hammer nearly as well turned end for end)
        # are decided by how well the contact areas fit, the score of step 3
        ties += [first] + [b for b in boxes if b is not first and b[0] <= first[0] * s.global_tie
                           and (not upright or b[-1][2, 2] > 0.5)][: s.icp_starts - 1]
    diag = diagonal(src.points)
    best: Candidate | None = None
    for _, L, t, R in ties:
        if s.global_icp:  # rigid ICP steps on the rescaled substitute (off by default: on a thin
            # blade against a thick bar they turn the blade about the handle, see AlignSettings)
            T = _icp(sub.points @ L.T + t, src.points, src.normals, np.eye(4), s.icp_distance * diag * 0.5, 15)
            L, t, R = T[:3, :3] @ L, T[:3, :3] @ t + T[:3, 3], T[:3, :3] @ R
        c = Candidate("global", L, t, R, shape_score=similarity(src.points, sub.points @ L.T + t))
        c = _finish(c, src, sub, src_contact, s, diag)
        if best is None or c.score < best.score * (1 - SAME_SCORE):  # on the same score, the first in order
            best = c
    best.action = action_part(sub, best.contact, s.segment_share)
    return best


def global_hypotheses(src: Cloud, sub: Cloud, src_contact: np.ndarray, s: AlignSettings = DEFAULT,
                      seed: int = 0) -> list[Candidate]:
    """Every box-to-box map step 1 weighs (the 24 of each box kind of ``s.global_box``), each finished
    (its contact area on the substitute and the contact score, as :func:`global_step` scores its
    near-ties) and with its ``shape_score`` the box score step 1 ranks by, best first. Step 1 keeps
    one of them; these are the others a task-driven criterion may weigh (docs/star2.md, "Which
    hypotheses step 1 keeps")."""
    kinds = ("auto", "min_volume") if s.global_box == "both" else (s.global_box,)
    diag = diagonal(src.points)
    out = []
    for kind in kinds:
        for score, L, t, R in _box_candidates(src.points, sub.points, uniform=False, seed=seed, kind=kind, T_b=sub.T_obj_can):
            out.append(_finish(Candidate(f"global ({kind})", L, t, R, shape_score=float(score)), src, sub, src_contact,
                               s, diag))
    return sorted(out, key=lambda c: c.shape_score)


def placed(c: Candidate, src_contact_centre: np.ndarray) -> np.ndarray:
    """``T_src_sub`` (4, 4) of a candidate as :func:`align` places the chosen one (before the surface and
    rim shifts): its rotation re-orthonormalised, and the substitute's point the scaled map sends to
    the source's contact centre (3,) put on that centre."""
    U, _, Vt = np.linalg.svd(c.R)
    R = U @ Vt
    c_src = np.asarray(src_contact_centre, dtype=float)
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, c_src - R @ np.linalg.solve(c.L, c_src - c.t)
    return T


def local_step(src: Cloud, sub: Cloud, src_contact: np.ndarray, src_action: np.ndarray, sub_action: np.ndarray,
               R_global: np.ndarray, s: AlignSettings = DEFAULT, seed: int = 0, upright: bool = False,
               ok: Callable[[np.ndarray], bool] | None = None) -> Candidate:
    """Step 2 (see the module docstring); ``ok`` (:func:`opening_rule`) rules orientations out."""
    A, B = src.points[src_action], sub.points[sub_action]
    An = src.normals[src_action]
    diag_a = diagonal(A)
    boxes = _allowed(_box_candidates(A, B, uniform=True, seed=seed, kind=s.local_box, T_b=sub.T_obj_can), ok)
    if upright:  # the upright near-ties first
        boxes = [_pick(boxes, True)] + [b for b in boxes if b is not _pick(boxes, True)]
    results = []
    for _, L0, t0, R0 in boxes[: s.icp_starts]:
        sc = float(abs(np.linalg.det(L0)) ** (1 / 3))
        T0 = np.eye(4)
        T0[:3, :3], T0[:3, 3] = R0, t0
        T = _icp(B * sc, A, An, T0, s.icp_distance * diag_a, s.icp_iterations)
        L, t = T[:3, :3] * sc, T[:3, 3]
        results.append((similarity(A, B @ L.T + t), L, t, T[:3, :3]))
    if upright:
        results = [r for r in results if r[3][2, 2] > 0.5] or results
    results = _allowed(results, ok)
    best = min(r[0] for r in results)
    near = [r for r in results if r[0] <= best * 1.1 + 5e-4]
    score, L, t, R = min(near, key=lambda r: np.linalg.norm(r[3] - R_global) - (r[3][2, 2] if upright else 0.0))
    c = Candidate("local", L, t, R, shape_score=score, action=sub_action)
    return _finish(c, src, sub, src_contact, s, diagonal(src.points))


#: the line along which a surface is found takes the points within this many sample spacings of it
#: (:func:`~._geometry.spacing`), at least: a narrower line holds one or two samples of each layer, so a
#: thin wall's outer layer may have none on the line and the inner layer be taken for it (a mug's
#: lower wall was found 6.3 mm deep, its 8.3 mm wall, when its samples changed)
LINE_SPACINGS = 2.0


def _first_surface(P: np.ndarray, c: np.ndarray, n: np.ndarray, reach: float, r: float) -> float | None:
    """Along the line ``c + u n``: the largest ``u`` below ``reach`` at which points of ``P`` lie
    (within ``r`` of the line), the surface met first coming from the other object; None if none."""
    q = P - c
    u = q @ n
    near = (np.linalg.norm(q - np.outer(u, n), axis=1) <= r) & (u < reach)
    return float(u[near].max()) if near.any() else None


def _surface_shift(src_pts: np.ndarray, sub_pts: np.ndarray, c_src: np.ndarray, toward: np.ndarray,
                   diag: float) -> tuple[np.ndarray, np.ndarray]:
    """The shift along ``toward`` (unit, towards the other object) that puts the substitute's
    surface facing the other object where the source's is, on the line through the contact centre
    (zero when either surface is not on that line), and the point of the source's surface there."""
    n = np.asarray(toward, dtype=float)
    n = n / np.linalg.norm(n)
    r, reach = max(0.015 * diag, LINE_SPACINGS * max(spacing(src_pts), spacing(sub_pts))), 0.1 * diag
    a, b = _first_surface(src_pts, c_src, n, reach, r), _first_surface(sub_pts, c_src, n, reach, r)
    if a is None or b is None:
        return np.zeros(3), c_src
    return (a - b) * n, c_src + a * n


def reach_past(src_contact_pts: np.ndarray, sub_pts: np.ndarray, toward: np.ndarray) -> float:
    """How far (m) the placed substitute's points ``sub_pts`` (N, 3, source frame) reach past the source's
    contact area ``src_contact_pts`` (K, 3) towards the other object (``toward``, unit), within the
    contact area's radius about the line through its centre along ``toward``: what of the substitute
    meets the other object before its contact area does (0 or less: nothing)."""
    n = np.asarray(toward, dtype=float) / np.linalg.norm(toward)
    c = np.asarray(src_contact_pts, dtype=float)
    centre = c.mean(axis=0)
    lateral = lambda P: np.linalg.norm((P - centre) - np.outer((P - centre) @ n, n), axis=1)  # noqa: E731
    near = lateral(sub_pts) <= max(float(lateral(c).max()), 1e-9)
    if not near.any():
        return 0.0
    return float(((sub_pts[near] - centre) @ n).max() - ((c - centre) @ n).max())


def _placed_points(c: Candidate, sub: Cloud, c_src: np.ndarray) -> np.ndarray:
    """The substitute's points (N, 3) in the source frame as :func:`placed` places candidate ``c``."""
    T = placed(c, c_src)
    return sub.points @ T[:3, :3].T + T[:3, 3]


def _rim_shift(src_pts: np.ndarray, sub_pts: np.ndarray, c: np.ndarray, approach: np.ndarray,
               toward: np.ndarray | None, diag: float) -> np.ndarray:
    """The shift forwards along the approach (its part within the contact surface, across
    ``toward``) that brings the substitute cavity's rim, on that line through ``c``, at least as
    far ahead as the source's; zero when it already is (a rim farther ahead takes in as much), or
    when either rim is not on the line."""
    d = np.asarray(approach, dtype=float)
    if toward is not None:
        n = np.asarray(toward, dtype=float) / np.linalg.norm(toward)
        d = d - (d @ n) * n
    if np.linalg.norm(d) <= 0.3:
        return np.zeros(3)
    d = d / np.linalg.norm(d)
    a = _first_surface(src_pts, c, d, np.inf, 0.03 * diag)
    b = _first_surface(sub_pts, c, d, np.inf, 0.03 * diag)
    return (a - b) * d if a is not None and b is not None and a > b > 0.0 else np.zeros(3)


def align(src: Cloud, sub: Cloud, src_contact: np.ndarray, settings: AlignSettings = DEFAULT, seed: int = 0,
          upright: bool = False, approach: np.ndarray | None = None, toward: np.ndarray | None = None,
          held: tuple[np.ndarray, np.ndarray] | None = None) -> Alignment:
    """Align ``sub`` to ``src`` in three steps (see the module docstring); ``upright`` keeps +z
    within 60 degrees of up and breaks near-ties towards it (manipulanda standing on the table);
    ``approach`` (source frame, unit) turns on the opening cue for tools with a cavity
    (:func:`opening_rule`) and the rim shift; ``toward`` (source frame, unit: towards the other
    object at the contact) moves the substitute along it until its surface facing the other
    object is where the source's is (``surface_shift``; full models only: a single depth view
    may not see that surface); ``held`` (the source's and the substitute's held points, each in
    its own frame) turns on the grasp cue (:func:`held_rule`)."""
    t0, c0 = time.perf_counter(), time.process_time()
    src_contact = np.asarray(src_contact, dtype=int)
    if len(src_contact) == 0:
        raise DocumentError("the source's contact area is empty")
    ok = opening_rule(src, sub, approach, settings)
    hold = held_rule(src, held, settings)
    g = global_step(src, sub, src_contact, settings, seed, upright, ok, hold)
    src_action = action_part(src, src_contact, settings.segment_share)
    loc = local_step(src, sub, src_contact, src_action, g.action, g.R, settings, seed, upright, ok)
    # the local candidate must be clearly better: on a tie the whole shape decides
    chosen = loc if loc.score < settings.local_margin * g.score else g
    if hold is not None and chosen is loc and not hold(loc.L, loc.t) and hold(g.L, g.t):
        chosen = g  # the local step turned the held end away
    c_src = src.points[src_contact].mean(axis=0)
    if chosen is loc and toward is not None and sub.cavity is not None and np.isfinite(settings.reach_past):
        limit = settings.reach_past * diagonal(src.points)  # a full model: its contact area must meet the object first
        if (reach_past(src.points[src_contact], _placed_points(loc, sub, c_src), toward) > limit
                and reach_past(src.points[src_contact], _placed_points(g, sub, c_src), toward) <= limit):
            chosen = g
    T = placed(chosen, c_src)
    R = T[:3, :3]
    diag = diagonal(src.points)
    turned = sub.points @ R.T
    c_line = c_src
    if toward is not None and settings.surface_shift and sub.cavity is not None:  # a full model
        shift, c_line = _surface_shift(src.points, turned + T[:3, 3], c_src, toward, diag)
        T[:3, 3] += shift
    if ok is not None:  # a cavity
        T[:3, 3] += _rim_shift(src.points, turned + T[:3, 3], c_line, approach, toward, diag)
    return Alignment(T, chosen.step, chosen, {"global": g, "local": loc}, chosen.contact, src_contact, src_action,
                     chosen.score, time.perf_counter() - t0, time.process_time() - c0)


__all__ = ["Alignment", "Candidate", "Cloud", "action_part", "align", "estimate_normals", "global_hypotheses", "global_step",
           "held_rule", "local_step", "opening_rule", "placed", "reach_past"]

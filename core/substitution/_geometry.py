"""Geometry shared by segmentation and alignment: meshes, point samples, boxes, scores.

Everything is in the object's own frame, metres; point clouds are (N, 3) arrays.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from ..errors import DocumentError


@dataclass(frozen=True)
class AlignSettings:
    """Every threshold of Star 2 in one place (section 3.2.4; see ``docs/star2.md``)."""

    #: points sampled on each mesh surface for the alignment
    points: int = 1500
    #: :func:`~.skill.substitute_skill` ignores the caller's seed (clouds, segmentation pick and
    #: subsamples from the fixed seeds seed 0 used before), so its alignment is deterministic given
    #: the meshes (issue 14: the seed flipped a chopstick end over end). ``False``: the seed's.
    seed_free: bool = True
    #: clouds are computed in the mesh's own canonical frame (:func:`canonical_mesh`) and mapped back,
    #: so the same tool written in another frame gives the same cloud (issue 14, stop 23: the frame
    #: changed the samples, the face split and the SDF's rays, and so flipped near-tie orientations).
    #: Off by default still: the steps its other samples moved in the handover and the scoop's mug were
    #: made robust to a re-sample (stop 24: the roll from the mesh's exact end section, the surface
    #: shift's line wide enough to hold each layer, step 3's ``reach_past``), but a push of a generated
    #: rake in physics lands 1.03-1.09 cm off for a 1 cm check with it on (0.86 off; docs/status/i14.md)
    canonical_clouds: bool = False
    #: the grasp cue (issue 14; only when the caller gives where each tool is held): orientations
    #: that put the substitute's held point farther than this share of the source's diagonal from
    #: the source's are not considered (if none is left, all are): the held end stays the held end
    held_radius: float = 0.3
    #: a face is split until its longest edge is below this share of the mesh's largest extent
    face_size: float = 1.0 / 15.0
    #: rays per face for the shape diameter function, and the cone's full opening angle (rad)
    sdf_rays: int = 15
    sdf_cone: float = 2.0 * np.pi / 3.0
    #: cluster counts and smoothness values swept by the segmentation (the paper's ranges)
    ks: tuple[int, ...] = (2, 3, 4, 5, 6, 7, 8)
    lambdas: tuple[float, ...] = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7)
    #: segments smaller than this share of the surface area join their neighbour
    min_segment_area: float = 0.02
    #: one segment is chosen only when it has this many times the results of the runner-up
    one_segment_factor: float = 2.0
    #: contact area: points within (closest distance + this share of the object's diagonal)
    contact_margin: float = 0.04
    #: contact area on the substitute: points within this share of the source's diagonal
    #: of the source's contact area, after aligning
    contact_radius: float = 0.06
    #: the action part is the segment holding at least this share of the contact area
    segment_share: float = 0.6
    #: ICP: iterations, and correspondence distance as a share of the action part's diagonal
    icp_iterations: int = 30
    icp_distance: float = 0.1
    #: the local step refines this many of its best box orientations with ICP
    icp_starts: int = 4
    #: global box orientations scoring within this factor of the best are near-ties decided by
    #: the contact fit (1: off; 1.1 turned a spoon upside down, its handle end fitting the
    #: spatula's tip as well as its bowl)
    global_tie: float = 1.0
    #: boxes of the global and the local step (see :func:`oriented_box`): principal axes keep a
    #: tool's mirror plane (a pie server's slanted edges tilt its minimum box by 8 degrees);
    #: minimum boxes suit small action parts (a scraper's blade); ``both`` (global step only):
    #: the best orientation of each kind, the contact fit deciding (a mug's handle tilts its
    #: principal axes by 9 degrees, its minimum box follows the cup)
    global_box: str = "both"
    local_box: str = "min_volume"
    #: refine the global step's box orientation by rigid ICP on the rescaled substitute (off: it
    #: turned a pie server's blade 16 degrees about its handle to fill a rake's thicker bar)
    global_icp: bool = False
    #: step 3 keeps the local candidate only when its score is below this share of the global's
    local_margin: float = 0.9
    #: the opening cue (see :mod:`.cavity`): used when both tools have at least this share of
    #: their surface in a cavity; orientations whose opening faces the approach less than the
    #: source's does, by more than ``opening_margin`` (a cosine), are not considered
    cavity_share: float = 0.1
    opening_margin: float = 0.2
    #: move the substitute along the direction towards the other object until its surface facing
    #: that object lies where the source's does, at the contact centre (a bigger substitute placed
    #: through the scaled map reaches past the contact: a mug's wall 2.5 cm into the filler)
    surface_shift: bool = True
    #: step 3 (full models, given the direction towards the other object): the local candidate is not
    #: chosen when its substitute, placed, reaches past the contact area towards the other object by
    #: more than this share of the source's diagonal and the global one's does not (that part, not the
    #: contact area, would meet the object: the local step laid a screwdriver's handle in a hammer's
    #: head, its shaft 10.6 cm past the face; issue 14). The surface shift's reach; ``inf``: off
    reach_past: float = 0.1


DEFAULT = AlignSettings()


def load_mesh(source: Any, name: str = "mesh") -> trimesh.Trimesh:
    """A ``trimesh.Trimesh`` from a mesh or a file trimesh can read; :class:`DocumentError` otherwise."""
    if isinstance(source, trimesh.Trimesh):
        mesh = source
    else:
        path = Path(source)
        if not path.is_file():
            raise DocumentError(f"{name}: no such mesh file", file=str(path))
        try:
            mesh = trimesh.load(str(path), force="mesh", process=True)
        except Exception as exc:  # trimesh raises many kinds for bad files
            raise DocumentError(f"{name}: cannot read the mesh: {type(exc).__name__}: {exc}", file=str(path)) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise DocumentError(f"{name}: expected a mesh with faces", file=str(source) if not isinstance(source, trimesh.Trimesh) else None)
    if not np.all(np.isfinite(mesh.vertices)):
        raise DocumentError(f"{name}: the mesh has non-finite vertices")
    ext = float(np.max(mesh.extents))
    if not 1e-4 < ext < 100.0:
        raise DocumentError(f"{name}: the mesh's largest extent is {ext:.3g} m; expected 0.1 mm to 100 m")
    return mesh


def prepare(mesh: trimesh.Trimesh, settings: AlignSettings = DEFAULT) -> trimesh.Trimesh:
    """A copy with merged vertices and faces split until no edge is longer than ``face_size``
    times the largest extent (box meshes have a few huge triangles; the SDF needs many)."""
    m = mesh.copy()
    m.merge_vertices()
    m.update_faces(m.nondegenerate_faces())
    m.remove_unreferenced_vertices()
    size = float(np.max(m.extents)) * settings.face_size
    v, f = trimesh.remesh.subdivide_to_size(m.vertices, m.faces, max_edge=size, max_iter=12)
    out = trimesh.Trimesh(v, f, process=True)
    if len(out.faces) > 12000:  # fine meshes are kept as they are
        out = m
    return out


def surface_moments(tri: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The surface's centroid (3,), second moment about it per unit area (3, 3) and the triangles'
    areas (F,), of triangles (F, 3, 3): exact, not sampled."""
    a = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    area = float(a.sum())
    c = (a[:, None] * tri.mean(axis=1)).sum(axis=0) / area
    q = tri - c
    s = q.sum(axis=1)  # the exact integral of x x^T over a triangle: area / 12 (sum v v^T + s s^T)
    M = np.einsum("f,fij->ij", a / 12.0, np.einsum("fvi,fvj->fij", q, q) + np.einsum("fi,fj->fij", s, s))
    return c, M / area, a


def canonical_axes(points: np.ndarray) -> np.ndarray:
    """The principal axes (3, 3; columns, largest spread first, a proper rotation) of ``points``
    (N, 3), each turned so the points' third moment along it is positive where it is not near zero:
    the axes of the shape, whatever frame the points are written in."""
    P = np.asarray(points, dtype=float)
    q = P - P.mean(axis=0)
    R = np.linalg.eigh(q.T @ q / len(P))[1][:, ::-1].copy()
    d = q @ R
    third, scale = (d**3).sum(axis=0), (np.abs(d) ** 3).sum(axis=0) + 1e-30
    decided = np.abs(third) > 1e-6 * scale
    R[:, decided] *= np.sign(third[decided])
    if np.linalg.det(R) < 0:
        R[:, int(np.argmin(np.abs(third) / scale))] *= -1
    return R


def canonical_mesh(mesh: trimesh.Trimesh, digits: int = 9) -> tuple[trimesh.Trimesh, np.ndarray]:
    """``mesh`` in a frame of its own shape, and ``T_obj_can`` (4, 4): the origin at the surface's
    centroid, the axes its principal axes (largest spread first), each turned so the surface's third
    moment along it is positive (where it is not near zero), and the vertices and faces in an order
    set by their coordinates there (rounded to ``digits``). The same surface written in two frames
    gives the same arrays (up to the rounding), so what is computed from them (samples, the SDF's
    rays, the cavity's) does not depend on the frame the mesh came in (issue 14: trimesh's vertex
    merge orders vertices by their coordinates, and the face split used the frame's box, so the
    same tool sampled other points in another frame). A symmetric shape keeps one ambiguity: the
    signs (or, for equal moments, the axes) its symmetry leaves open."""
    m = mesh.copy()
    m.merge_vertices()
    tri = np.asarray(m.triangles, dtype=float)
    c, M, a = surface_moments(tri)
    vals, vecs = np.linalg.eigh(M)
    vals, R = vals[::-1], vecs[:, ::-1].copy()
    q = np.asarray(m.vertices) - c
    chosen = np.zeros(3, bool)
    for i in (0, 1):  # two equal moments (a round handle, a cup) leave the axes in their plane open:
        if vals[i] - vals[i + 1] <= 1e-6 * vals[0]:  # the first of them towards the vertex farthest out in it
            P = q @ R[:, i:i + 2]
            r = np.round(np.linalg.norm(P, axis=1), 9)
            u = P[int(np.argmax(r))]
            e = R[:, i:i + 2] @ (u / np.linalg.norm(u))
            R[:, i] = e
            R[:, i + 1] = np.cross(R[:, (i + 2) % 3], e) if i == 0 else np.cross(e, R[:, 0])
            chosen[i] = True
            break
    d = (tri.mean(axis=1) - c) @ R  # face centroids along the axes
    scale = (a[:, None] * np.abs(d) ** 3).sum(axis=0).max() + 1e-30
    third, decided = np.zeros(3), np.zeros(3, bool)
    for k in np.flatnonzero(~chosen):  # the sign: the third moment along the axis, else the first mixed one
        for j in (k, (k + 1) % 3, (k + 2) % 3):  # (a ladle's bowl hangs below its handle's end: d_k d_j^2)
            third[k] = float((a * d[:, k] * d[:, j] ** 2).sum()) / scale
            if abs(third[k]) > 1e-6:
                decided[k] = True
                break
    R[:, decided] *= np.sign(third[decided])
    if np.linalg.det(R) < 0:  # a proper rotation: flip the last undecided axis (else the least decided one)
        open_ = np.flatnonzero(~decided & ~chosen)
        R[:, int(open_[-1]) if len(open_) else int(np.argmin(np.abs(third)))] *= -1
    v = np.round((np.asarray(m.vertices) - c) @ R, digits) + 0.0  # + 0.0: no negative zeros
    order = np.lexsort(v.T[::-1])
    rank = np.empty_like(order)
    rank[order] = np.arange(len(order))
    f = rank[np.asarray(m.faces)]
    f = np.take_along_axis(f, (np.argmin(f, axis=1)[:, None] + np.arange(3)) % 3, axis=1)  # orientation kept
    f = f[np.lexsort(f.T[::-1])]
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, c
    return trimesh.Trimesh(v[order], f, process=False), T


def sample(mesh: trimesh.Trimesh, n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points spread evenly over the surface, (n, 3), and the face each lies on, (n,)."""
    import logging

    logging.getLogger("trimesh").setLevel(logging.ERROR)  # it reports short even samples; we top up
    pts, faces = trimesh.sample.sample_surface_even(mesh, n, seed=seed)
    if len(pts) < n:  # sample_surface_even may return fewer: top up uniformly
        more, mf = trimesh.sample.sample_surface(mesh, n - len(pts), seed=seed)
        pts, faces = np.vstack([pts, more]), np.concatenate([faces, mf])
    return np.asarray(pts, dtype=float), np.asarray(faces, dtype=int)


def oriented_box(points: np.ndarray, kind: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """A box around ``points``: ``T_obj_box`` (4, 4) with axes sorted by extent (longest first) and
    the sorted full extents (3,). ``kind`` ``pca``: along the principal axes of the points (which
    keep a shape's mirror planes: a pie server's box is not tilted by its slanted edges);
    ``min_volume``: trimesh's minimum-volume box; ``auto``: the principal axes unless two of their
    variances are within 15 % (a cube, a ball: the axes are then arbitrary), the minimum box then."""
    P = np.asarray(points, dtype=float)
    vals, vecs = np.linalg.eigh(np.cov((P - P.mean(axis=0)).T))
    if kind == "auto":
        v = np.sort(np.maximum(vals, 1e-12))
        kind = "min_volume" if (v[1] / v[0] < 1.15 or v[2] / v[1] < 1.15) else "pca"
    if kind == "min_volume":
        to_origin, _ = trimesh.bounds.oriented_bounds(P)
        R0 = np.linalg.inv(to_origin)[:3, :3]
    else:
        R0 = vecs
    q = P @ R0
    lo, hi = q.min(axis=0), q.max(axis=0)
    ext = hi - lo
    order = np.argsort(-ext)
    R = R0[:, order]
    if np.linalg.det(R) < 0:
        R[:, 2] = -R[:, 2]
    out = np.eye(4)
    out[:3, :3] = R
    out[:3, 3] = R0 @ ((lo + hi) / 2)
    return out, ext[order]


def box_rotations() -> np.ndarray:
    """The 24 proper rotations that map the coordinate axes onto themselves (signed permutations)."""
    out = []
    for perm in ((0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)):
        for signs in np.array(np.meshgrid([1, -1], [1, -1], [1, -1])).T.reshape(-1, 3):
            R = np.zeros((3, 3))
            R[np.arange(3), perm] = signs
            if np.linalg.det(R) > 0:
                out.append(R)
    return np.array(out)


def mean_nearest(a: np.ndarray, b: np.ndarray, tree_b: cKDTree | None = None) -> float:
    """Mean distance from each point of ``a`` to its nearest point of ``b`` (m)."""
    tree = tree_b if tree_b is not None else cKDTree(b)
    d, _ = tree.query(a, k=1)
    return float(np.mean(d))


def similarity(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric mean nearest-point distance of two clouds (m; lower is more similar)."""
    return 0.5 * (mean_nearest(a, b) + mean_nearest(b, a))


def contact_area(points_a: np.ndarray, points_b: np.ndarray, margin: float) -> np.ndarray:
    """Indices of the points of ``a`` within (closest distance + ``margin``) of cloud ``b``: where
    ``a`` touches, or comes nearest to, ``b``."""
    d, _ = cKDTree(points_b).query(points_a, k=1)
    return np.flatnonzero(d <= d.min() + margin)


def spacing(points: np.ndarray) -> float:
    """The median distance (m) from each point of ``points`` (N, 3) to its nearest other point: how
    far apart a cloud's samples lie."""
    P = np.asarray(points, dtype=float)
    return float(np.median(cKDTree(P).query(P, k=2)[0][:, 1])) if len(P) > 1 else 0.0


def diagonal(points: np.ndarray) -> float:
    """Length of the axis-aligned bounding box's diagonal (m)."""
    return float(np.linalg.norm(np.ptp(points, axis=0)))

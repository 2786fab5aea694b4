"""Which way a novel tool's working part faces in the stir: the broad face of Star 2's kept hypotheses.

The stir's source tool is a spatula (``plugins/tasks/stir.py``): a 30 x 4 mm blade at the end of its
handle, held with the blade's width radial where it enters the bowl, so that it first moves through
the beads along the blade's face normal (face-on, as a paddle), then circles with its orientation kept.
The working end's **face normal** is the thin direction of its cross-section across the tool's
primary axis, taken over the surface within the contact area's span along that axis
(:func:`face_normal`). :func:`stir_hypotheses` measures, for every box-to-box hypothesis of Star 2's
global step (:func:`tooluse.core.substitution.align.global_hypotheses`, placed as the alignment places
its choice), how the substitute's working-end face normal lines up with the source's (``|cos|``: 1
face-on as the spatula, 0 turned a quarter turn about the tool's axis). :func:`stir_alignment` takes,
of the hypotheses within ``tie`` of the best box score, the one most (``"face-on"``) or least
(``"edge-on"``) aligned; ``run.STIR_FACE`` says which the handover uses (docs/handover.md).
Deterministic given the meshes (seed 0, as Star 2's ``seed_free``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from tooluse.core.documents import Skill

__all__ = ["FaceRow", "face_normal", "stir_hypotheses", "stir_alignment", "TIE", "SPAN_MARGIN_M", "SAMPLES"]

#: the hypotheses weighed: within this factor of the best box score (as the cut's, ``cut_edge``)
TIE = 1.25
#: the working end is taken over the contact area's span along the tool's axis, this much around (m)
SPAN_MARGIN_M = 0.002
#: surface samples per tool
SAMPLES = 20000


@dataclass(frozen=True)
class FaceRow:
    """One hypothesis: its Star 2 ``candidate``, ``T`` (4, 4, substitute -> source tool frame), the
    substitute's working-end face normal ``normal`` (3, source frame), ``flatness`` (its cross-section's
    thin sd over its broad sd, < 1), ``cos`` (|normal . the source's face normal|) and ``contact`` (J, 3:
    the candidate's contact points, the substitute's own frame)."""

    candidate: object
    T: np.ndarray
    normal: np.ndarray
    flatness: float
    cos: float
    contact: np.ndarray


def face_normal(points: np.ndarray, axis: np.ndarray, span: tuple[float, float]) -> tuple[np.ndarray, float]:
    """The face normal (3, unit) of the cross-section of ``points`` (N, 3) across ``axis`` (3, unit)
    within ``span`` (lo, hi, m along ``axis``) :data:`SPAN_MARGIN_M` around: the direction across the
    axis in which the section is thinnest, and the section's flatness (thin sd / broad sd)."""
    P = np.asarray(points, dtype=float)
    a = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    t = P @ a
    sel = P[(t >= span[0] - SPAN_MARGIN_M) & (t <= span[1] + SPAN_MARGIN_M)]
    if len(sel) < 10:
        raise ValueError(f"face_normal: expected at least 10 points in the span, got {len(sel)}")
    u = np.cross(a, [1.0, 0.0, 0.0] if abs(a[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    B = np.array([u, np.cross(a, u)])
    uv = (sel - sel.mean(axis=0)) @ B.T
    w, V = np.linalg.eigh(np.cov(uv.T))
    n = V[:, 0] @ B
    return n / np.linalg.norm(n), float(np.sqrt(max(w[0], 0.0) / max(w[1], 1e-18)))


def _axis(mesh_points: np.ndarray) -> np.ndarray:
    from .alignment import oriented_box

    T, _ = oriented_box(mesh_points)
    return T[:3, 0]


def stir_hypotheses(skill: Skill, source_mesh: trimesh.Trimesh, man_mesh: trimesh.Trimesh,
                    tool_mesh: trimesh.Trimesh) -> tuple[np.ndarray, list[FaceRow]]:
    """The source's working-end face normal (3, source tool frame) and, for every hypothesis of Star 2's
    global step, best box score first, its :class:`FaceRow`. The working end is the part of each tool
    within the source's contact area's span along the source tool's primary axis (for the substitute:
    its own contact area's span, along the same axis once placed)."""
    from .alignment import placed_hypotheses

    contact, sub_points, hyps = placed_hypotheses(skill, source_mesh, man_mesh, tool_mesh)
    axis = _axis(np.asarray(source_mesh.vertices))
    src_pts = np.asarray(source_mesh.sample(SAMPLES, seed=0), dtype=float)
    ts = contact @ axis
    n_src, _ = face_normal(src_pts, axis, (float(ts.min()), float(ts.max())))
    own = np.asarray(tool_mesh.sample(SAMPLES, seed=0), dtype=float)
    rows = []
    for c, T in hyps:
        P = own @ T[:3, :3].T + T[:3, 3]
        mine = sub_points[c.contact]  # type: ignore[attr-defined]
        tc = (mine @ T[:3, :3].T + T[:3, 3]) @ axis
        n, flat = face_normal(P, axis, (float(tc.min()), float(tc.max())))
        rows.append(FaceRow(c, T, n, flat, float(abs(n @ n_src)), mine))
    return n_src, rows


def stir_alignment(src: object, tool_mesh: trimesh.Trimesh, which: str = "face-on", tie: float = TIE) -> object:
    """The handover's alignment of ``tool_mesh`` for the stir (``src``: a :class:`.source.SourceSkill`):
    of Star 2's hypotheses within ``tie`` of the best box score, the one whose working end faces most
    (``which="face-on"``) or least (``"edge-on"``) as the source's does (then the better box score),
    followed by the alignment's own finishing steps (:func:`.alignment.refine_roll`, ``lay_flat``,
    ``seat_tip``, as :func:`.alignment.align_tool`). A :class:`.alignment.ToolAlignment`."""
    from .alignment import ToolAlignment, lay_flat, refine_roll, seat_tip

    if which not in ("face-on", "edge-on"):
        raise ValueError(f"stir_alignment: expected 'face-on' or 'edge-on', got {which!r}")
    _, rows = stir_hypotheses(src.skill, src.tool_mesh, src.man_mesh, tool_mesh)  # type: ignore[attr-defined]
    best = rows[0].candidate.shape_score  # type: ignore[attr-defined]
    kept = [r for r in rows if r.candidate.shape_score <= tie * best]  # type: ignore[attr-defined]
    sign = -1.0 if which == "face-on" else 1.0
    r = min(kept, key=lambda r: (round(sign * r.cos, 2), r.candidate.shape_score))  # type: ignore[attr-defined]
    c = r.candidate
    how = f"stir {which} ({c.step}, box score {c.shape_score:.4f}, |cos| {r.cos:.2f})"  # type: ignore[attr-defined]
    al = ToolAlignment(r.T, r.contact, float(c.score), how)  # type: ignore[attr-defined]
    mesh, contact = src.tool_mesh, src.contact_points  # type: ignore[attr-defined]
    al = lay_flat(refine_roll(al, mesh, contact, tool_mesh), mesh, contact, tool_mesh)
    return seat_tip(al, mesh, contact, tool_mesh)

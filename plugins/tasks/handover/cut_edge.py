"""What part of a novel tool could carry a cut: the edge Star 2's alignment hypotheses put on the cut line.

A cut needs a sharp edge (section 3.1: "a sharp edge of a tool in the case of a cutting task"), and a
blade that passes the kerf the edge opens. Given a tool placed in the source knife's frame, along the
knife's edge (its ends ``edge`` and the way it faces, ``outward``, both in the knife's frame):

* the **tip** is the tool's thickness across the edge within ``band_m`` of its lowest point along
  ``outward`` (the cut evaluator's own measure, :func:`tooluse.core.cli.substitute_eval.substitute_thickness`,
  at the evaluator's 1.5 mm band and at :data:`FINE_BAND_M`, the material's edge tolerance);
* the **body** is the widest the tool is across the edge within ``depth_m`` above that lowest point,
  what must pass the kerf for the edge to go that deep;
* the **dip** is how far any point of the whole tool lies below the edge's lowest point: a part
  hanging below the edge meets the block or the table first (the receiver's table lift then raises
  the whole cut by it).

All three are taken over the tool's points within the contact area's span along the edge, 5 mm
around (as the evaluator takes the edge, :func:`.next_task.measured_as_substitute`), except the dip
(the whole tool). :func:`cut_hypotheses` measures them for every box-to-box hypothesis of Star 2's
global step (:func:`tooluse.core.substitution.align.global_hypotheses`), so which part each would
put on the line, and whether any is thinner than the one chosen, can be read off (docs/star2.md).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from tooluse.core.cli.substitute_eval import substitute_thickness
from tooluse.core.documents import Skill

__all__ = ["EdgeProfile", "edge_profile", "cut_hypotheses", "on_first_contact", "thinnest_kept_edge", "cut_alignment",
           "EVAL_BAND_M", "FINE_BAND_M", "SPAN_MARGIN_M"]

#: the cut evaluator's band for the edge (m; substitute_thickness's default)
EVAL_BAND_M = 0.0015
#: a finer band: the material counts a contact as the edge's within 0.6 mm of it (the putty's EDGE_TOL_M)
FINE_BAND_M = 0.0006
#: the edge is taken over the contact area's span along it, this much around (m)
SPAN_MARGIN_M = 0.005
#: surface samples per tool
SAMPLES = 20000


@dataclass(frozen=True)
class EdgeProfile:
    """A tool's edge along the knife's (all m): ``tip`` (at :data:`EVAL_BAND_M`), ``fine_tip`` (at
    :data:`FINE_BAND_M`), ``body`` (widest within the depth asked), ``dip`` (the whole tool below the
    edge's lowest point, >= 0) and ``lowest`` (tool's own frame, (3,): the middle of its lowest points
    along the edge, to name the part that carries the cut)."""

    tip: float
    fine_tip: float
    body: float
    dip: float
    lowest: np.ndarray


def _axes(edge: tuple, outward: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = np.asarray(outward, dtype=float)
    n = n / np.linalg.norm(n)
    d = np.asarray(edge[1], dtype=float) - np.asarray(edge[0], dtype=float)
    d = d - (d @ n) * n
    d /= np.linalg.norm(d)
    return d, n, np.cross(n, d)


def edge_profile(points: np.ndarray, span: tuple[float, float] | None, edge: tuple, outward: np.ndarray, depth_m: float,
                 own: np.ndarray | None = None) -> EdgeProfile:
    """The :class:`EdgeProfile` of a tool whose surface samples ``points`` (N, 3) are in the knife's frame;
    ``span`` (lo, hi, m) is the contact area's extent along the edge (None: that of the whole tool's
    lowest points, within :data:`EVAL_BAND_M`, the part that meets the material first; the dip is then
    0), ``depth_m`` how deep the body is taken; ``own`` (N, 3): the same samples in the tool's own frame
    (for ``lowest``; default ``points``)."""
    P = np.asarray(points, dtype=float)
    d, n, _ = _axes(edge, outward)
    u, h = P @ d, P @ n
    if span is None:
        first = u[h >= h.max() - EVAL_BAND_M]
        span = (float(first.min()) + SPAN_MARGIN_M, float(first.max()) - SPAN_MARGIN_M)
    sel = (u >= span[0] - SPAN_MARGIN_M) & (u <= span[1] + SPAN_MARGIN_M)
    if np.count_nonzero(sel) < 10:
        raise ValueError(f"edge_profile: expected at least 10 points along the contact span, got {np.count_nonzero(sel)}")
    top = float(h[sel].max())

    def across(band: float) -> float:
        return substitute_thickness(P[sel], edge, n, band)

    low = sel & (h >= top - EVAL_BAND_M)
    mine = np.asarray(P if own is None else own, dtype=float)
    return EdgeProfile(across(EVAL_BAND_M), across(FINE_BAND_M), across(depth_m), max(0.0, float(h.max()) - top),
                       mine[low].mean(axis=0))


def _samples(tool_mesh: trimesh.Trimesh) -> np.ndarray:
    """The tool's :data:`SAMPLES` surface samples (its own frame, seed 0)."""
    return np.asarray(tool_mesh.sample(SAMPLES, seed=0), dtype=float)


def cut_hypotheses(skill: Skill, source_mesh: trimesh.Trimesh, man_mesh: trimesh.Trimesh, tool_mesh: trimesh.Trimesh,
                   edge: tuple, outward: np.ndarray, depth_m: float, own: np.ndarray | None = None) -> list[tuple]:
    """For every hypothesis of Star 2's global step aligning ``tool_mesh`` to the knife ``source_mesh``
    of the cut ``skill`` (learned on ``man_mesh``), best box score first: ``(candidate, T_src_sub,
    profile)``, the hypothesis placed as the alignment places its choice
    (:func:`tooluse.core.substitution.align.placed`) and its :class:`EdgeProfile` (``depth_m``: how deep
    the body is taken; ``own``: the tool's surface samples, default :func:`_samples`). Deterministic given
    the meshes (seed 0, as Star 2's ``seed_free``)."""
    from .alignment import placed_hypotheses

    contact, _, hyps = placed_hypotheses(skill, source_mesh, man_mesh, tool_mesh)
    d, _, _ = _axes(edge, outward)
    u = contact @ d
    own = _samples(tool_mesh) if own is None else own
    return [(c, T, edge_profile(own @ T[:3, :3].T + T[:3, 3], (float(u.min()), float(u.max())), edge, outward,
                                depth_m, own)) for c, T in hyps]


def on_first_contact(T: np.ndarray, own: np.ndarray, edge: tuple, outward: np.ndarray, centre: np.ndarray,
                     level: float) -> np.ndarray:
    """``T`` (4, 4, tool -> knife frame) moved so that the part of the tool that meets the block first
    (its samples ``own`` (N, 3, own frame) within :data:`EVAL_BAND_M` of its lowest along ``outward``)
    has its middle, along and across the edge, on the contact centre ``centre`` (3,) and its lowest
    point at ``level`` (m along ``outward``: the knife's edge)."""
    d, n, side = _axes(edge, outward)
    P = own @ T[:3, :3].T + T[:3, 3]
    h = P @ n
    mid = P[h >= h.max() - EVAL_BAND_M].mean(axis=0)
    c = np.asarray(centre, dtype=float)
    shift = ((c - mid) @ d) * d + ((c - mid) @ side) * side + (level - h.max()) * n
    out = np.array(T, dtype=float)
    out[:3, 3] += shift
    return out


def thinnest_kept_edge(skill: Skill, source_mesh: trimesh.Trimesh, source_contact: np.ndarray,
                       man_mesh: trimesh.Trimesh, tool_mesh: trimesh.Trimesh, edge: tuple, outward: np.ndarray,
                       depth_m: float, tie: float = 1.25) -> tuple:
    """The hypothesis "the thinnest edge along the contact line" would choose: of Star 2's global
    hypotheses within ``tie`` of the best box score, the one with the thinnest edge at
    :data:`FINE_BAND_M` along the contact (then the better box score), placed on its first contact
    (:func:`on_first_contact`: the knife's edge level and contact centre, from ``source_contact`` (K, 3)
    and ``edge``). Returns ``(T_srctool_subtool, contact points (J, 3, own frame: the part that meets
    the block first), candidate, profile along the contact)``. The handover's cut uses it
    (:func:`cut_alignment`; docs/star2.md, "Which hypotheses step 1 keeps, and a cut's edge")."""
    own = _samples(tool_mesh)
    rows = cut_hypotheses(skill, source_mesh, man_mesh, tool_mesh, edge, outward, depth_m, own)
    best = rows[0][0].shape_score
    c, T, p = min((r for r in rows if r[0].shape_score <= tie * best), key=lambda r: (round(r[2].fine_tip, 5), r[0].shape_score))
    _, n, _ = _axes(edge, outward)
    T = on_first_contact(T, own, edge, outward, np.asarray(source_contact, float).mean(axis=0),
                         float((np.asarray(edge[0], float) + np.asarray(edge[1], float)) @ n / 2))
    h = (own @ T[:3, :3].T + T[:3, 3]) @ n
    return T, own[h >= h.max() - EVAL_BAND_M], c, p


def cut_alignment(src: object, tool_mesh: trimesh.Trimesh) -> object:
    """The handover's alignment of ``tool_mesh`` for a cut (``src``: a :class:`.source.SourceSkill` whose
    task has an ``edge`` and ``edge_outward``): the kept hypothesis with the sharpest edge along the
    contact line (:func:`thinnest_kept_edge`; section 3.1: a cut needs a sharp edge), over Star 2's box
    score alone (which put the spoon's shell on its 14 mm flat handle face). A
    :class:`.alignment.ToolAlignment`."""
    from tooluse.plugins.tasks.handover.alignment import ToolAlignment

    task = src.task  # type: ignore[attr-defined]
    depth = _cut_depth()
    T, contact, c, p = thinnest_kept_edge(src.skill, src.tool_mesh, src.contact_points, src.man_mesh,  # type: ignore[attr-defined]
                                          tool_mesh, task.edge, task.edge_outward, depth)
    return ToolAlignment(T, contact, float(c.score), f"thinnest kept edge ({c.step}, box score {c.shape_score:.4f}, "
                         f"{1000 * p.fine_tip:.1f} mm at 0.6 mm)")


def _cut_depth() -> float:
    """How deep the cut plugin's knife goes into its block (m): from the top to its clearance above the table."""
    from tooluse.plugins.tasks import cut

    return float(cut.PUTTY[2] - cut.CLEARANCE_M)

"""Possible affordances of a task (section 4.2.1, Table 4.1).

The manipulandum's demonstrated motions, as screws, are clustered in two frames: the world and
the manipulandum's start frame. Each cluster is an axis with the range of angles seen. The frame
that needs fewer axes is kept; a frame is *finite* when its clusters average at least
``1 / finite_cluster_share`` demonstrations each. When both are infinite, any pose is taken as
possible, and the span of the world-frame twists (with its extent) is kept so a planner can
still sample within what was seen (e.g. translations in the table plane). Each spanning vector is
signed so that its largest entry is positive (an SVD leaves the sign open).
"""

from __future__ import annotations

import numpy as np

from .. import se3
from ..documents import AffordanceAxis, PossibleAffordances
from .settings import DEFAULT, LearnSettings
from .taxonomy import complete_linkage_count, complete_linkage_labels, screw_distance_matrix


def _axes(screws: list[np.ndarray], thetas: list[float], labels: np.ndarray) -> list[AffordanceAxis]:
    out = []
    for k in sorted(set(labels.tolist())):
        idx = np.flatnonzero(labels == k)
        S, _ = se3.average_screws([screws[i] for i in idx], [thetas[i] for i in idx])
        th = [thetas[i] * float(np.sign(screws[i] @ S) or 1.0) for i in idx]
        out.append(AffordanceAxis(screw=S.tolist(), theta_min=float(min(th)), theta_max=float(max(th)), count=len(idx)))
    return out


def _adjoint_many(T: np.ndarray, S: np.ndarray) -> np.ndarray:
    """``Ad(T_n) @ S_n`` for stacks T (N, 4, 4), S (N, 6): ``(R w, p x R w + R v)``."""
    R, p = T[:, :3, :3], T[:, :3, 3]
    w = np.einsum("nij,nj->ni", R, S[:, :3])
    return np.concatenate([w, se3.cross(p, w) + np.einsum("nij,nj->ni", R, S[:, 3:])], axis=1)


def learn_affordances(
    T_starts: list[np.ndarray], effects: list[tuple[np.ndarray, float]], s: LearnSettings = DEFAULT,
    D_manipulandum: np.ndarray | None = None,
) -> PossibleAffordances:
    """Possible affordances from the effects ``(S_man, theta)`` of pose-based demonstrations.

    ``S_man`` is in the manipulandum start frame; its world-frame twin is ``Ad(T_world_start) S_man``.
    ``D_manipulandum``: the screws' :func:`screw_distance_matrix`, when the caller has it already.
    """
    if not effects:
        return PossibleAffordances(frame="none")
    man = [S for S, _ in effects]
    th = [t for _, t in effects]
    T = np.asarray(T_starts, dtype=float)
    Sm = np.asarray(man, dtype=float)
    Sw_all = _adjoint_many(T, Sm)
    world = list(se3.screws_from_twists(Sw_all)[0])
    # the counts decide the frame; only the kept frame's clusters are labelled
    D_m = screw_distance_matrix(man, s) if D_manipulandum is None else D_manipulandum
    D_w = screw_distance_matrix(world, s)
    km, kw = complete_linkage_count(D_m), complete_linkage_count(D_w)
    n = len(effects)
    limit = max(1, int(np.floor(n * s.finite_cluster_share)))
    fin_m, fin_w = km <= limit, kw <= limit
    base = dict(clusters_world=kw, clusters_manipulandum=km)
    if fin_m and (not fin_w or km <= kw):
        return PossibleAffordances(frame="manipulandum", axes=_axes(man, th, complete_linkage_labels(D_m)), **base)
    if fin_w:
        return PossibleAffordances(frame="world", axes=_axes(world, th, complete_linkage_labels(D_w)), **base)
    # both infinite: any pose; keep the span of the world twists seen
    X = Sw_all * np.asarray(th, dtype=float)[:, None]
    _, sv, Vt = np.linalg.svd(X, full_matrices=False)
    keep = sv > s.span_share * sv[0] if sv[0] > 0 else np.zeros_like(sv, dtype=bool)
    basis = Vt[keep]
    # an SVD's singular vectors have no sign of their own: make each one's largest entry positive
    big = np.abs(basis).argmax(axis=1)
    basis = basis * np.sign(basis[np.arange(len(basis)), big])[:, None]
    proj = X @ basis.T
    return PossibleAffordances(
        frame="any",
        span=basis.tolist(),
        span_min=proj.min(axis=0).tolist(),
        span_max=proj.max(axis=0).tolist(),
        **base,
    )

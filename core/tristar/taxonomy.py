"""Task type from the demonstrated effects (section 3.2.3) and the clustering of screw axes."""

from __future__ import annotations

import numpy as np
from scipy.cluster.hierarchy import fcluster, linkage
from scipy.spatial.distance import squareform

from .. import se3
from .settings import DEFAULT, LearnSettings


def in_place(T_start: np.ndarray, T_goal: np.ndarray, s: LearnSettings = DEFAULT) -> bool:
    """Whether a demonstration left the manipulandum where it was (within noise thresholds)."""
    d, a = se3.pose_distance(T_start, T_goal)
    return d < s.in_place_m and a < s.in_place_rad


def effect_from_path(
    T_start: np.ndarray, T_goal: np.ndarray, func_tool: list[np.ndarray], s: LearnSettings = DEFAULT
) -> tuple[np.ndarray, float]:
    """The effect's normalised screw (in the manipulandum start frame) and its angle.

    The start and goal give a rotation only modulo a turn (and the logarithm flips the axis past
    half a turn), so the turning is read from the functional path of the tool, rigid with the
    manipulandum: the step twists of the path, taken in the manipulandum's start frame, are summed
    (all steps of one screw motion share their axis there). With less accumulated rotation than
    ``effect_rotation_min`` the effect is the translation from start to goal.
    """
    F = np.asarray(func_tool, dtype=float)
    xi = se3.adjoint(se3.inv(T_start)) @ se3.log6_many(F[1:] @ se3.inv_many(F[:-1])).sum(axis=0)
    rot = float(np.linalg.norm(xi[:3]))
    if rot >= s.effect_rotation_min:
        return xi / rot, rot
    p = (se3.inv(T_start) @ T_goal)[:3, 3]
    n = float(np.linalg.norm(p))
    if n < 1e-9:
        return np.zeros(6), 0.0
    return np.concatenate([np.zeros(3), p / n]), n


def in_place_many(T_start: np.ndarray, T_goal: np.ndarray, s: LearnSettings = DEFAULT) -> np.ndarray:
    """:func:`in_place` for stacks (N, 4, 4): (N,) bool."""
    d = se3.norms(T_start[:, :3, 3] - T_goal[:, :3, 3])
    a = se3.norms(se3.so3_log(np.transpose(T_start[:, :3, :3], (0, 2, 1)) @ T_goal[:, :3, :3]))
    return (d < s.in_place_m) & (a < s.in_place_rad)


def effects_from_step_sums(T_start: np.ndarray, T_goal: np.ndarray, sums: np.ndarray,
                           s: LearnSettings = DEFAULT) -> list[tuple[np.ndarray, float]]:
    """:func:`effect_from_path` for N demonstrations at once, from each functional path's summed
    spatial step twists ``sums`` (N, 6) (world frame) and the manipulandum's start and goal (N, 4, 4)."""
    R, p = T_start[:, :3, :3], T_start[:, :3, 3]
    Rt = np.transpose(R, (0, 2, 1))
    w, v = sums[:, :3], sums[:, 3:]
    # Ad(inv(T_start)) (w, v) = (R^T w, R^T (v - p x w))
    xi = np.concatenate([np.einsum("nij,nj->ni", Rt, w), np.einsum("nij,nj->ni", Rt, v - se3.cross(p, w))], axis=1)
    rot = se3.norms(xi[:, :3])
    rel = np.einsum("nij,nj->ni", Rt, T_goal[:, :3, 3] - p)
    d = np.sqrt(np.add.reduce(rel * rel, axis=1))
    turn = rot >= s.effect_rotation_min
    moved = d >= 1e-9
    S = np.zeros((len(xi), 6))
    S[turn] = xi[turn] / rot[turn, None]
    tr = ~turn & moved
    S[tr, 3:] = rel[tr] / d[tr, None]
    th = np.where(turn, rot, np.where(moved, d, 0.0)).tolist()
    return list(zip(S, th))


def screw_distance_matrix(screws: list[np.ndarray], s: LearnSettings = DEFAULT) -> np.ndarray:
    """Pairwise distances of normalised screws, scaled so 1 is the clustering threshold.

    Rotations and translations never share a cluster; for a pair of the same kind the distance is
    the larger of the omega and v Euclidean distances, each over its threshold.
    """
    S = np.asarray(screws, dtype=float).reshape(-1, 6)
    rot = se3.norms(S[:, :3]) > 0.5
    dw = se3.norms(S[:, None, :3] - S[None, :, :3])
    dv = se3.norms(S[:, None, 3:] - S[None, :, 3:])
    tv = np.where(rot[:, None] & rot[None, :], s.cluster_v_rotation, s.cluster_v_translation)
    D = np.maximum(dw / s.cluster_omega, dv / tv)
    D[rot[:, None] != rot[None, :]] = 1e6
    np.fill_diagonal(D, 0.0)
    return D


def cluster_screws(screws: list[np.ndarray], s: LearnSettings = DEFAULT) -> np.ndarray:
    """Cluster labels (0-based) of normalised screw axes: complete linkage, cut at distance 1.

    Complete linkage bounds each cluster's diameter, so effects spread evenly over many directions
    do not chain into one cluster. When no pair is farther apart than 1, every merge is within the
    cut and there is one cluster (labels all 0, as scipy's); otherwise scipy's ``linkage`` and
    ``fcluster`` number the clusters (in the order of their tree).
    """
    if len(screws) <= 1:
        return np.zeros(len(screws), dtype=int)
    return complete_linkage_labels(screw_distance_matrix(screws, s))


def complete_linkage_labels(D: np.ndarray) -> np.ndarray:
    """:func:`cluster_screws`' labels from the distance matrix (n, n)."""
    if len(D) <= 1 or D.max() <= 1.0:
        return np.zeros(len(D), dtype=int)
    return _scipy_labels(D)


def _scipy_labels(D: np.ndarray) -> np.ndarray:
    Z = linkage(squareform(D, checks=False), method="complete")
    return fcluster(Z, t=1.0, criterion="distance") - 1


def cluster_count(screws: list[np.ndarray], s: LearnSettings = DEFAULT) -> int:
    """How many clusters :func:`cluster_screws` finds, without building the whole tree.

    Complete linkage merges, step by step, the two clusters whose farthest members are closest;
    the heights only grow, so the clusters at the cut are those left when the closest pair is
    farther apart than 1. That greedy loop (only the merges below the cut, on the distance
    matrix, max-updated) gives scipy's tree whenever each step's closest pair is unique; a tie
    (several pairs at the same distance) goes to scipy, whose tie-breaking decides it.
    """
    n = len(screws)
    if n <= 1:
        return n
    return complete_linkage_count(screw_distance_matrix(screws, s))


def complete_linkage_count(D: np.ndarray) -> int:
    """Clusters of complete linkage cut at 1 on a distance matrix (n, n) (see :func:`cluster_count`)."""
    n = len(D)
    if n <= 1:
        return n
    if D.max() <= 1.0:
        return 1
    E = np.array(D, dtype=float)
    np.fill_diagonal(E, np.inf)
    k = n
    while k > 1:
        f = int(E.argmin())
        v = E.flat[f]
        if v > 1.0:
            break
        if np.count_nonzero(E == v) > 2:  # the closest pair is not unique (E is symmetric)
            return int(_scipy_labels(D).max()) + 1
        i, j = divmod(f, n)
        row = np.maximum(E[i], E[j])
        E[i], E[:, i] = row, row
        E[i, i] = np.inf
        E[j], E[:, j] = np.inf, np.inf
        k -= 1
    return k

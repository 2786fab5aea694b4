"""Learning and sampling a class of contact poses (section 3.2.3).

A class is ``T_tool_man(theta) = origin @ exp(axis * theta)``: the manipulandum in the tool frame
at the start of the functional part, rotated about an axis (in the origin's manipulandum frame)
by any of a set of angles: one angle (unique), a few (discrete) or a range.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy import stats

from .. import se3
from .settings import DEFAULT, LearnSettings

TWO_PI = 2.0 * np.pi


@dataclass
class ContactClassResult:
    """A learned class: origin (4x4), axis (6), kind, angles (rad), and how many poses were used."""

    origin: np.ndarray
    axis: np.ndarray
    kind: str
    angles: list[float]
    used: int
    dropped: int
    #: the origin's quaternion ``[x, y, z, w]`` (w >= 0), as the mean that made it gave it
    origin_quaternion: np.ndarray | None = None


def _mean_pose(Ts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``se3.average_poses(Ts)`` and its quaternion (the mean's own, not read back from the matrix)."""
    p, q = se3.average_pq_many(Ts[None])
    return se3.transforms_from_pq(p, q)[0], q[0]


def _wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % TWO_PI - np.pi


def _circular_mean(a: np.ndarray) -> float:
    n = len(a)  # np.mean of a 1-D float array is its add.reduce over n (the same floats)
    return float(np.arctan2(np.add.reduce(np.sin(a)) / n, np.add.reduce(np.cos(a)) / n))


def _unwrap_after_largest_gap(a: np.ndarray) -> np.ndarray:
    """Angles on the circle, unrolled to a line starting just after their largest gap."""
    s = np.sort(np.mod(a, TWO_PI))
    gaps = np.diff(np.concatenate([s, [s[0] + TWO_PI]]))
    k = int(np.argmax(gaps))
    start = s[(k + 1) % len(s)]
    return np.sort(np.mod(a - start, TWO_PI) + start)


def _signed_angle(C0_inv_Ci: np.ndarray, axis: np.ndarray) -> float:
    """Angle of a relative pose about ``axis`` (its rotation projected on omega)."""
    w = se3.so3_log(C0_inv_Ci[:3, :3])
    return float(w @ axis[:3])


@lru_cache(maxsize=64)
def _sqrt_below(t: float) -> float:
    """The smallest float y with ``sqrt(y) >= t`` (t > 0): ``sqrt(max(0, x)) < t`` exactly when
    ``x < _sqrt_below(t)``, since numpy's sqrt is correctly rounded and so never decreases."""
    y = float(t) * float(t)
    while np.sqrt(y) >= t:  # step down to the last y below the crossing ...
        y = float(np.nextafter(y, 0.0))
    while np.sqrt(y) < t:  # ... then up to the first y at or past it
        y = float(np.nextafter(y, np.inf))
    return y


@lru_cache(maxsize=64)
def _pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.triu_indices(n, k=1)``, made once per n (read-only)."""
    ii, jj = np.triu_indices(n, k=1)
    ii.flags.writeable = False
    jj.flags.writeable = False
    return ii, jj


def _majority_axis(contacts: list[np.ndarray], s: LearnSettings) -> tuple[np.ndarray | None, np.ndarray, np.ndarray]:
    """The axis most pairwise rotations share, per pose the share of its pairs agreeing with it,
    and the rotations' exponential coordinates from the first pose to each other one (n - 1, 3):
    the pairs (0, j) come first in ``np.triu_indices`` order."""
    n = len(contacts)
    C = np.asarray(contacts, dtype=float)
    ii, jj = _pairs(n)
    xis = se3.log6_many(se3.inv_many(C)[ii] @ C[jj])
    th = se3.norms(xis[:, :3])
    sel = th >= s.contact_same_rad
    if not sel.any():
        return None, np.ones(n), xis[:n - 1, :3]
    A = xis[sel] / th[sel, None]
    # lines: S and -S alike; the axis with most agreeing neighbours wins
    # sqrt(max(0, 2 - 2|dot|)) < contact_axis_omega, as one comparison (see _sqrt_below)
    below = _sqrt_below(s.contact_axis_omega)
    dots = np.abs(A[:, :3] @ A[:, :3].T)
    agree = 2.0 - 2.0 * dots < below
    best = int(np.argmax(agree.sum(axis=1)))
    members = A[agree[best]]
    axis, _ = se3.average_screws(members)
    ok = (2.0 - 2.0 * np.abs(A[:, :3] @ axis[:3]) < below).astype(float)
    oi, oj = ii[sel], jj[sel]
    # per pose: its pairs, and those agreeing (counts, so exact in any order)
    total = np.bincount(oi, minlength=n) + np.bincount(oj, minlength=n)
    votes = np.bincount(oi, weights=ok, minlength=n) + np.bincount(oj, weights=ok, minlength=n)
    share = np.where(total > 0, votes / np.maximum(total, 1), 1.0)
    return axis, share, xis[:n - 1, :3]


def rotation_axis(S: np.ndarray) -> np.ndarray:
    """The screw ``S`` (6,) (unit rotation part) made a pure rotation about the same line: its pitch
    ``w . v`` removed from the moment, ``v - (w . v) w``.

    The poses of a contact class are one another turned about a line, so its axis has no pitch. The
    average of noisy pairwise screws has a small one (millimetres per radian), and an angle's turn then
    also slides along the axis by pitch x angle: a class member at 6.24 rad (the same turn as -0.04 rad)
    slid 6 cm (the push skill of seed 2 at paper realism, whose contact came out a 5.6 degree range).
    """
    w, v = S[:3], S[3:]
    return np.concatenate([w, v - (w @ v) * w])


def learn_contact_class(contacts: list[np.ndarray] | np.ndarray, s: LearnSettings = DEFAULT) -> ContactClassResult:
    """The class of contact poses behind demonstrated ``T_tool_man`` poses.

    1. Pairwise relative poses give rotation axes; poses whose axes mostly disagree with the
       majority axis are dropped. The majority axis is taken as a line (:func:`rotation_axis`: no pitch). No pair turning more than ``contact_same_rad``: unique.
    2. Angles about the axis are measured from the first valid pose (the paper's origin).
    3. Angles spread less than ``contact_same_rad``: unique. Otherwise, a Kolmogorov-Smirnov test
       against the uniform distribution on the full circle, then on [min, max], keeps a range
       when it cannot reject uniformity; otherwise DBSCAN clusters give discrete angles.
    4. The origin is re-estimated as the average of every valid pose turned back to its class
       member, which averages the demonstration noise out.
    """
    n = len(contacts)
    if n == 0:
        raise ValueError("contacts: expected at least one contact pose, got none")
    C_all = np.asarray(contacts, dtype=float)  # (n, 4, 4), converted once
    axis, share, w0 = _majority_axis(C_all, s)
    if axis is not None:
        axis = rotation_axis(axis)
    if axis is None:
        T, q = _mean_pose(C_all)
        return ContactClassResult(T, np.array([0, 0, 1.0, 0, 0, 0]), "unique", [0.0], n, 0, q)
    kept = share >= s.contact_agree_share
    keep = C_all[kept]
    dropped = n - len(keep)
    if len(keep) < 2:
        keep, kept, dropped = C_all, np.ones(n, dtype=bool), 0
    if kept[0]:  # measured from the first pose: its pairs' rotations are already known
        angles = np.concatenate([[0.0], w0[kept[1:]] @ axis[:3]])
    else:
        angles = se3.so3_log((se3.inv(keep[0]) @ keep)[:, :3, :3]) @ axis[:3]
    line = _unwrap_after_largest_gap(angles)
    kind, values = _classify_angles(line, s)
    if kind == "unique":
        T, q = _mean_pose(keep)
        return ContactClassResult(T, axis, kind, [0.0], len(keep), dropped, q)
    # re-estimate the origin: each pose turned back by the angle of the class member it stands for
    if kind == "range":
        members = angles
    else:
        vals = np.array(values)
        members = vals[np.argmin(np.abs(_wrap(angles[:, None] - vals[None, :])), axis=1)]
    origin, q = _mean_pose(keep @ se3.exp6_many(-members[:, None] * axis[None, :]))
    return ContactClassResult(origin, axis, kind, [float(v) for v in values], len(keep), dropped, q)


def kuiper_uniform_pvalue(u: np.ndarray) -> float:
    """p-value of Kuiper's test of points in [0, 1) against the uniform distribution on the circle.

    Kuiper's statistic is the Kolmogorov-Smirnov test made invariant to where the circle is cut,
    which angles need (asymptotic distribution with Stephens' small-sample correction).
    """
    x = np.sort(np.asarray(u, dtype=float))
    n = len(x)
    i = np.arange(1, n + 1)
    V = float(np.max(i / n - x) + np.max(x - (i - 1) / n))
    lam = (np.sqrt(n) + 0.155 + 0.24 / np.sqrt(n)) * V
    if not lam > 0.4:
        return 1.0
    j = np.arange(1, 101)
    q = 2.0 * np.sum((4.0 * j**2 * lam**2 - 1.0) * np.exp(-2.0 * j**2 * lam**2))
    return float(min(1.0, max(0.0, q)))


def ks_uniform_pvalue(x: np.ndarray, loc: float, scale: float) -> float:
    """p-value of the two-sided one-sample Kolmogorov-Smirnov test of ``x`` against the uniform
    distribution on ``[loc, loc + scale]``: ``scipy.stats.kstest``'s exact method (its choice for
    these sizes), without building a frozen distribution (that cost ~1.5 ms a call, a fifth of learning)."""
    u = np.clip((np.sort(np.asarray(x, dtype=float)) - loc) / scale, 0.0, 1.0)
    n = len(u)
    i = np.arange(1, n + 1)
    D = max(float(np.max(i / n - u)), float(np.max(u - (i - 1) / n)))
    return float(np.clip(stats.kstwo.sf(D, n), 0.0, 1.0))


def ks_uniform_keeps(x: np.ndarray, loc: float, scale: float, alpha: float) -> bool:
    """``ks_uniform_pvalue(x, loc, scale) > alpha``, without the exact p-value where the
    Dvoretzky-Kiefer-Wolfowitz inequality (Massart's constant) already rejects: for n points and
    the statistic D, ``P(D_n >= D) <= 2 exp(-2 n D^2)``, so a bound below half of ``alpha`` puts
    the p-value below ``alpha`` (e.g. two contact angles half a turn apart: D ~ 0.5, bound ~1e-4).
    The exact p-value (scipy's ``kstwo``, ~0.3 ms) is computed only when the bound cannot decide."""
    u = np.clip((np.sort(np.asarray(x, dtype=float)) - loc) / scale, 0.0, 1.0)
    n = len(u)
    i = np.arange(1, n + 1)
    D = max(float(np.max(i / n - u)), float(np.max(u - (i - 1) / n)))
    if 2.0 * np.exp(-2.0 * n * D * D) < 0.5 * alpha:
        return False
    return float(np.clip(stats.kstwo.sf(D, n), 0.0, 1.0)) > alpha


def largest_gap_pvalue(g: float, n: int) -> float:
    """P(largest gap >= g) for n points uniform on a circle of circumference 1 (Fisher's gap test)."""
    from math import comb

    total = 0.0
    for k in range(1, int(np.floor(1.0 / g)) + 1 if g > 0 else n + 1):
        if k > n:
            break
        total += (-1) ** (k + 1) * comb(n, k) * (1.0 - k * g) ** (n - 1)
    return float(min(1.0, max(0.0, total)))


def _classify_angles(line: np.ndarray, s: LearnSettings) -> tuple[str, list[float]]:
    """Kind and angles of unrolled contact angles (see :func:`learn_contact_class`)."""
    spread = float(line[-1] - line[0])
    if spread < s.contact_same_rad:
        return "unique", [float(np.mean(line))]
    if len(line) >= 5:
        gaps = np.diff(np.concatenate([line, [line[0] + TWO_PI]]))
        if kuiper_uniform_pvalue(np.mod(line, TWO_PI) / TWO_PI) > s.ks_alpha and largest_gap_pvalue(gaps.max() / TWO_PI, len(line)) > s.gap_alpha:
            return "range", [0.0, TWO_PI]
        if ks_uniform_keeps(line, float(line[0]), spread, s.ks_alpha):
            return "range", [float(line[0]), float(line[-1])]
    labels = dbscan_sorted_1d(line, s.dbscan_eps, max(2, len(line) // 10))
    values = [_circular_mean(line[labels == k]) for k in sorted(set(labels) - {-1})]
    if not values:
        values = [float(np.mean(line))]
    if len(values) == 1:
        return "unique", values
    return "discrete", values


def dbscan_sorted_1d(x: np.ndarray, eps: float, min_samples: int) -> np.ndarray:
    """scikit-learn's ``DBSCAN(eps, min_samples).fit_predict`` for sorted 1-D points (n,), in closed
    form: core points have ``min_samples`` points (themselves included) within ``eps``; runs of
    core points no more than ``eps`` apart are clusters, numbered left to right; a border point
    joins the leftmost cluster with a core point within ``eps`` (the one DBSCAN's scan in index
    order reaches first); the rest are noise (-1). (The estimator's set-up cost ~10x the work.)"""
    x = np.asarray(x, dtype=float)
    count = np.searchsorted(x, x + eps, side="right") - np.searchsorted(x, x - eps, side="left")
    core = np.flatnonzero(count >= min_samples)
    labels = np.full(len(x), -1)
    if core.size == 0:
        return labels
    cid = np.cumsum(np.concatenate([[True], np.diff(x[core]) > eps])) - 1
    labels[core] = cid
    xc = x[core]
    first = np.searchsorted(xc, x - eps, side="left")  # leftmost core point at or right of x - eps
    reach = (first < len(xc)) & (xc[np.minimum(first, len(xc) - 1)] <= x + eps)
    border = (labels == -1) & reach
    labels[border] = cid[first[border]]
    return labels


def sample_angles(kind: str, angles: list[float], step: float = DEFAULT.range_step) -> np.ndarray:
    """Angles to try when applying: the discrete values, or the range sampled every ``step``."""
    if kind != "range":
        return np.asarray(angles, dtype=float)
    lo, hi = angles
    if hi - lo >= TWO_PI - 1e-9:
        return lo + np.arange(int(round(TWO_PI / step))) * step
    n = int(np.floor((hi - lo) / step + 1e-9)) + 1
    return lo + np.arange(n) * step


def contact_poses(origin: np.ndarray, axis: np.ndarray, thetas: np.ndarray) -> np.ndarray:
    """``origin @ exp(axis * theta)`` for each angle: (N, 4, 4) contact poses T_tool_man."""
    return np.einsum("ij,njk->nik", origin, se3.se3_exp_many(axis, thetas))

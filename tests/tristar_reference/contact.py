"""Learning and sampling a class of contact poses (section 3.2.3).

A class is ``T_tool_man(theta) = origin @ exp(axis * theta)``: the manipulandum in the tool frame
at the start of the functional part, rotated about an axis (in the origin's manipulandum frame)
by any of a set of angles: one angle (unique), a few (discrete) or a range.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import stats
from sklearn.cluster import DBSCAN

from tooluse.core import se3
from tooluse.core.tristar.settings import DEFAULT, LearnSettings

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


def _wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % TWO_PI - np.pi


def _circular_mean(a: np.ndarray) -> float:
    return float(np.arctan2(np.mean(np.sin(a)), np.mean(np.cos(a))))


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


def _majority_axis(contacts: list[np.ndarray], s: LearnSettings) -> tuple[np.ndarray | None, np.ndarray]:
    """The axis most pairwise rotations share, and per pose the share of its pairs agreeing with it."""
    n = len(contacts)
    C = np.asarray(contacts, dtype=float)
    ii, jj = np.triu_indices(n, k=1)
    xis = se3.log6_many(se3.inv_many(C)[ii] @ C[jj])
    th = np.linalg.norm(xis[:, :3], axis=1)
    sel = th >= s.contact_same_rad
    axes = list(xis[sel] / th[sel, None])
    owners = list(zip(ii[sel].tolist(), jj[sel].tolist()))
    if not axes:
        return None, np.ones(n)
    A = np.array(axes)
    # lines: S and -S alike; the axis with most agreeing neighbours wins
    dots = np.abs(A[:, :3] @ A[:, :3].T)
    agree = np.sqrt(np.maximum(0.0, 2.0 - 2.0 * dots)) < s.contact_axis_omega
    best = int(np.argmax(agree.sum(axis=1)))
    members = A[agree[best]]
    axis, _ = se3.average_screws(members)
    ok = np.abs(A[:, :3] @ axis[:3])
    ok = np.sqrt(np.maximum(0.0, 2.0 - 2.0 * ok)) < s.contact_axis_omega
    votes, total = np.zeros(n), np.zeros(n)
    for (i, j), good in zip(owners, ok):
        for k in (i, j):
            total[k] += 1
            votes[k] += good
    share = np.where(total > 0, votes / np.maximum(total, 1), 1.0)
    return axis, share


def learn_contact_class(contacts: list[np.ndarray], s: LearnSettings = DEFAULT) -> ContactClassResult:
    """The class of contact poses behind demonstrated ``T_tool_man`` poses.

    1. Pairwise relative poses give rotation axes; poses whose axes mostly disagree with the
       majority axis are dropped. No pair turning more than ``contact_same_rad``: unique.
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
    axis, share = _majority_axis(contacts, s)
    if axis is not None:  # a line, no pitch (the method's rule since stop 20: contact.rotation_axis)
        axis = np.concatenate([axis[:3], axis[3:] - (axis[:3] @ axis[3:]) * axis[:3]])
    if axis is None:
        return ContactClassResult(se3.average_poses(np.array(contacts)), np.array([0, 0, 1.0, 0, 0, 0]), "unique", [0.0], n, 0)
    keep = [c for c, sh in zip(contacts, share) if sh >= s.contact_agree_share]
    dropped = n - len(keep)
    if len(keep) < 2:
        keep, dropped = list(contacts), 0
    C0 = keep[0]
    C0_inv = se3.inv(C0)
    angles = np.array([_signed_angle(C0_inv @ C, axis) for C in keep])
    line = _unwrap_after_largest_gap(angles)
    kind, values = _classify_angles(line, s)
    if kind == "unique":
        return ContactClassResult(se3.average_poses(np.array(keep)), axis, kind, [0.0], len(keep), dropped)
    # re-estimate the origin: each pose turned back by the angle of the class member it stands for
    if kind == "range":
        members = angles
    else:
        vals = np.array(values)
        members = np.array([vals[int(np.argmin(np.abs(_wrap(a - vals))))] for a in angles])
    origin = se3.average_poses(np.array([C @ se3.se3_exp(axis, -m) for C, m in zip(keep, members)]))
    return ContactClassResult(origin, axis, kind, [float(v) for v in values], len(keep), dropped)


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
    j = np.arange(1, 101)
    q = 2.0 * np.sum((4.0 * j**2 * lam**2 - 1.0) * np.exp(-2.0 * j**2 * lam**2))
    return float(min(1.0, max(0.0, q))) if lam > 0.4 else 1.0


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
        part = stats.kstest(line, stats.uniform(loc=line[0], scale=spread).cdf)
        if part.pvalue > s.ks_alpha:
            return "range", [float(line[0]), float(line[-1])]
    labels = DBSCAN(eps=s.dbscan_eps, min_samples=max(2, len(line) // 10)).fit_predict(line.reshape(-1, 1))
    values = [_circular_mean(line[labels == k]) for k in sorted(set(labels) - {-1})]
    if not values:
        values = [float(np.mean(line))]
    if len(values) == 1:
        return "unique", values
    return "discrete", values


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

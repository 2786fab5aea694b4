"""Grouping keyframes into screw segments and finding the trajectory's components (section 3.2.3)."""

from __future__ import annotations

from dataclasses import dataclass
from math import sqrt

import numpy as np

from .. import se3
from .settings import DEFAULT, LearnSettings


@dataclass
class Segment:
    """Consecutive keyframes ``start..end`` (indices) moved along one body screw.

    ``screw`` is the normalised body screw (omega, v) averaged over the steps, ``theta`` the summed
    angle (rad, or m for a translation).
    """

    start: int
    end: int
    screw: np.ndarray
    theta: float

    @property
    def rotational(self) -> bool:
        return bool(np.linalg.norm(self.screw[:3]) > 0.5)


#: kinds of steps as :func:`classify_steps` gives them with ``codes=True``
KIND_CODES = {"pause": 0, "rotation": 1, "translation": 2}
_CODE_ROT, _CODE_TR = KIND_CODES["rotation"], KIND_CODES["translation"]
_KIND_NAMES = np.array(["pause", "rotation", "translation"])


def step_screw(T_a: np.ndarray, T_b: np.ndarray, s: LearnSettings = DEFAULT) -> tuple[np.ndarray, float, str]:
    """Body screw from keyframe a to b, classified as ``rotation``, ``translation`` or ``pause``.

    A step that turns less than ``s.step_rotation_min`` is a translation: its omega would be noise,
    so its axis is the unit direction of its displacement in frame a.
    """
    xi = se3.log6(se3.inv(T_a) @ T_b)
    rot = float(np.linalg.norm(xi[:3]))
    if rot >= s.step_rotation_min:
        return xi / rot, rot, "rotation"
    d = (se3.inv(T_a) @ T_b)[:3, 3]
    n = float(np.linalg.norm(d))
    if n < s.pause_m:
        return np.zeros(6), 0.0, "pause"
    return np.concatenate([np.zeros(3), d / n]), n, "translation"


def similar(S1: np.ndarray, kind1: str, S2: np.ndarray, kind2: str, s: LearnSettings = DEFAULT) -> bool:
    """Whether two normalised screws describe the same motion primitive (omega and v distances)."""
    if kind1 != kind2:
        return False
    d = S1 - S2
    dw, dv = float(np.sqrt(d[:3] @ d[:3])), float(np.sqrt(d[3:] @ d[3:]))
    if kind1 == "translation":
        return dv < s.merge_direction
    return dw < s.merge_omega and dv < s.merge_v_rot


def classify_steps(rel: np.ndarray, s: LearnSettings = DEFAULT, xis: np.ndarray | None = None,
                   codes: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`step_screw` for a stack of relative poses ``inv(T_a) @ T_b`` (M, 4, 4) in one batch:
    normalised screws (M, 6), angles (M,) and kinds (M,) (``rotation``, ``translation``, ``pause``;
    with ``codes``, as :data:`KIND_CODES`' integers). ``xis``: the poses' ``se3.log6_many``, when
    the caller computed it in a larger batch."""
    rel = np.asarray(rel, dtype=float).reshape(-1, 4, 4)
    if xis is None:
        xis = se3.log6_many(rel)
    rot = se3.norms(xis[:, :3])
    d = rel[:, :3, 3]
    n = se3.norms(d)
    is_rot = rot >= s.step_rotation_min
    is_pause = ~is_rot & (n < s.pause_m)
    S = np.zeros((len(rel), 6))
    S[is_rot] = xis[is_rot] / rot[is_rot, None]
    tr = ~is_rot & ~is_pause
    S[tr, 3:] = d[tr] / n[tr, None]
    th = np.where(is_rot, rot, np.where(is_pause, 0.0, n))
    if codes:
        return S, th, np.where(is_rot, _CODE_ROT, np.where(is_pause, 0, _CODE_TR)).astype(np.int8)
    kind = np.where(is_rot, "rotation", np.where(is_pause, "pause", "translation"))
    return S, th, kind


def step_screws(keys: list[np.ndarray] | np.ndarray, s: LearnSettings = DEFAULT) -> list[tuple[np.ndarray, float, str]]:
    """:func:`step_screw` for every consecutive pair of keyframes, computed in one batch."""
    K = np.asarray(keys, dtype=float)
    if len(K) < 2:
        return []
    S, th, kind = classify_steps(se3.inv_many(K[:-1]) @ K[1:], s)
    return [(S[i], float(th[i]), str(kind[i])) for i in range(len(th))]


def similar_lists(S1: list[float], kind1: str, S2: list[float], kind2: str, s: LearnSettings = DEFAULT) -> bool:
    """:func:`similar` on plain float lists (the grouping scan runs on Python floats: no per-step
    numpy calls)."""
    if kind1 != kind2:
        return False
    a0, a1, a2, a3, a4, a5 = S1
    b0, b1, b2, b3, b4, b5 = S2
    dv = sqrt((a3 - b3) * (a3 - b3) + (a4 - b4) * (a4 - b4) + (a5 - b5) * (a5 - b5))
    if kind1 == "translation":
        return dv < s.merge_direction
    dw = sqrt((a0 - b0) * (a0 - b0) + (a1 - b1) * (a1 - b1) + (a2 - b2) * (a2 - b2))
    return dw < s.merge_omega and dv < s.merge_v_rot


def _normalise(xi: list[float], kind: str) -> tuple[list[float], float]:
    """Normalised screw and angle of a summed twist of one kind (fast path of screw_from_twist)."""
    x0, x1, x2, x3, x4, x5 = xi
    n = sqrt(x0 * x0 + x1 * x1 + x2 * x2) if kind == "rotation" else sqrt(x3 * x3 + x4 * x4 + x5 * x5)
    return ([x0 / n, x1 / n, x2 / n, x3 / n, x4 / n, x5 / n], n) if n > 0 else ([0.0] * 6, 0.0)


def group_steps(S: np.ndarray, th: np.ndarray, kind: np.ndarray, s: LearnSettings = DEFAULT) -> list[Segment]:
    """Merge consecutive steps (screws (M, 6), angles (M,), kinds (M,)) with similar body screws into
    segments (average axis, summed angle): the scan of :func:`group_keyframes`."""
    segments: list[Segment] = []
    xi_sum = [0.0] * 6
    cur = ""
    start = 0
    Sl, thl, kl = S.tolist(), th.tolist(), kind.tolist()
    for i in range(len(thl)):
        k = kl[i]
        if k == "pause":
            continue
        Si, ti = Sl[i], thl[i]
        if cur:
            S_avg, th_avg = _normalise(xi_sum, cur)
            if similar_lists(S_avg, cur, Si, k, s):
                xi_sum = [xi_sum[0] + Si[0] * ti, xi_sum[1] + Si[1] * ti, xi_sum[2] + Si[2] * ti,
                          xi_sum[3] + Si[3] * ti, xi_sum[4] + Si[4] * ti, xi_sum[5] + Si[5] * ti]
                continue
            segments.append(Segment(start, i, np.array(S_avg), th_avg))
            start = i
        xi_sum, cur = [Si[0] * ti, Si[1] * ti, Si[2] * ti, Si[3] * ti, Si[4] * ti, Si[5] * ti], k
    if cur:
        S_avg, th_avg = _normalise(xi_sum, cur)
        segments.append(Segment(start, len(thl), np.array(S_avg), th_avg))
    return segments


def group_keyframes(keys: list[np.ndarray] | np.ndarray, s: LearnSettings = DEFAULT) -> list[Segment]:
    """Merge consecutive steps with similar body screws into segments (average axis, summed angle).

    Pauses (steps that neither move nor turn) join the segment they follow. Each new step is
    compared with the running average of the current segment (the normalised sum of its twists),
    so slow drift is not chained.
    """
    K = np.asarray(keys, dtype=float)
    if len(K) < 2:
        return []
    return group_steps(*classify_steps(se3.inv_many(K[:-1]) @ K[1:], s), s)



def similar_rows(A: np.ndarray, B: np.ndarray, rot: np.ndarray, s: LearnSettings) -> np.ndarray:
    """:func:`similar_lists` for rows of screws A, B (..., 6) of one kind each (``rot``: rotation),
    with the same floating-point operations in the same order."""
    d = A - B
    d2 = d * d
    dv = np.sqrt(d2[..., 3] + d2[..., 4] + d2[..., 5])
    dw = np.sqrt(d2[..., 0] + d2[..., 1] + d2[..., 2])
    return np.where(rot, (dw < s.merge_omega) & (dv < s.merge_v_rot), dv < s.merge_direction)


def _normalise_rows(P: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_normalise` for rows of summed twists P (..., 6), ``rot`` per row."""
    Q = np.where(rot[..., None], P[..., :3], P[..., 3:])
    n = np.sqrt(Q[..., 0] * Q[..., 0] + Q[..., 1] * Q[..., 1] + Q[..., 2] * Q[..., 2])
    pos = n > 0
    return np.where(pos[..., None], P / np.where(pos, n, 1.0)[..., None], 0.0), np.where(pos, n, 0.0)


def group_steps_many(S: np.ndarray, th: np.ndarray, kind: np.ndarray, rows: list[np.ndarray],
                     s: LearnSettings = DEFAULT) -> list[list[Segment]]:
    """:func:`group_steps` of many step sequences, bit for bit: ``rows[b]`` indexes the steps of
    sequence b in the screws ``S`` (N, 6), angles ``th`` (N,) and kinds ``kind`` (N,) (names, or
    :data:`KIND_CODES`).

    Guess, then check, all sequences at once. Pauses never start a segment and add nothing, so
    only the moving steps matter. The guess: a segment starts wherever a step differs in kind
    from the one before or is not similar to it. The check replays the scan on the guess: each
    guessed segment's prefix sums by one cumulative sum (from zero, in the scan's order of
    additions), every step compared with its segment's average before it (must be similar) and
    each next segment's first step with the whole segment's average (must not be). A sequence
    whose guess passes has exactly the scan's segments; any other runs the scan itself.
    """
    B = len(rows)
    out: list[list[Segment] | None] = [None] * B
    lens = [len(r) for r in rows]
    kind = np.asarray(kind)
    if kind.dtype.kind in "iu":  # codes (classify_steps(..., codes=True)); names only for the scan
        code_all = kind
    else:
        code_all = np.where(kind == "rotation", _CODE_ROT, np.where(kind == "translation", _CODE_TR, 0))
    idx = np.concatenate(rows).astype(int) if sum(lens) else np.zeros(0, dtype=int)
    owner = np.repeat(np.arange(B), lens)
    local = np.arange(len(idx)) - np.repeat(np.cumsum(lens) - lens, lens)  # each step's index in its sequence
    mv = code_all[idx] > 0
    idx, owner, local = idx[mv], owner[mv], local[mv]
    for b in set(range(B)) - set(owner.tolist()):
        out[b] = []  # nothing moves: no segment
    if len(idx):
        N = len(idx)
        Sm, thm, cm = S[idx], th[idx], code_all[idx]
        rot_m = cm == _CODE_ROT
        new_block = np.empty(N, dtype=bool)
        new_block[0] = True
        new_block[1:] = owner[1:] != owner[:-1]
        brk = new_block.copy()
        brk[1:] |= (cm[1:] != cm[:-1]) | ~similar_rows(Sm[:-1], Sm[1:], rot_m[1:], s)
        first = np.flatnonzero(brk)  # guessed segments' first moving steps
        seg = np.cumsum(brk) - 1
        pos = np.arange(N) - first[seg]
        # each guessed segment's prefix sums from zero: padded (position, segment, 6), summed
        # along positions (the scan's additions in its order: x + y == y + x), read back at the steps
        gi = np.full((int(pos.max()) + 1, len(first)), N)
        gi[pos, seg] = np.arange(N)
        X = np.concatenate([Sm * thm[:, None], np.zeros((1, 6))])  # the scan's S_i * theta_i
        Xp = X[gi]
        flat = Xp.reshape(len(Xp), -1)
        for t in range(1, len(flat)):  # a running sum along positions, row by row (numpy's
            flat[t] += flat[t - 1]  # cumsum along a leading axis is 2-3x slower here)
        P = Xp[pos, seg]
        rot_seg = rot_m[first][seg]  # a segment's kind: its first step's
        A, n = _normalise_rows(P, rot_seg)
        # the scan's test of step j against the average through j - 1, with j - 1's segment's kind
        sim = (cm[1:] == cm[first][seg[:-1]]) & similar_rows(A[:-1], Sm[1:], rot_seg[:-1], s)
        wrong = (brk[1:] == sim) & ~new_block[1:]  # merged where the scan splits, or split where it merges
        bad = np.zeros(B, dtype=bool)
        bad[owner[1:][wrong]] = True
        ends = np.concatenate([first[1:] - 1, [N - 1]])
        A_end, n_end = A[ends], n[ends].tolist()
        seg_owner, starts = owner[first].tolist(), local[first].tolist()
        for q, b in enumerate(seg_owner):
            if bad[b]:
                continue
            if out[b] is None:
                out[b] = []
            segs = out[b]
            if segs:
                segs[-1].end = starts[q]
            segs.append(Segment(0 if not segs else starts[q], lens[b], A_end[q], n_end[q]))
        for b in np.flatnonzero(bad).tolist():
            kb = kind[rows[b]]
            out[b] = group_steps(S[rows[b]], th[rows[b]], _KIND_NAMES[kb] if kb.dtype.kind in "iu" else kb, s)
    return out  # type: ignore[return-value]

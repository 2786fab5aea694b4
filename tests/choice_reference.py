"""Candidate choice for closed-form robots as it was at 14fc0bf (issue 19, session 5's start), verbatim
apart from imports: the anchor of ``tests/test_choice_equivalence.py`` (the faster code must give the
same joints, usable poses, motions and choices, to the bit). The angle wrap (numpy's remainder) and
the youBot's closed form are those of 8e0b463 (issue 19, session 11 made both faster)."""

from __future__ import annotations

from typing import Any

import numpy as np

from tooluse.core import kinematics as kin
from tooluse.core.robot import Robot  # noqa: I001 - before execution (robot re-exports it)
from tooluse.core.execution import CandidateChoice, _Batch, _pad, _report
from tooluse.core.ik import TWO_PI, _atan2

_SINGULAR = 1e-7


def _wrap(a: Array) -> Array:
    return (a + np.pi) % TWO_PI - np.pi

Array = np.ndarray
MAX_BRANCH_STEP_RAD = 1.0


def branch_paths(qb: Array, valid: Array, q0: Array, lower: Array, upper: Array, max_step_rad: float) -> tuple[Array, Array]:
    """Every branch of every pose path as one continuous joint path.

    ``qb`` (K, P, B, n) are the branches of K padded paths of P poses, ``valid`` (K, P, B) their
    existence, ``q0`` (K, n) the configuration each path starts from. Each branch's joints are
    unwrapped along the path (no 2 pi jumps), then shifted by whole turns towards ``q0`` at the path's
    first existing pose and into the limits. A pose is usable when the branch exists there, lies in
    the limits and the branch has not jumped so far: a jump (some joint moving more than
    ``max_step_rad`` from the previous usable pose) means the branch left the reachable set and came
    back elsewhere, and the branch is unusable from there on.
    Returns joints (K, B, P, n) and usable (K, B, P).
    """
    q = np.moveaxis(qb, 2, 1)  # (K, B, P, n)
    ok = np.moveaxis(valid, 2, 1) & np.all(np.isfinite(q), axis=-1)
    q = np.where(np.isnan(q), 0.0, q)  # a missing branch is NaN (nan_to_num: 3 passes more)
    K, B, P, n = q.shape
    if P > 1:  # unwrapped along the path: each step's whole turns taken out (np.unwrap's rule, fewer passes)
        turns = np.round(np.diff(q, axis=2) / TWO_PI)
        q[:, :, 1:] -= TWO_PI * np.cumsum(turns, axis=2, out=turns)
    first = np.argmax(ok, axis=2)  # (K, B)
    q_first = np.take_along_axis(q, first[:, :, None, None], axis=2)[:, :, 0]  # (K, B, n)
    shift = TWO_PI * np.round((q0[:, None, :] - q_first) / TWO_PI)
    q = q + shift[:, :, None, :]
    # per joint, one more turn either way where that puts more of the path's poses in the limits
    turns = np.array([0.0, -TWO_PI, TWO_PI])
    lo, hi, okn = lower - 1e-12, upper + 1e-12, ok[..., None]
    inside = [((q >= lo - t) & (q <= hi - t) & okn).sum(axis=2) for t in turns]  # q + t in the limits
    q = q + turns[np.argmax(np.stack(inside), axis=0)][:, :, None, :]
    ok &= np.all((q >= lower - 1e-12) & (q <= upper + 1e-12), axis=-1)
    q = np.clip(q, lower, upper)
    if not np.isfinite(max_step_rad):  # no step is a jump (the candidates' sampled poses)
        return q, ok
    # jumps: compare each usable pose with the previous usable one (forward-filled)
    idx = np.where(ok, np.arange(P), -1)
    prev = np.maximum.accumulate(np.concatenate([np.full((K, B, 1), -1), idx[:, :, :-1]], axis=2), axis=2)
    has_prev = prev >= 0
    q_prev = np.take_along_axis(q, np.maximum(prev, 0)[..., None], axis=2)
    step = np.abs(q - q_prev).max(axis=-1)
    jumped = np.logical_or.accumulate(ok & has_prev & (step > max_step_rad), axis=2)
    return q, ok & ~jumped


def _path_motion(q: Array, ok: Array, q0: Array) -> Array:
    """Joint motion (...,) along the usable poses ``ok`` (..., P) of paths ``q`` (..., P, n), from ``q0``
    (broadcastable to (..., n)): the sum of absolute joint changes between consecutive usable poses."""
    P = q.shape[-2]
    idx = np.where(ok, np.arange(P), -1)
    prev = np.maximum.accumulate(np.concatenate([np.full(idx.shape[:-1] + (1,), -1), idx[..., :-1]], axis=-1), axis=-1)
    q_prev = np.take_along_axis(q, np.maximum(prev, 0)[..., None], axis=-2)
    q_prev = np.where(prev[..., None] >= 0, q_prev, np.expand_dims(q0, -2))
    return np.where(ok, np.abs(q - q_prev).sum(axis=-1), 0.0).sum(axis=-1)


def _track_branches(robot: Robot, T: Array, lengths: Array, functional: Array, q0: Array,
                    max_step_rad: float = MAX_BRANCH_STEP_RAD,
                    fk_check: bool = True) -> tuple[Array, Array, Array, Array, Array]:
    """Closed-form tracking of K padded paths ``T`` (K, P, 4, 4) (``lengths`` (K,) real poses): every
    branch of every pose in one call, each branch followed as one continuous path from ``q0`` (K, n)
    (:func:`ik.branch_paths`), and per path the branch that executes its whole functional part,
    then most poses, then least joint motion. The chosen joints are FK-checked (``fk_check=False``:
    not, and the residuals are NaN; for the sampled pass of :func:`_choose_by_branches`, which only
    rejects and ranks candidates: whatever it keeps is tracked and FK-checked in full before it is chosen).
    Returns q (K, P, n), position and rotation residuals (K, P), ok (K, P) and the motion (K,)."""
    K, P = T.shape[:2]
    n = robot.dof
    real = np.arange(P)[None, :] < lengths[:, None]
    qb, valid = robot.analytic.branches(T.reshape(-1, 4, 4))
    B = qb.shape[1]
    qp, okp = branch_paths(qb.reshape(K, P, B, n), valid.reshape(K, P, B) & real[:, :, None],
                                  q0, robot.lower, robot.upper, max_step_rad)
    func = (functional & real)[:, None, :]
    full = np.all(okp | ~func, axis=2)
    motion = _path_motion(qp, okp, q0[:, None, :])
    pick = np.lexsort((motion, -okp.sum(axis=2), ~full), axis=-1)[:, 0]
    rows = np.arange(K)
    q, ok = qp[rows, pick], okp[rows, pick]
    if not fk_check:
        nan = np.full((K, P), np.nan)
        return q, nan, nan, ok, motion[rows, pick]
    e_rot, e_pos = kin.pose_errors(kin.fk(robot.chain, q.reshape(-1, n)), T.reshape(-1, 4, 4))
    pe, re = np.linalg.norm(e_pos, axis=1).reshape(K, P), np.linalg.norm(e_rot, axis=1).reshape(K, P)
    checked = ok & (pe <= kin.IK_POSITION_TOL_M) & (re <= kin.IK_ROTATION_TOL_RAD)
    motion = np.where(np.all(checked == ok, axis=1), motion[rows, pick], _path_motion(q, checked, q0))
    return q, pe, re, checked, motion


def _choose_by_branches(robot: Robot, batch: _Batch, q0: Array, samples: int,
                        full_checks: int) -> CandidateChoice:
    """:func:`choose_candidate` for a robot with closed-form IK. All candidates at once: every branch
    at ``samples`` functional poses of each (one vectorised call), which rejects candidates no branch
    reaches at all of them and estimates each one's joint motion; then the ``full_checks`` best
    estimates are tracked in full on their best branch in one pass (the next ones if none passes)."""
    from tooluse.core.errors import TaskFailed

    K = len(batch.size)
    f_all = np.flatnonzero(batch.lab == "functional")
    owner = np.repeat(np.arange(K), batch.size)[f_all]
    count = np.bincount(owner, minlength=K)
    first = np.cumsum(count) - count
    has = count > 0
    m = max(samples, 2)
    # m functional poses per candidate, evenly spread (repeats where it has fewer)
    j = np.round(np.arange(m)[None, :] * (np.maximum(count, 1) - 1)[:, None] / (m - 1)).astype(int)
    T_s = batch.targets(f_all[np.minimum(first[:, None] + j, max(f_all.size - 1, 0))]) if f_all.size else None
    if T_s is None:
        raise TaskFailed(f"no candidate's functional part is reachable ({K} candidates, none has one)",
                         robot=robot.name)
    _, _, _, ok_s, estimate = _track_branches(robot, T_s, np.full(K, m), np.ones((K, m), bool),
                                              np.repeat(q0[None], K, axis=0), max_step_rad=np.inf,
                                              fk_check=False)
    alive = np.flatnonzero(has & ok_s.all(axis=1))
    if alive.size == 0:
        raise TaskFailed(f"no candidate's functional part is reachable ({K} candidates, all rejected by "
                         f"closed-form IK at {m} functional poses each)", robot=robot.name)
    order = alive[np.argsort(estimate[alive], kind="stable")]
    step = max(1, full_checks)
    checked = 0
    for lo in range(0, order.size, step):
        ks = order[lo:lo + step]
        T, func, lengths = _pad(batch, ks)
        q, pe, re, ok, motion = _track_branches(robot, T, lengths, func, np.repeat(q0[None], len(ks), axis=0))
        checked += len(ks)
        full = np.all(ok | ~func, axis=1)
        if full.any():
            i = int(np.flatnonzero(full)[np.argmin(motion[full])])
            n = lengths[i]
            a = batch.start[ks[i]]
            rep = _report(robot, batch.lab[a:a + n], q[i, :n], pe[i, :n], re[i, :n], ok[i, :n], q0)
            return CandidateChoice(int(ks[i]), rep.joints, rep.flange_poses, rep, rep.total_joint_motion, K, checked)
    raise TaskFailed(f"no candidate's functional part is fully reachable ({K} candidates, "
                     f"{checked} fully checked)", robot=robot.name)


# URClosedForm.branches, as a function of the closed form (``self``)
def ur_branches(self: Any, T: Array, q_ref: Array | None = None) -> tuple[Array, Array]:
    """All eight branches for ``T`` (N, 4, 4): joints (N, 8, 6) in [-pi, pi], existence (N, 8).
    At a wrist singularity (q5 = 0 or pi) q6 is taken from ``q_ref`` (N, 6) (default 0)."""
    T = np.asarray(T, dtype=float).reshape(-1, 4, 4)
    N = len(T)
    d1, a2, a3, d4, d5, d6 = self.d1, self.a2, self.a3, self.d4, self.d5, self.d6
    R, p = T[:, :3, :3], T[:, :3, 3]
    p05 = p - d6 * R[:, :, 2]
    r = np.hypot(p05[:, 0], p05[:, 1])
    c = d4 / np.maximum(r, 1e-12)
    ok1 = np.abs(c) <= 1.0
    phi = np.arccos(np.clip(c, -1.0, 1.0))
    psi = _atan2(p05[:, 1], p05[:, 0])
    q1 = np.stack([psi + phi + np.pi / 2, psi - phi + np.pi / 2], axis=1)  # (N, 2)
    s1, c1 = np.sin(q1), np.cos(q1)
    # rotation in frame 1 (after undoing Rz(q1) Tz(d1) Rx(pi/2)): A = R1^T R
    # R1 = Rz(q1) Rx(pi/2): columns (c1, s1, 0), (0, 0, 1), (s1, -c1, 0)
    x, y, z = R[:, :, 0], R[:, :, 1], R[:, :, 2]
    # third row of A is z1 . (columns of R), z1 = (s1, -c1, 0)
    A20 = x[:, None, 0] * s1 - x[:, None, 1] * c1
    A21 = y[:, None, 0] * s1 - y[:, None, 1] * c1
    A22 = z[:, None, 0] * s1 - z[:, None, 1] * c1
    c5 = np.clip(A22, -1.0, 1.0)
    q5 = np.arccos(c5)
    q5 = np.stack([q5, -q5], axis=2)  # (N, 2, 2)
    s5 = np.sin(q5)
    ref6 = np.zeros(N) if q_ref is None else np.asarray(q_ref, dtype=float).reshape(N, -1)[:, 5]
    sing = np.abs(s5) < _SINGULAR
    safe = np.where(sing, 1.0, s5)
    q6 = np.where(sing, ref6[:, None, None], _atan2(-A21[:, :, None] / safe, A20[:, :, None] / safe))
    # A = Rz(q234) Rx(pi/2) Ry(-q5) Rz(q6); first two rows of A give q234
    A0 = np.stack([x[:, None, 0] * c1 + x[:, None, 1] * s1, y[:, None, 0] * c1 + y[:, None, 1] * s1,
                   z[:, None, 0] * c1 + z[:, None, 1] * s1], axis=-1)  # row 0 of A: (N, 2, 3)
    A1 = np.stack([x[:, None, 2], y[:, None, 2], z[:, None, 2]], axis=-1)  # row 1 of A: (N, 1, 3)
    A1 = np.broadcast_to(A1, A0.shape)
    # C = Rx(pi/2) Ry(-q5) Rz(q6); Rz(q234) = A C^T: (0, 0) and (1, 0) entries are A0 . C[0], A1 . C[0]
    c6, s6 = np.cos(q6), np.sin(q6)
    c5b, s5b = np.cos(q5), np.sin(q5)
    # Ry(-q5) Rz(q6) row 0 = (c5 c6, -c5 s6, -s5); Rx(pi/2) keeps row 0
    C0 = np.stack([c5b * c6, -c5b * s6, -s5b], axis=-1)  # (N, 2, 2, 3)
    cos234 = np.einsum("nik,nijk->nij", A0, C0)
    sin234 = np.einsum("nik,nijk->nij", A1, C0)
    q234 = _atan2(sin234, cos234)
    # wrist point 4 in frame 1: p1 = R1^T (p - (0, 0, d1)) minus the offsets of joints 5, 6
    pz = p[:, 2] - d1
    P0 = p[:, None, 0] * c1 + p[:, None, 1] * s1   # x1 . p
    P1 = np.broadcast_to(pz[:, None], P0.shape)      # y1 . p (y1 = base z)
    # T4 origin = p - d6 * z6 - d5 * z5 (z5 in frame 1 = Rz(q234) Rx(pi/2) z = (s234, -c234, 0))
    # z6 in frame 1 = A[:, 2] = (A0[2], A1[2]); p4 = p_A - d6 z6_A - d5 z5_A
    z6x = A0[..., 2][:, :, None]
    z6y = A1[..., 2][:, :, None]
    px = P0[:, :, None] - d6 * z6x - d5 * np.sin(q234)
    py = P1[:, :, None] - d6 * z6y + d5 * np.cos(q234)
    c3 = (px**2 + py**2 - a2**2 - a3**2) / (2.0 * a2 * a3)
    ok3 = np.abs(c3) <= 1.0 + 1e-12
    q3a = np.arccos(np.clip(c3, -1.0, 1.0))
    q3 = np.stack([q3a, -q3a], axis=-1)  # (N, 2, 2, 2)
    q2 = _atan2(py[..., None], px[..., None]) - _atan2(a3 * np.sin(q3), a2 + a3 * np.cos(q3))
    q4 = q234[..., None] - q2 - q3
    shape = (N, 2, 2, 2)
    # q3, q5 (arccos) and q6 (atan2) lie in [-pi, pi] already: only q1, q2, q4 are wrapped, before
    # broadcasting (wrapping all (N, 8, 6) joints was a tenth of a batch's time)
    q = np.stack([np.broadcast_to(_wrap(q1)[:, :, None, None], shape), _wrap(q2), q3, _wrap(q4),
                  np.broadcast_to(q5[..., None], shape), np.broadcast_to(q6[..., None], shape)], axis=-1)
    valid = np.broadcast_to(ok1[:, None, None, None], shape) & np.broadcast_to(ok3[..., None], shape)
    return q.reshape(N, 8, 6), valid.reshape(N, 8)


# YawPitchRollClosedForm.branches at 8e0b463, as a function of the closed form (``self``)
def ypr_branches(self: Any, T: Array, q_ref: Array | None = None) -> tuple[Array, Array]:
    """Joints (N, 4, 5) and existence (N, 4) for ``T`` (N, 4, 4)."""
    T = np.asarray(T, dtype=float).reshape(-1, 4, 4)
    N = len(T)
    R, p = T[:, :3, :3], T[:, :3, 3]
    a = R[:, :, 2]
    rxy = np.hypot(p[:, 0], p[:, 1])
    yaw_p = _atan2(p[:, 1], p[:, 0])
    yaw_a = _atan2(a[:, 1], a[:, 0])
    ref1 = np.zeros(N) if q_ref is None else np.asarray(q_ref, dtype=float).reshape(N, -1)[:, 0]
    yaw_a = np.where(np.hypot(a[:, 0], a[:, 1]) < 1e-9, ref1, yaw_a)
    yaw = np.where(rxy < 1e-9, yaw_a, yaw_p)
    q1 = np.stack([yaw, yaw + np.pi], axis=1)  # (N, 2)
    c1, s1 = np.cos(q1), np.sin(q1)
    px = p[:, None, 0] * c1 + p[:, None, 1] * s1
    pz = np.broadcast_to(p[:, None, 2], px.shape)
    ax = a[:, None, 0] * c1 + a[:, None, 1] * s1
    az = np.broadcast_to(a[:, None, 2], ax.shape)
    phi = _atan2(ax, az)  # q2 + q3 + q4
    wx = px - self.l4 * np.sin(phi) - self.x2
    wz = pz - self.l4 * np.cos(phi) - self.z2
    c3 = (wx**2 + wz**2 - self.l2**2 - self.l3**2) / (2.0 * self.l2 * self.l3)
    ok = np.abs(c3) <= 1.0 + 1e-12
    q3a = np.arccos(np.clip(c3, -1.0, 1.0))
    q3 = np.stack([q3a, -q3a], axis=-1)  # (N, 2, 2)
    q2 = _atan2(wx, wz)[..., None] - _atan2(self.l3 * np.sin(q3), self.l2 + self.l3 * np.cos(q3))
    q4 = phi[..., None] - q2 - q3
    x = R[:, :, 0]
    xr0 = x[:, None, 0] * c1 + x[:, None, 1] * s1
    xr1 = -x[:, None, 0] * s1 + x[:, None, 1] * c1
    xr2 = np.broadcast_to(x[:, None, 2], xr0.shape)
    m00 = np.cos(phi) * xr0 - np.sin(phi) * xr2
    q5 = _atan2(xr1, m00)
    off_plane = np.abs(-a[:, None, 0] * s1 + a[:, None, 1] * c1)
    ok = ok & (off_plane <= np.sin(self.plane_tol_rad))
    shape = (N, 2, 2)
    q = np.stack([np.broadcast_to(q1[:, :, None], shape), q2, q3, q4, np.broadcast_to(q5[:, :, None], shape)],
                 axis=-1)
    return _wrap(q).reshape(N, 4, 5), np.broadcast_to(ok[..., None], shape).reshape(N, 4)

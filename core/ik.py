"""Closed-form inverse kinematics, vectorised over a batch of targets, and branch selection.

An analytic solver returns *every* branch for every target: joints ``(N, B, n)`` and a mask
``(N, B)`` of the branches that exist (a pose out of reach has none). :func:`select_branch` then
picks, per target, the existing branch nearest a reference configuration, each angle moved by a
multiple of 2 pi to the representative nearest the reference that lies inside the joint limits.

- :class:`URClosedForm`: the Universal Robots family from its six DH numbers (all eight branches:
  shoulder left/right x wrist up/down x elbow up/down). Derived from the standard DH chain
  ``T_i = Rz(q_i) Tz(d_i) Tx(a_i) Rx(alpha_i)`` with ``alpha = (pi/2, 0, 0, pi/2, -pi/2, 0)``; checked
  against ``ur-analytic-ik`` in the tests.
- :class:`YawPitchRollClosedForm`: 5-DoF arms of the youBot's shape (yaw, three parallel pitch
  joints, a roll about the last link), four branches (front/over the top x elbow up/down). A 6-D pose
  whose flange z axis is off the arm's plane by more than IK's rotation tolerance has no branch (its
  projection is returned, marked so).

Everything is metres and radians, targets ``T_base_flange`` (N, 4, 4).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from numpy.typing import NDArray

from .kinematics import IK_ROTATION_TOL_RAD

Array = NDArray[np.float64]
TWO_PI = 2.0 * np.pi
#: below this |sin q5| the UR wrist is singular: q6 is taken from the reference
_SINGULAR = 1e-7


class AnalyticIK(Protocol):
    """What :class:`tooluse.core.robot.UrdfRobot` accepts as ``analytic=``. Branch ``b`` must be the
    same branch (a continuous function of the pose) for every target of a call: paths are followed
    branch by branch. An optional ``branches_one(T (4, 4), q_ref)`` answers a single target (its
    branch order may differ)."""

    def branches(self, T: Array, q_ref: Array | None = None) -> tuple[Array, Array]:
        """All branches for targets ``T`` (N, 4, 4): joints (N, B, n) and existence (N, B)."""


#: arrays of at least this many angles take :func:`_wrap`'s comparisons instead of the remainder
_WRAP_FAST_MIN = 256


def _wrap(a: Array) -> Array:
    """``(a + pi) % 2 pi - pi``, the same floats. Where every ``s = a + pi`` lies in [-2 pi, 4 pi)
    (closed-form angles do), ``s % 2 pi`` is ``s - 2 pi`` above 2 pi (exact: Sterbenz), ``s + 2 pi``
    below 0 (numpy's fmod-then-add) and ``s`` between: numpy's float remainder costs ~13 ns an
    entry, these few passes ~2 (checked against ``np.remainder`` bit for bit in the tests). Below
    :data:`_WRAP_FAST_MIN` entries (one target's IK) the remainder's one call is the cheaper."""
    s = np.asarray(a, dtype=float) + np.pi
    if s.size >= _WRAP_FAST_MIN and -TWO_PI <= s.min() and s.max() < 2.0 * TWO_PI:  # NaN fails both
        r = np.where(s >= TWO_PI, s - TWO_PI, s)
        np.add(r, TWO_PI, out=r, where=s < 0.0)
        r -= np.pi
        return r
    return s % TWO_PI - np.pi


def nearest_representative(q: Array, ref: Array, lower: Array, upper: Array) -> tuple[Array, Array]:
    """Each revolute angle of ``q`` (..., n) moved by k * 2 pi towards ``ref`` (broadcastable), then
    into ``[lower, upper]`` where one more turn does it; returns the joints and an in-limits mask (...)."""
    qn = q + TWO_PI * np.round((ref - q) / TWO_PI)
    qn = np.where(qn > upper, qn - TWO_PI, qn)
    qn = np.where(qn < lower, qn + TWO_PI, qn)
    inside = np.all((qn >= lower - 1e-12) & (qn <= upper + 1e-12), axis=-1)
    return np.clip(qn, lower, upper), inside


def select_branch(qb: Array, valid: Array, ref: Array, lower: Array, upper: Array) -> tuple[Array, Array, Array]:
    """Per target, the existing in-limits branch nearest ``ref`` (N, n) (sum of absolute joint
    differences). ``qb`` (N, B, n), ``valid`` (N, B). Returns joints (N, n), found (N,) and the
    index of the chosen branch (N,); rows with no branch get ``ref`` clipped to the limits."""
    qn, inside = nearest_representative(qb, ref[:, None, :], lower, upper)
    ok = valid & inside & np.all(np.isfinite(qn), axis=-1)
    dist = np.where(ok, np.abs(np.where(np.isnan(qn), 0.0, qn) - ref[:, None, :]).sum(axis=-1), np.inf)
    pick = np.argmin(dist, axis=1)
    rows = np.arange(len(qb))
    found = ok[rows, pick]
    q = np.where(found[:, None], qn[rows, pick], np.clip(ref, lower, upper))
    return q, found, pick


def _ur_library(name: str | None):  # noqa: ANN202 - a module of ur_analytic_ik or None
    if name is None:
        return None
    try:
        import ur_analytic_ik
    except ImportError:
        return None
    return getattr(ur_analytic_ik, name, None)


def _atan2(y: Array, x: Array) -> Array:
    return np.arctan2(y, x)


@dataclass(frozen=True)
class URClosedForm:
    """Closed-form IK of a Universal Robots arm from its DH table (d1, a2, a3, d4, d5, d6; metres).

    The base is the DH base frame, the flange the DH tool frame (``tool0``). Branch order: shoulder
    (2) x wrist (2) x elbow (2), B = 8.
    """

    d1: float
    a2: float
    a3: float
    d4: float
    d5: float
    d6: float
    #: the arm's name in ``ur-analytic-ik`` (e.g. ``"ur5e"``), whose compiled solver answers single
    #: targets (about 20 microseconds); None: always the numpy closed form
    library_model: str | None = None

    def branches_one(self, T: Array, q_ref: Array | None = None) -> tuple[Array, Array]:
        """:meth:`branches` for one target (4, 4): (1, 8, 6) and (1, 8), by ``ur-analytic-ik`` when
        ``library_model`` names its arm (branch order then differs from :meth:`branches`)."""
        lib = _ur_library(self.library_model)
        if lib is None:
            return self.branches(np.asarray(T)[None], None if q_ref is None else np.asarray(q_ref)[None])
        sols = lib.inverse_kinematics(np.ascontiguousarray(T, dtype=float))
        q = np.zeros((1, 8, 6))
        valid = np.zeros((1, 8), bool)
        for i, x in enumerate(sols[:8]):
            q[0, i], valid[0, i] = x, True
        return _wrap(q), valid

    def branches(self, T: Array, q_ref: Array | None = None) -> tuple[Array, Array]:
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
        q5a = np.arccos(c5)
        q5 = np.stack([q5a, -q5a], axis=2)  # (N, 2, 2)
        # numpy's sin is odd and cos even to the bit (tested): each is taken once for both signs
        s5a, c5a = np.sin(q5a), np.cos(q5a)
        s5 = np.stack([s5a, -s5a], axis=2)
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
        c5b, s5b = c5a[:, :, None], s5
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
        # atan2(a3 sin q3, a2 + a3 cos q3) for q3 = -q3a is minus that for q3a (sin odd, atan2 odd in y)
        e = _atan2(a3 * np.sin(q3a), a2 + a3 * np.cos(q3a))
        q2 = _atan2(py, px)[..., None] - np.stack([e, -e], axis=-1)  # the first once for both elbows
        q4 = q234[..., None] - q2 - q3
        shape = (N, 2, 2, 2)
        # q3, q5 (arccos) and q6 (atan2) lie in [-pi, pi] already: only q1, q2, q4 are wrapped, before
        # broadcasting (wrapping all (N, 8, 6) joints was a tenth of a batch's time)
        q = np.empty(shape + (6,))  # filled joint by joint (np.stack of broadcasts copied twice as slowly)
        q[..., 0], q[..., 1], q[..., 2] = _wrap(q1)[:, :, None, None], _wrap(q2), q3
        q[..., 3], q[..., 4], q[..., 5] = _wrap(q4), q5[..., None], q6[..., None]
        valid = np.broadcast_to(ok1[:, None, None, None], shape) & np.broadcast_to(ok3[..., None], shape)
        return q.reshape(N, 8, 6), valid.reshape(N, 8)


@dataclass(frozen=True)
class YawPitchRollClosedForm:
    """Closed-form IK of a 5-DoF arm shaped like the youBot's: joint 1 yaw about base z; joint 2 at
    ``(x2, 0, z2)`` in joint 1's frame; joints 2, 3, 4 pitch about y with links ``l2``, ``l3`` along z
    at q = 0; joint 5 rolls about z; the flange ``l4`` past joint 4 along z. Four branches
    (front/over the top x elbow)."""

    x2: float
    z2: float
    l2: float
    l3: float
    l4: float
    #: a target whose flange z axis leaves the arm's plane by more than this has no branch. The
    #: projection onto the plane is the least-squares best pose, its rotation error exactly the
    #: off-plane angle (position exact), so within IK's own rotation tolerance it is an answer as
    #: any IK's is; the caller FK-checks it against that tolerance (1 mm, 0.5 degree)
    plane_tol_rad: float = float(IK_ROTATION_TOL_RAD)

    def branches(self, T: Array, q_ref: Array | None = None) -> tuple[Array, Array]:
        """Joints (N, 4, 5) and existence (N, 4) for ``T`` (N, 4, 4). A target whose flange z axis is
        off the arm's vertical plane gets the joints of its projection onto the plane, marked as not
        existing."""
        T = np.asarray(T, dtype=float).reshape(-1, 4, 4)
        N = len(T)
        R, p = T[:, :3, :3], T[:, :3, 3]
        a = R[:, :, 2]
        rxy = np.hypot(p[:, 0], p[:, 1])
        yaw_p = _atan2(p[:, 1], p[:, 0])
        # over the base axis the position says nothing about q1: take it from the approach axis
        yaw_a = _atan2(a[:, 1], a[:, 0])
        ref1 = np.zeros(N) if q_ref is None else np.asarray(q_ref, dtype=float).reshape(N, -1)[:, 0]
        yaw_a = np.where(np.hypot(a[:, 0], a[:, 1]) < 1e-9, ref1, yaw_a)
        yaw = np.where(rxy < 1e-9, yaw_a, yaw_p)
        q1 = np.stack([yaw, yaw + np.pi], axis=1)  # (N, 2)
        c1, s1 = np.cos(q1), np.sin(q1)
        # target in the arm's plane (x' along the arm, z up)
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
        e = _atan2(self.l3 * np.sin(q3a), self.l2 + self.l3 * np.cos(q3a))  # minus this for -q3a, to the bit
        q2 = _atan2(wx, wz)[..., None] - np.stack([e, -e], axis=-1)
        q4 = phi[..., None] - q2 - q3
        # roll: Rz(q5) = Ry(-phi) Rz(-q1) R; its (1, 0) and (0, 0) entries
        x = R[:, :, 0]
        xr0 = x[:, None, 0] * c1 + x[:, None, 1] * s1       # Rz(-q1) x, component x'
        xr1 = -x[:, None, 0] * s1 + x[:, None, 1] * c1      # component y'
        xr2 = np.broadcast_to(x[:, None, 2], xr0.shape)
        m00 = np.cos(phi) * xr0 - np.sin(phi) * xr2
        q5 = _atan2(xr1, m00)
        # the approach axis off the arm's plane: a projection, not a solution
        off_plane = np.abs(-a[:, None, 0] * s1 + a[:, None, 1] * c1)
        ok = ok & (off_plane <= np.sin(self.plane_tol_rad))
        shape = (N, 2, 2)
        q = np.stack([np.broadcast_to(q1[:, :, None], shape), q2, q3, q4, np.broadcast_to(q5[:, :, None], shape)],
                     axis=-1)
        return _wrap(q).reshape(N, 4, 5), np.broadcast_to(ok[..., None], shape).reshape(N, 4)


__all__ = ["AnalyticIK", "URClosedForm", "YawPitchRollClosedForm", "nearest_representative", "select_branch"]


# ----------------------------------------------------------------------------- paths by branches


def _all_last(x: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """``np.all(x, axis=-1)`` as ``n - 1`` elementwise ands of the last axis' slices: numpy reduces a
    short last axis (a joint vector) row by row, several times slower."""
    if x.shape[-1] == 0:
        return np.ones(x.shape[:-1], bool)
    out = x[..., 0].copy()
    for j in range(1, x.shape[-1]):
        out &= x[..., j]
    return out


#: paths of at most this many poses (the sampled pass's) are summed along the path slice by slice:
#: numpy's cumsum along that short strided axis took ~4x as long
_SHORT_PATH = 16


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
    # the work is done in the input's layout (K, P, B, n), where the passes along the path run over
    # contiguous (B, n) blocks; the results are views in the (K, B, P, ...) order
    if np.isfinite(np.add.reduce(qb, axis=None)):  # every branch's joints finite: one pass to say so
        ok, q = valid.copy(), qb.copy()
    else:
        fin = np.isfinite(qb)
        ok = valid & _all_last(fin)  # (K, P, B)
        q = np.where(fin, qb, 0.0)  # a missing branch is NaN
    K, P, B, n = q.shape
    if P > 1:  # unwrapped along the path: each step's whole turns taken out (np.unwrap's rule, fewer passes)
        turns = np.diff(q, axis=1)
        turns /= TWO_PI
        np.round(turns, out=turns)
        if P <= _SHORT_PATH:  # whole turns: integers, so any order of adding them gives the same floats
            for j in range(1, P - 1):
                turns[:, j] += turns[:, j - 1]
        else:
            np.cumsum(turns, axis=1, out=turns)
        turns *= TWO_PI
        q[:, 1:] -= turns
    first = np.argmax(ok, axis=1)  # (K, B)
    q_first = np.take_along_axis(q, first[:, None, :, None], axis=1)[:, 0]  # (K, B, n)
    q += (TWO_PI * np.round((q0[:, None, :] - q_first) / TWO_PI))[:, None]
    # per joint, one more turn either way where that puts more of the path's poses in the limits (asked
    # only of the joints with a usable pose outside them: the others keep theirs, as the count would say)
    lo, hi = lower - 1e-12, upper + 1e-12
    inside = (q >= lo) & (q <= hi)
    count = (inside & ok[..., None]).sum(axis=1)  # (K, B, n)
    kk, bb, jj = np.nonzero(count < ok.sum(axis=1)[..., None])
    if kk.size:
        qs, oks = q[kk, :, bb, jj], ok[kk, :, bb]  # (M, P)
        los, his = lo[jj][:, None], hi[jj][:, None]
        turns = np.array([0.0, -TWO_PI, TWO_PI])
        counts = [((qs >= los - t) & (qs <= his - t) & oks).sum(axis=1) for t in turns]
        qs = qs + turns[np.argmax(np.stack(counts), axis=0)][:, None]
        q[kk, :, bb, jj] = qs
        inside[kk, :, bb, jj] = (qs >= lower[jj][:, None] - 1e-12) & (qs <= upper[jj][:, None] + 1e-12)
    ok &= _all_last(inside)
    np.minimum(np.maximum(q, lower, out=q), upper, out=q)  # np.clip's result, in a third of its time
    if not np.isfinite(max_step_rad):  # no step is a jump (the candidates' sampled poses)
        return np.moveaxis(q, 1, 2), np.moveaxis(ok, 1, 2)
    # jumps: compare each usable pose with the previous usable one (forward-filled)
    idx = np.where(ok, np.arange(P)[None, :, None], -1)
    prev = np.maximum.accumulate(np.concatenate([np.full((K, 1, B), -1), idx[:, :-1]], axis=1), axis=1)
    has_prev = prev >= 0
    q_prev = np.take_along_axis(q, np.maximum(prev, 0)[..., None], axis=1)
    d = np.abs(q - q_prev)
    step = d[..., 0].copy()
    for j in range(1, n):
        np.maximum(step, d[..., j], out=step)
    jumped = np.logical_or.accumulate(ok & has_prev & (step > max_step_rad), axis=1)
    return np.moveaxis(q, 1, 2), np.moveaxis(ok & ~jumped, 1, 2)

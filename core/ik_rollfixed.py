"""Closed-form IK seeds for a 7-DoF arm with its third joint held (Baxter's structure, after R. L.
Williams II's analysis of Baxter with the upper-arm roll fixed), derived from the chain's own axes
and points (no robot's numbers here).

What the chain must have (checked by :func:`rollfixed`, else None): 7 revolute joints; joint 2's
axis perpendicular to joint 1's; the point where joints 6 and 7 meet (the wrist point) on joint 7's
axis, with the flange's origin on that axis too; joint 5's axis the same as joint 7's direction and
perpendicular to joint 6's. The offsets between joints 1-2, 3-4 and 5-6 may be anything.

With joint 3 (the roll) and joint 5 (a guess) held, the wrist point is a circle in joint 4; joint 2
keeps its distance along its axis and its radius about it, joint 1 keeps its height along its axis
and its radius about it. Those two invariants leave one scalar equation in joint 4, solved on a
grid with two regula-falsi steps; joints 2 and 1 then follow by planar rotations, joints 5-7 from
the wrist's rotation (an axis-angle-axis decomposition). Joint 5's guess moves the wrist point by
at most twice the 5-6 offset, so a second pass with each branch's own joint 5 makes the answer near
exact; the caller polishes it by Levenberg-Marquardt and FK-checks it (a seed, never an answer).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from . import kinematics as kin
from . import se3

Array = NDArray[np.float64]
_TOL = 1e-6


def _hat(w: Array) -> tuple[Array, Array]:
    W = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    return W, W @ W


def _rot(WW: tuple[Array, Array], t: Array) -> Array:
    """Rotations (..., 3, 3) by angles ``t`` (...) about a unit axis given as its (W, W^2) (:func:`_hat`)."""
    t = np.asarray(t, dtype=float)[..., None, None]
    return np.eye(3) + np.sin(t) * WW[0] + (1 - np.cos(t)) * WW[1]


def _angle(w: Array, a: Array, b: Array) -> Array:
    """The angle about unit ``w`` taking the part of ``a`` (..., 3) normal to ``w`` to that of ``b``:
    atan2(w . (a x b), a . b - (a . w)(b . w))."""
    aw, bw = a @ w, b @ w
    return np.arctan2(se3.cross(a, b) @ w, np.einsum("...i,...i->...", a, b) - aw * bw)


def _wrap(q: Array) -> Array:
    return (q + np.pi) % (2 * np.pi) - np.pi


class RollFixed:
    """The closed form of a chain that :func:`rollfixed` accepted."""

    def __init__(self, chain: kin.Chain, grid: int = 48, falsi: int = 2) -> None:
        self.falsi = falsi
        S = chain.Slist
        self.w = np.ascontiguousarray(S[:3].T)
        self.pt = chain.joint_points.copy()
        self.MR, self.Mp = chain.M[:3, :3].copy(), chain.M[:3, 3].copy()
        self.lower, self.upper = chain.lower.copy(), chain.upper.copy()
        self.hat = [_hat(w) for w in self.w]
        self.wxu = np.cross(self.w[5], self.w[6])
        w0, w1 = self.w[0], self.w[1]
        self.e2 = np.cross(w1, w0)
        g = self.pt[1] - self.pt[0]
        self.h01 = float(g @ w0)
        g = g - self.h01 * w0
        self.g1, self.g2 = float(g @ w1), float(g @ self.e2)
        self.grid = np.linspace(max(self.lower[3], -np.pi), min(self.upper[3], np.pi), grid)

    # -- position: joints 1, 2, 4 for the wrist point, joints 3 and 5 given
    def _circle(self, q2: Array, q4: Array) -> tuple[Array, Array, Array]:
        """The wrist point's circle in joint 4 (before joints 1 and 2): y = Y0 + cos Ya + sin Yb."""
        w, pt = self.w, self.pt
        x4 = pt[4] + (_rot(self.hat[4], q4) @ (pt[5] - pt[4]))
        v = x4 - pt[3]
        par = (v @ w[3])[..., None] * w[3]
        perp = v - par
        R2 = _rot(self.hat[2], q2)
        Y0 = pt[2] + (R2 @ (pt[3] + par - pt[2])[..., None])[..., 0]
        Ya = (R2 @ perp[..., None])[..., 0]
        Yb = (R2 @ se3.cross(w[3], perp)[..., None])[..., 0]
        return Y0, Ya, Yb

    _S = np.array([1.0, -1.0])[None, :, None]  # the two signs of r1 sin(phi), axis 1

    def _f(self, Y, t: Array, H: Array, Rr2: Array) -> tuple[Array, Array, Array, Array]:
        """The scalar equation at joint-4 angles ``t`` (N, 2, K) (axis 1: the sign of r1 sin(phi)): f,
        the circle point y, r1 sin(phi) and r1^2 - (H - h01)^2 (negative: no real phi, a spurious root)."""
        Y0, Ya, Yb = Y
        y = Y0[:, None, None] + np.cos(t)[..., None] * Ya[:, None, None] + np.sin(t)[..., None] * Yb[:, None, None]
        d = y - self.pt[1]
        h1 = d @ self.w[1]
        r2 = np.einsum("...i,...i->...", d, d) - h1 * h1 - (H - self.h01)[:, None, None] ** 2
        rs = self._S * np.sqrt(np.maximum(r2, 0.0))  # clipped: the two signs meet where r2 = 0, f continuous
        return (self.g1 + h1) ** 2 + (self.g2 + rs) ** 2 - Rr2[:, None, None], y, rs, r2

    def position(self, wc: Array, q2: Array, q4: Array, roots: int = 2) -> tuple[Array, Array]:
        """Joints (N, 2*roots, 7) with 1, 2, 4 solved (3 and 5 as given; 6, 7 zero) for wrist points
        ``wc`` (N, 3), and which are valid (N, 2*roots): the first ``roots`` roots in joint 4 of each
        sign of r1 sin(phi), the + sign's first."""
        N = len(wc)
        w0 = self.w[0]
        dw = wc - self.pt[0]
        H = dw @ w0
        rad = dw - H[:, None] * w0
        Rr2 = np.einsum("ij,ij->i", rad, rad)
        Y = self._circle(q2, q4)
        G = np.broadcast_to(self.grid, (N, 2, self.grid.size))
        f = self._f(Y, G, H, Rr2)[0]
        ch = f[..., :-1] * f[..., 1:] < 0
        order = np.argsort(~ch, axis=-1, kind="stable")[..., :roots]  # the first `roots` changes
        ok = np.take_along_axis(ch, order, axis=-1)
        a, b = self.grid[order], self.grid[order + 1]
        fa, fb = np.take_along_axis(f[..., :-1], order, -1), np.take_along_axis(f[..., 1:], order, -1)
        for _ in range(self.falsi):
            with np.errstate(invalid="ignore", divide="ignore"):
                x = np.where(ok, a - fa * (b - a) / (fb - fa), a)
            fx = self._f(Y, x, H, Rr2)[0]
            left = fx * fa < 0
            b, fb = np.where(left, x, b), np.where(left, fx, fb)
            a, fa = np.where(left, a, x), np.where(left, fa, fx)
        with np.errstate(invalid="ignore", divide="ignore"):
            t = np.where(ok, a - fa * (b - a) / (fb - fa), a)
        _, y, rs, r2 = self._f(Y, t, H, Rr2)
        ok &= r2 > -1e-8
        h1 = (y - self.pt[1]) @ self.w[1]
        c = self.pt[1] + h1[..., None] * self.w[1]
        z = c + (H - self.h01)[:, None, None, None] * w0 + rs[..., None] * self.e2
        q1 = _angle(self.w[1], y - c, z - c)
        q0 = _angle(w0, z - self.pt[0], np.broadcast_to(dw[:, None, None], z.shape))
        q = np.zeros((N, 2, roots, 7))
        q[..., 0], q[..., 1], q[..., 2], q[..., 3], q[..., 4] = q0, q1, q2[:, None, None], t, q4[:, None, None]
        return q.reshape(N, 2 * roots, 7), ok.reshape(N, 2 * roots)

    # -- orientation: joints 5, 6, 7
    def wrist(self, q: Array, R_t: Array) -> tuple[Array, Array]:
        """Joints (..., 2, 7): ``q`` (..., 7) with 5-7 from the wrist rotation ``R_t`` (..., 3, 3) (the
        target flange's, base frame), both signs of joint 6. Always a solution (valid: all True)."""
        w = self.w
        R = _rot(self.hat[0], q[..., 0]) @ _rot(self.hat[1], q[..., 1])
        R = R @ _rot(self.hat[2], q[..., 2]) @ _rot(self.hat[3], q[..., 3])
        R456 = np.swapaxes(R, -1, -2) @ R_t @ self.MR.T
        u = w[6]
        v = R456 @ u
        vT = np.swapaxes(R456, -1, -2) @ u
        q5 = np.arccos(np.clip(v @ u, -1.0, 1.0))[..., None] * np.array([1.0, -1.0])  # (..., 2)
        # joint 6 about w5 (normal to u): R5 u = cos u + sin (w5 x u); joints 5 and 7 about u then
        # take R5 u to v = R456 u, and R456^T u to R5^T u (as R456 = R5' R6 R7' with R5' u = u)
        c, s_ = np.cos(q5)[..., None], np.sin(q5)[..., None]
        m, mT = c * u + s_ * self.wxu, c * u - s_ * self.wxu
        out = np.repeat(q[..., None, :], 2, axis=-2)
        out[..., 4] = _angle(u, m, v[..., None, :])
        out[..., 5] = q5
        out[..., 6] = _angle(u, np.broadcast_to(vT[..., None, :], m.shape), mT)
        return out, np.ones(out.shape[:-1], bool)

    def solve(self, T: Array, q2: Array, q4: Array, passes: int = 2, margin: float = 0.0) -> tuple[Array, Array]:
        """Candidate joints (N, B, 7) for targets ``T`` (N, 4, 4) with joint 3 held at ``q2`` (N,),
        joint 5 first guessed ``q4`` (N,); valid (N, B): a root found and every joint within its limits
        widened by ``margin`` (rad; a seed a little outside is clipped by LM, and near a limit the held
        third joint may put the answer just outside).
        ``passes`` > 1 re-solves each branch with its own joint 5 (keeping the root nearest its joint 4)."""
        T = np.asarray(T, dtype=float).reshape(-1, 4, 4)
        N = len(T)
        R_t, p_t = T[:, :3, :3], T[:, :3, 3]
        wc = p_t - (R_t @ (self.MR.T @ (self.Mp - self.pt[5])))
        q, ok = self.position(wc, np.asarray(q2, float).reshape(N), np.asarray(q4, float).reshape(N))
        B = q.shape[1]
        qw, _ = self.wrist(q, R_t[:, None])  # (N, B, 2, 7)
        q = qw.reshape(N, 2 * B, 7)
        ok = np.repeat(ok, 2, axis=1)
        for _ in range(passes - 1):
            rows = np.repeat(np.arange(N), 2 * B)
            flat = q.reshape(-1, 7)
            qp, okp = self.position(wc[rows], flat[:, 2], flat[:, 4])  # (N*2B, B, 7)
            # the same sign of the root equation (first or second half of the roots), nearest joint 4
            half = np.tile(np.repeat(np.arange(2), 2 * B // 2), N)  # which sign each branch came from
            cand = np.arange(qp.shape[1])
            same = (cand[None, :] // (qp.shape[1] // 2)) == half[:, None]
            dist = np.where(okp & same, np.abs(qp[..., 3] - flat[:, None, 3]), np.inf)
            j = np.argmin(dist, axis=1)
            got = np.isfinite(dist[np.arange(len(j)), j])
            pick = qp[np.arange(len(j)), j]
            qw2, _ = self.wrist(pick, R_t[rows])  # (M, 2, 7): keep the joint-6 sign of the branch
            sign = np.tile(np.arange(2), N * B)
            new = qw2[np.arange(len(j)), sign]
            flat = np.where(got[:, None], new, flat)
            q = flat.reshape(N, 2 * B, 7)
        q = _wrap(q)
        ok &= np.all((q >= self.lower - _TOL - margin) & (q <= self.upper + _TOL + margin), axis=-1)
        return q, ok


def rollfixed(chain: kin.Chain) -> RollFixed | None:
    """The closed form for ``chain`` when it has the structure in the module's docstring, else None."""
    if chain.dof != 7:
        return None
    S = chain.Slist
    w = S[:3].T
    if np.any(np.abs(np.linalg.norm(w, axis=1) - 1.0) > 1e-9):
        return None
    pt, M = chain.joint_points, chain.M
    eps = 1e-9
    if abs(w[0] @ w[1]) > eps or w[4] @ w[6] < 1 - eps or abs(w[5] @ w[6]) > eps:
        return None
    if np.linalg.norm(np.cross(pt[5] - pt[6], w[6])) > eps or np.linalg.norm(np.cross(M[:3, 3] - pt[6], w[6])) > eps:
        return None
    return RollFixed(chain)


_CACHE: dict[bytes, RollFixed | None] = {}


def for_chain(chain: kin.Chain) -> RollFixed | None:
    """:func:`rollfixed` of ``chain``, built once."""
    key = chain.cache_key
    if key not in _CACHE:
        _CACHE[key] = rollfixed(chain)
    return _CACHE[key]


__all__ = ["RollFixed", "for_chain", "rollfixed"]

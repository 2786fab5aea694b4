"""Numerical IK for arms without a closed form: pinocchio's FK and Jacobians, seeded from a table.

:class:`PinocchioArm` loads the URDF with pinocchio (the library parses it and computes the
kinematics in C++) and runs Levenberg-Marquardt for one target at a time on the same weighted
error as :func:`tooluse.core.kinematics.solve_ik` (orientation weighted
:data:`~tooluse.core.kinematics.ROTATION_WEIGHT_M` m/rad), a step kept only when it lowers the
error, joints clipped to the limits. :class:`SeedTable` holds FK of a fixed set of random
configurations (seeded, so answers are reproducible) in a k-d tree over position and orientation,
so a solve starts from configurations whose flange pose is already near the target; where the
chain has the closed form of :mod:`.ik_rollfixed` (Baxter's), its branches seed it too.
:class:`BatchChain` and :func:`solve_batch` are the same Levenberg-Marquardt for many targets at once
in numpy (the batched solves of candidate choice and path tracking).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from . import ik_jit, ik_rollfixed
from . import kinematics as kin
from . import se3

Array = NDArray[np.float64]
_W = np.array([1.0, 1.0, 1.0, kin.ROTATION_WEIGHT_M, kin.ROTATION_WEIGHT_M, kin.ROTATION_WEIGHT_M])
#: a solve stops well inside the success tolerance
_DONE_POS_M, _DONE_ROT_RAD = 0.05 * kin.IK_POSITION_TOL_M, 0.1 * kin.IK_ROTATION_TOL_RAD
#: a seed this near the target (flange position, rotation) is tried before the table
_NEAR_M, _NEAR_RAD = 0.1, float(np.deg2rad(30.0))
#: table seeds asked for first by a single solve (the rest of ``table_seeds`` only when these fail)
_FIRST_SEEDS = 4
#: a seed is given up from iteration ``[0]`` on while its cost (m^2, weighted) is above ``[3]`` and
#: above ``[2]`` times its cost ``[1]`` iterations before: it is converging to a joint-limit corner or a
#: local minimum, not to the target (measured on 1,800 seed attempts of other poses than the
#: benchmark's: 2-5 % of seeds that would have succeeded are given up, for ~40 % fewer iterations;
#: the next table seed solves most of those). None: never.
_ABANDON: tuple[int, int, float, float] | None = (6, 3, 0.5, 1e-6)
#: where a single solve tries the closed-form seeds of a chain :mod:`.ik_rollfixed` accepts (Baxter's):
#: after this many table seeds failed (0: before the table); None: only in the sweep (:data:`_SWEEP`).
#: Measured (issue 19, session 9 h19b, 1,000 poses x seeds 1-3, twice): after 1 seed p99 ~10 % lower
#: but p90 1.45 -> 2.0 ms; after 3, p99 and p90 as without (fewer LM runs, each call ~1 ms of numpy)
_CLOSED_AFTER: int | None = None
#: closed-form branches tried at most (nearest the seed first)
_CLOSED_TRIES = 3
#: a closed-form branch this far outside a joint limit is still a seed (clipped)
_CLOSED_MARGIN_RAD = 0.1
#: before the random restarts, a target no table seed solved gets the closed form with the third joint
#: swept over its range (``[0]`` values), the ``[1]`` branches nearest the seed tried; None: not
_SWEEP: tuple[int, int] | None = (24, 8)
#: whether the LM runs of :func:`solve_one` and :func:`solve_batch` use the compiled kernels of
#: :mod:`.ik_jit` where numba is installed (False: pinocchio's and numpy's calls, the anchor)
JIT = True


def jit_chain(chain: kin.Chain) -> ik_jit.JitChain | None:
    """The :class:`ik_jit.JitChain` of ``chain`` (built once), or None when :data:`JIT` is off,
    numba is missing or a joint is prismatic."""
    if not JIT or ik_jit.kernels() is None:
        return None
    key = chain.cache_key
    if key not in _JIT_CHAINS:
        try:
            _JIT_CHAINS[key] = ik_jit.JitChain.from_chain(chain)
        except ValueError:
            _JIT_CHAINS[key] = None
    return _JIT_CHAINS[key]


_JIT_CHAINS: dict[bytes, ik_jit.JitChain | None] = {}


def closed_seeds(chain: kin.Chain, T: Array, q_seed: Array, q_others: Array) -> Array:
    """Closed-form seeds (M, n) for target ``T`` (4, 4) of a chain :func:`ik_rollfixed.for_chain`
    accepts, else (0, n): the third joint held at ``q_seed``'s, at 0 and at each of ``q_others``' (k, n)
    (the fifth first guessed from the same), branches within the limits only, nearest ``q_seed``
    first. One batched call for all of them (its cost is numpy's per-call overhead, ~1 ms)."""
    cf = ik_rollfixed.for_chain(chain)
    if cf is None:
        return np.empty((0, chain.dof))
    q_others = np.asarray(q_others, dtype=float).reshape(-1, chain.dof)
    e0 = np.concatenate([[q_seed[2], 0.0], q_others[:, 2]])
    w0 = np.concatenate([[q_seed[4], 0.0], q_others[:, 4]])
    Q, ok = cf.solve(np.broadcast_to(T, (e0.size, 4, 4)), e0, w0, passes=1, margin=_CLOSED_MARGIN_RAD)
    Q = np.clip(Q[ok], chain.lower, chain.upper)
    return Q[np.argsort(np.abs(Q - q_seed).sum(axis=1), kind="stable")]


class PinocchioArm:
    """The chain ``base_link`` -> ``tip_link`` of a URDF as a pinocchio model.

    Raises ``ValueError`` when a chain joint is not a 1-DoF revolute or prismatic joint in pinocchio
    (a continuous joint is 2-D there) or the chain's joint order differs from ``joint_names``.
    """

    def __init__(self, urdf_path: str | Path, base_link: str, tip_link: str, joint_names: tuple[str, ...]) -> None:
        import pinocchio as pin  # optional until used

        self._pin = pin
        self.model = pin.buildModelFromUrdf(str(urdf_path))
        self.data = self.model.createData()
        self._tip = self.model.getFrameId(tip_link, pin.FrameType.BODY)
        base = self.model.getFrameId(base_link, pin.FrameType.BODY)
        self._idx = []
        for name in joint_names:
            j = self.model.getJointId(name)
            if j >= self.model.njoints or self.model.nqs[j] != 1:
                raise ValueError(f"joint {name!r} is not a 1-DoF joint in pinocchio")
            self._idx.append(self.model.idx_qs[j])
        self._idx = np.array(self._idx)
        self._q = pin.neutral(self.model)
        pin.framesForwardKinematics(self.model, self.data, self._q)
        self._T_world_base = self.data.oMf[base].homogeneous.copy()
        self._T_base_world = np.linalg.inv(self._T_world_base)
        self.lower = self.model.lowerPositionLimit[self._idx].copy()
        self.upper = self.model.upperPositionLimit[self._idx].copy()

    def _full(self, q: Array) -> Array:
        self._q[self._idx] = q
        return self._q

    def fk(self, q: Array) -> Array:
        """``T_base_tip`` (4, 4) at joints ``q`` (n,)."""
        pin = self._pin
        pin.framesForwardKinematics(self.model, self.data, self._full(q))
        return self._T_base_world @ self.data.oMf[self._tip].homogeneous

    def residual(self, q: Array, T_base_tip: Array) -> tuple[float, float]:
        """FK-checked residual of joints ``q`` against ``T_base_tip``: position (m) and rotation (rad)
        errors, as :func:`kinematics.pose_errors` (the rotation angle of ``R_target R^T``)."""
        T = self.fk(q)
        d = T_base_tip[:3, 3] - T[:3, 3]
        w = self._pin.log3(T_base_tip[:3, :3] @ T[:3, :3].T)
        return float(np.sqrt(d @ d)), float(np.sqrt(w @ w))

    def jacobian(self, q: Array) -> Array:
        """Space Jacobian at the base origin (6, n), rows ``(omega, v)`` as in kinematics.fk_jacobian."""
        pin = self._pin
        J = pin.computeFrameJacobian(self.model, self.data, self._full(q), self._tip, pin.WORLD)[:, self._idx]
        Rb = self._T_base_world[:3, :3]
        pb = self._T_base_world[:3, 3]
        w, v = Rb @ J[3:], Rb @ J[:3]
        return np.vstack([w, v + np.cross(pb, w.T).T])

    def _error(self, R_t: Array, p_t: Array) -> Array:
        M = self.data.oMf[self._tip]
        return np.concatenate([p_t - M.translation, self._pin.log3(R_t @ M.rotation.T)])

    def solve(self, T_base_tip: Array, q0: Array, max_iters: int = 20,
              max_step_rad: float = 0.5) -> tuple[Array, bool]:
        """Levenberg-Marquardt from ``q0`` (n,) towards ``T_base_tip`` (4, 4); returns the best joints and
        whether they are within the success tolerance (the caller still FK-checks the residual).
        It stops early well inside the tolerance, after ``max_iters``, when no step helps, or when the
        cost stops halving far from the target (:data:`_ABANDON`)."""
        pin, model, data = self._pin, self.model, self.data
        Tw = self._T_world_base @ T_base_tip
        R_t, p_t = Tw[:3, :3], Tw[:3, 3]
        q = np.clip(q0, self.lower, self.upper)
        pin.framesForwardKinematics(model, data, self._full(q))
        e = self._error(R_t, p_t)
        c = float(e @ (_W * _W * e))
        lam = 1e-3
        eye = np.eye(len(q))
        from scipy.linalg.lapack import dposv as _dposv  # here, not at import: `tooluse robots` starts without scipy

        hist = [c]
        for it in range(max_iters):
            if np.dot(e[:3], e[:3]) < _DONE_POS_M**2 and np.dot(e[3:], e[3:]) < _DONE_ROT_RAD**2:
                return q, True
            ab = _ABANDON
            if ab is not None and it >= ab[0] and c > ab[3] and c > ab[2] * hist[it - ab[1]]:
                break  # not converging: the next seed is cheaper than the rest of this one
            J = pin.computeFrameJacobian(model, data, self._full(q), self._tip, pin.LOCAL_WORLD_ALIGNED)
            Jw = J[:, self._idx] * _W[:, None]
            dq = _dposv(Jw.T @ Jw + lam * eye, Jw.T @ (_W * e))[1]
            big = np.abs(dq).max()
            if big > max_step_rad:
                dq *= max_step_rad / big
            q_new = np.minimum(np.maximum(q + dq, self.lower), self.upper)
            pin.framesForwardKinematics(model, data, self._full(q_new))
            e_new = self._error(R_t, p_t)
            c_new = float(e_new @ (_W * _W * e_new))
            if c_new < c:
                q, e, c, lam = q_new, e_new, c_new, max(lam * 0.3, 1e-7)
            else:
                lam *= 10.0
                if lam > 1e6:
                    break
                pin.framesForwardKinematics(model, data, self._full(q))
            hist.append(c)
        ok = np.dot(e[:3], e[:3]) <= kin.IK_POSITION_TOL_M**2 and np.dot(e[3:], e[3:]) <= kin.IK_ROTATION_TOL_RAD**2
        return q, bool(ok)


def pose_features(T: Array) -> Array:
    """(..., 9): the flange position and its x and y axes scaled by 0.1 m (one metric for the tree)."""
    T = np.asarray(T, dtype=float)
    w = kin.ROTATION_WEIGHT_M
    return np.concatenate([T[..., :3, 3], w * T[..., :3, 0], w * T[..., :3, 1]], axis=-1)


@dataclass(frozen=True)
class SeedTable:
    """``q`` (M, n) random configurations within the limits and a k-d tree of their flange poses."""

    q: Array
    tree: object  # a scipy.spatial.cKDTree (scipy is imported on first use)

    def nearest(self, T: Array, k: int) -> Array:
        """The ``k`` configurations (N, k, n) whose flange poses are nearest each target (N, 4, 4)."""
        _, idx = self.tree.query(pose_features(np.asarray(T).reshape(-1, 4, 4)), k=k)
        return self.q[np.asarray(idx).reshape(-1, k)]


class BatchChain:
    """A chain of revolute joints for batched FK and Jacobians in numpy: the same product of
    exponentials as :func:`kinematics.fk_jacobian` (equal to ~1e-15), each joint's rotation applied
    by two matrix products of the whole batch (:meth:`fk`). What it gives is what LM needs for the
    world-aligned Jacobian of the tip point: each joint's world axis and a point on it."""

    def __init__(self, chain: kin.Chain) -> None:
        S = chain.Slist
        if np.any(np.einsum("ij,ij->j", S[:3], S[:3]) < 1e-12):
            raise ValueError("BatchChain: revolute joints only")
        self.chain = chain
        self.n = chain.dof
        self.w = np.ascontiguousarray(S[:3].T)  # (n, 3) unit axes at q = 0
        self.pt = chain.joint_points.copy()  # (n, 3) a point on each axis at q = 0
        W = np.zeros((self.n, 3, 3))
        W[:, 0, 1], W[:, 0, 2], W[:, 1, 2] = -self.w[:, 2], self.w[:, 1], -self.w[:, 0]
        W[:, 1, 0], W[:, 2, 0], W[:, 2, 1] = self.w[:, 2], -self.w[:, 1], self.w[:, 0]
        self.W, self.W2 = W, W @ W
        self.Wpt, self.W2pt = np.einsum("kij,kj->ki", W, self.pt), np.einsum("kij,kj->ki", self.W2, self.pt)
        self.MR, self.Mp = chain.M[:3, :3].copy(), chain.M[:3, 3].copy()
        self.lower, self.upper = chain.lower, chain.upper

    def fk(self, q: Array) -> tuple[Array, Array, Array, Array]:
        """At joints ``q`` (N, n): tip rotation (N, 3, 3) and position (N, 3), and per joint its world
        axis (N, n, 3) and a point on it (N, n, 3). Joint i turns by Rodrigues' formula
        ``E = I + s W + (1 - c) W^2`` (W the axis' cross-product matrix) and moves the frame by
        ``(I - E) point``; with R the rotation so far, ``R E = R + s (R W) + (1 - c) (R W^2)``, and
        ``R W`` is one matrix product of all N rotations (stacked as a 3N x 3 array) with W."""
        N, n = q.shape
        s, c = np.sin(q), 1.0 - np.cos(q)
        ws, a = np.empty((N, n, 3)), np.empty((N, n, 3))
        ws[:, 0], a[:, 0] = self.w[0], self.pt[0]
        R = np.eye(3) + s[:, 0, None, None] * self.W[0] + c[:, 0, None, None] * self.W2[0]
        p = -(s[:, :1] * self.Wpt[0] + c[:, :1] * self.W2pt[0])
        for i in range(1, n):
            R2 = R.reshape(-1, 3)
            ws[:, i] = (R2 @ self.w[i]).reshape(N, 3)
            a[:, i] = (R2 @ self.pt[i]).reshape(N, 3) + p
            p = p - (s[:, i, None] * (R2 @ self.Wpt[i]).reshape(N, 3)
                     + c[:, i, None] * (R2 @ self.W2pt[i]).reshape(N, 3))
            R = R + s[:, i, None, None] * (R2 @ self.W[i]).reshape(N, 3, 3) + c[:, i, None, None] * (
                R2 @ self.W2[i]).reshape(N, 3, 3)
        R2 = R.reshape(-1, 3)
        return (R2 @ self.MR).reshape(N, 3, 3), (R2 @ self.Mp).reshape(N, 3) + p, ws, a


_JW = np.array([kin.ROTATION_WEIGHT_M] * 3 + [1.0] * 3)


def _errors(R: Array, p: Array, R_t: Array, p_t: Array) -> tuple[Array, Array]:
    return se3.so3_log(R_t @ np.transpose(R, (0, 2, 1))), p_t - p


def solve_batch(bc: BatchChain, T_target: Array, q_seed: Array, max_iters: int = 60,
                max_step_rad: float = 0.4, done_scale: float = 0.05) -> kin.IKSolution:
    """:func:`kinematics.solve_ik` on a :class:`BatchChain`: the same Levenberg-Marquardt (weighted
    error, a step kept only when it lowers the cost, joints clipped to the limits, rows stopping when
    converged, stalled or damped past 1e6), solved in the dual form ``J^T (J J^T + lam I)^-1 e``
    (6 x 6 instead of n x n; the same step). A row is done within ``done_scale`` times the success
    tolerance in position (the weighted cost, as kinematics.solve_ik). Residuals are those of the last
    FK (FK-checked). Where :func:`jit_chain` gives a compiled chain, each row runs the same iterations
    in :mod:`.ik_jit`'s kernel (the same answers to rounding), else in numpy, all rows at once."""
    Tt = np.asarray(T_target, dtype=float).reshape(-1, 4, 4)
    q = np.clip(np.asarray(q_seed, dtype=float).reshape(-1, bc.n), bc.lower, bc.upper)
    N, n = q.shape
    if Tt.shape[0] != N:
        raise ValueError(f"T_target: expected {N} poses to match q_seed, got {Tt.shape[0]}")
    jc = jit_chain(bc.chain)
    if jc is not None:
        Q, pe, re = np.empty((N, n)), np.empty(N), np.empty(N)
        ik_jit.kernels()["solve_rows"](*jc.args, np.ascontiguousarray(Tt[:, :3, :3]), np.ascontiguousarray(Tt[:, :3, 3]),
                                       q, int(max_iters), float(max_step_rad), kin.ROTATION_WEIGHT_M,
                                       float((done_scale * kin.IK_POSITION_TOL_M) ** 2), Q, pe, re)
        return kin.IKSolution(Q, pe, re)
    R_t, p_t = Tt[:, :3, :3], Tt[:, :3, 3]
    R, p, ws, a = bc.fk(q)
    e_rot, e_pos = _errors(R, p, R_t, p_t)
    cost = kin._cost(e_rot, e_pos)
    lam = np.full(N, 1e-3)
    active = np.arange(N)
    stalled = np.zeros(N, bool)
    done_cost = (done_scale * kin.IK_POSITION_TOL_M) ** 2
    eye6 = np.eye(6)
    for _ in range(max_iters):
        keep = (cost[active] > done_cost) & (lam[active] < 1e6) & ~stalled[active]
        active = active[keep]
        if active.size == 0:
            break
        J = np.empty((active.size, 6, n))  # weighted, rows (omega, v of the tip point)
        wa = ws[active]
        J[:, :3] = np.transpose(wa, (0, 2, 1)) * kin.ROTATION_WEIGHT_M
        J[:, 3:] = np.transpose(se3.cross(wa, p[active, None, :] - a[active]), (0, 2, 1))
        e = np.concatenate([e_rot[active], e_pos[active]], axis=1) * _JW
        A = J @ np.transpose(J, (0, 2, 1)) + lam[active, None, None] * eye6
        dq = (np.transpose(J, (0, 2, 1)) @ np.linalg.solve(A, e[..., None]))[..., 0]
        big = np.abs(dq).max(axis=1)
        dq *= np.minimum(1.0, max_step_rad / np.maximum(big, 1e-12))[:, None]
        q_new = np.clip(q[active] + dq, bc.lower, bc.upper)
        Rn, pn, wn, an = bc.fk(q_new)
        er_new, ep_new = _errors(Rn, pn, R_t[active], p_t[active])
        c_new = kin._cost(er_new, ep_new)
        c_old = cost[active]
        better = c_new < c_old
        stalled[active] = better & (c_new > 0.999 * c_old)
        idx = active[better]
        q[idx], R[idx], p[idx], ws[idx], a[idx] = q_new[better], Rn[better], pn[better], wn[better], an[better]
        e_rot[idx], e_pos[idx], cost[idx] = er_new[better], ep_new[better], c_new[better]
        lam[active] = np.where(better, np.maximum(lam[active] * 0.3, 1e-7), lam[active] * 10.0)
    return kin.IKSolution(q, se3.norms(e_pos), se3.norms(e_rot))


_BATCH: dict[bytes, BatchChain | None] = {}


def batch_chain(chain: kin.Chain) -> BatchChain | None:
    """The :class:`BatchChain` of ``chain`` (built once), or None when a joint is prismatic."""
    key = chain.cache_key
    if key not in _BATCH:
        try:
            _BATCH[key] = BatchChain(chain)
        except ValueError:
            _BATCH[key] = None
    return _BATCH[key]


def solve_ik(chain: kin.Chain, T_target: Array, q_seed: Array, max_iters: int = 60,
             max_step_rad: float = 0.4) -> kin.IKSolution:
    """:func:`solve_batch` where the chain is all revolute, else :func:`kinematics.solve_ik`."""
    bc = batch_chain(chain)
    if bc is None:
        return kin.solve_ik(chain, T_target, q_seed, max_iters, max_step_rad)
    return solve_batch(bc, T_target, q_seed, max_iters, max_step_rad)


_TABLES: dict[tuple, SeedTable] = {}


def seed_table(chain: kin.Chain, size: int = 50_000, seed: int = 123) -> SeedTable:
    """A :class:`SeedTable` for ``chain``, built once per chain (its numbers), size and seed."""
    key = (chain.cache_key, size, seed)
    if key not in _TABLES:
        from scipy.spatial import cKDTree

        q = kin.random_configurations(chain, size, np.random.default_rng(seed))
        _TABLES[key] = SeedTable(q, cKDTree(pose_features(kin.fk(chain, q))))
    return _TABLES[key]


def _cost(sol: kin.IKSolution) -> Array:
    return sol.position_error_m**2 + (kin.ROTATION_WEIGHT_M * sol.rotation_error_rad) ** 2


def _merge(best: kin.IKSolution, rows: Array, sol: kin.IKSolution, k: int, pref: Array) -> None:
    """Rows ``rows`` of ``best`` take, among their ``k`` attempts in ``sol`` (len(rows) * k), the
    successful one nearest ``pref`` (len(rows), n), or else the one of least cost if it is lower."""
    ok = sol.success.reshape(rows.size, k)
    cost = _cost(sol).reshape(rows.size, k)
    dist = np.abs(sol.q.reshape(rows.size, k, -1) - pref[:, None, :]).sum(axis=2)
    pick = np.where(ok.any(axis=1), np.argmin(np.where(ok, dist, np.inf), axis=1), np.argmin(cost, axis=1))
    r = np.arange(rows.size)
    take = ok[r, pick] | (cost[r, pick] < _cost(best)[rows])
    src = (r * k + pick)[take]
    dst = rows[take]
    best.q[dst], best.position_error_m[dst] = sol.q[src], sol.position_error_m[src]
    best.rotation_error_rad[dst] = sol.rotation_error_rad[src]


def solve_many(chain: kin.Chain, T: Array, q_pref: Array, table: SeedTable, rng: np.random.Generator,
               restarts: int = 12, table_seeds: int = 8, rounds: int = 1) -> kin.IKSolution:
    """Batched global IK for targets ``T`` (N, 4, 4): damped least squares from ``q_pref`` (N, n); the
    rows still unsolved from their ``table_seeds`` nearest table configurations (the successful
    answer nearest ``q_pref`` kept); the rest from ``restarts`` random seeds each, for up to
    ``rounds`` rounds (one by default: the table's seeds already did better than random ones).
    Residuals are FK-checked."""
    T = np.asarray(T, dtype=float).reshape(-1, 4, 4)
    pref = np.asarray(q_pref, dtype=float).reshape(-1, chain.dof)
    best = solve_ik(chain, T, pref)
    todo = np.flatnonzero(~best.success)
    if todo.size and table_seeds > 0:
        seeds = table.nearest(T[todo], table_seeds).reshape(-1, chain.dof)
        _merge(best, todo, solve_ik(chain, np.repeat(T[todo], table_seeds, axis=0), seeds), table_seeds, pref[todo])
        todo = np.flatnonzero(~best.success)
    for _ in range(rounds if restarts > 0 else 0):
        if todo.size == 0:
            break
        seeds = kin.random_configurations(chain, todo.size * restarts, rng)
        _merge(best, todo, solve_ik(chain, np.repeat(T[todo], restarts, axis=0), seeds), restarts, pref[todo])
        todo = np.flatnonzero(~best.success)
    return best


def _sweep_configs(chain: kin.Chain, q_seed: Array, k: int = 12) -> Array:
    """``k`` copies of ``q_seed`` with the third joint swept over its range (the fifth at 0)."""
    q = np.repeat(q_seed[None], k, axis=0)
    q[:, 2] = np.linspace(chain.lower[2], chain.upper[2], k)
    q[:, 4] = 0.0
    return q


def _lm_seeds(arm: PinocchioArm, jc: ik_jit.JitChain | None, T: Array, seeds: Array, q_none: Array,
              max_iters: int = 20) -> tuple[Array, bool]:
    """LM (:meth:`PinocchioArm.solve`'s rules) towards ``T`` (4, 4) from each of ``seeds`` (k, n) in
    turn: the first answer within tolerance and True, else the last answer (``q_none`` when k is 0)
    and False. By :mod:`.ik_jit`'s kernel where ``jc`` is given (one call for all the seeds), else by
    pinocchio. Either way the caller FK-checks the answer."""
    if len(seeds) == 0:
        return q_none, False
    if jc is None:
        for s in seeds:
            q, ok = arm.solve(T, s, max_iters=max_iters)
            if ok:
                break
        return q, ok
    ab = _ABANDON if _ABANDON is not None else (-1, 1, 0.0, 0.0)
    q, e = np.empty(len(q_none)), np.empty(6)
    j = ik_jit.kernels()["first_success"](
        *jc.args, np.ascontiguousarray(T[:3, :3]), np.ascontiguousarray(T[:3, 3]), np.ascontiguousarray(seeds),
        int(max_iters), 0.5, kin.ROTATION_WEIGHT_M, _DONE_POS_M**2, _DONE_ROT_RAD**2, kin.IK_POSITION_TOL_M**2,
        float(kin.IK_ROTATION_TOL_RAD) ** 2, int(ab[0]), int(ab[1]), float(ab[2]), float(ab[3]), q, e)
    return q, j >= 0


def _closed(arm: PinocchioArm, chain: kin.Chain, T: Array, q_seed: Array, q_others: Array,
            tries: int | None = None, jc: ik_jit.JitChain | None = None) -> tuple[Array, bool]:
    """LM from the first ``tries`` (:data:`_CLOSED_TRIES`) of :func:`closed_seeds` in turn (the first success)."""
    return _lm_seeds(arm, jc, T, closed_seeds(chain, T, q_seed, q_others)[:tries or _CLOSED_TRIES], q_seed)


def solve_one(arm: PinocchioArm, chain: kin.Chain, T: Array, q_seed: Array, table: SeedTable,
              rng: np.random.Generator, restarts: int = 12, table_seeds: int = 16,
              seed_iters: int = 5) -> kin.IKSolution:
    """IK for one target ``T`` (4, 4) with pinocchio: from ``q_seed`` (n,) when its flange is within
    10 cm and 30 degrees of the target (``seed_iters`` iterations: a seed near the answer converges
    in a few), then from the nearest ``table_seeds`` table configurations in turn (the first success
    is kept). Where the chain has the closed form of :mod:`.ik_rollfixed` (Baxter), a target no table
    seed reached gets its branches with the third joint swept over its range (:data:`_SWEEP`), and,
    if :data:`_CLOSED_AFTER` says so, earlier ones with it held at the seed's, 0 and the three
    nearest table seeds'. A target none of them reaches goes to :func:`solve_many`
    (three rounds of restarts) for its least-squares best. A batch of one, FK-checked: a closed-form
    branch is only a seed. A seed that stops converging is given up early (:data:`_ABANDON`)."""
    jc = jit_chain(chain)
    dp, dr = arm.residual(q_seed, T)
    q, ok = q_seed, False
    if dp < _NEAR_M and dr < _NEAR_RAD:  # a far seed would spend its iterations travelling
        q, ok = _lm_seeds(arm, jc, T, q_seed[None], q_seed, max_iters=seed_iters)
    if not ok:  # the nearest few first (most targets converge from the first): a small query is cheaper
        few = min(_FIRST_SEEDS, table_seeds)
        near = table.nearest(T[None], few)[0]
        split = few if _CLOSED_AFTER is None else min(_CLOSED_AFTER, few)
        q, ok = _lm_seeds(arm, jc, T, near[:split], q)
        if not ok and _CLOSED_AFTER is not None:
            q, ok = _closed(arm, chain, T, q_seed, near[:3], jc=jc)
            if not ok:
                q, ok = _lm_seeds(arm, jc, T, near[split:], q)
        if not ok and table_seeds > few:
            q, ok = _lm_seeds(arm, jc, T, table.nearest(T[None], table_seeds)[0][few:], q)
    if not ok and _SWEEP and ik_rollfixed.for_chain(chain) is not None:
        q, ok = _closed(arm, chain, T, q_seed, _sweep_configs(chain, q_seed, _SWEEP[0]), tries=_SWEEP[1], jc=jc)
    if not ok:
        return solve_many(chain, T[None], q_seed[None], table, rng, restarts, table_seeds=0, rounds=3)
    dp, dr = arm.residual(q, T)
    sol = kin.IKSolution(q[None].copy(), np.array([dp]), np.array([dr]))
    if not sol.success[0]:  # pinocchio and our FK disagree: never expected, never hidden
        return solve_many(chain, T[None], q_seed[None], table, rng, restarts, table_seeds=0, rounds=3)
    return sol


__all__ = ["BatchChain", "PinocchioArm", "SeedTable", "batch_chain", "closed_seeds", "pose_features", "seed_table",
           "jit_chain", "solve_batch", "solve_ik", "solve_many", "solve_one"]

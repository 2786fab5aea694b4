"""Serial-chain kinematics: URDF joint chains as product-of-exponentials, batched FK, Jacobians and IK.

A chain from a base link to a tip link is turned into *space-frame* screw axes ``Slist`` (one
column ``(omega, v)`` per moving joint, angular part first, Lynch and Park's notation) and the
home pose ``M = T_base_tip(q = 0)``, so ``T_base_tip(q) = exp([S1] q1) ... exp([Sn] qn) @ M``.

Everything is vectorised over a leading batch axis: ``q`` of shape ``(N, n)`` gives poses of
shape ``(N, 4, 4)``. Inverse kinematics is a Levenberg-Marquardt (damped least squares) solve
on position and orientation together, projected onto the joint limits after every step, with
the per-row damping adapted on success or failure. Rotations are logged with :func:`se3.so3_log`.
Metres and radians throughout.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import se3
from .errors import DocumentError

Array = NDArray[np.float64]

#: IK success: position within this (m) ...
IK_POSITION_TOL_M = 1e-3
#: ... and orientation within this (rad), i.e. 1 mm and 0.5 degree
IK_ROTATION_TOL_RAD = np.deg2rad(0.5)
#: metres per radian when position and orientation errors are combined in one cost
ROTATION_WEIGHT_M = 0.1


# ----------------------------------------------------------------------------- URDF


@dataclass(frozen=True)
class UrdfJoint:
    """One URDF joint: ``T_parent_joint`` is its origin in the parent link, ``axis`` in the joint frame."""

    name: str
    type: str
    parent: str
    child: str
    T_parent_joint: Array
    axis: Array
    lower: float
    upper: float
    velocity: float


def _floats(text: str | None, n: int, default: float = 0.0) -> Array:
    if text is None:
        return np.full(n, default)
    vals = np.array([float(x) for x in text.split()])
    if vals.shape != (n,):
        raise ValueError(f"expected {n} numbers, got {text!r}")
    return vals


def parse_urdf(source: str | Path) -> dict[str, UrdfJoint]:
    """The joints of a URDF file (or URDF text), keyed by child link name.

    Raises :class:`DocumentError` for unreadable files, malformed XML or bad numbers.
    """
    text = str(source)
    where = "<urdf text>"
    if not text.lstrip().startswith("<"):
        where = text
        try:
            text = Path(text).read_text()
        except OSError as exc:
            raise DocumentError(f"cannot read URDF: {exc.strerror}", file=where) from None
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise DocumentError(f"not valid URDF XML: {exc}", file=where) from None
    joints: dict[str, UrdfJoint] = {}
    # only the robot's own <joint> children: <transmission> (ros_control) and <gazebo> blocks also hold
    # <joint name=...> elements, without parent/child links
    for j in root.findall("joint"):
        try:
            origin = j.find("origin")
            xyz = _floats(origin.get("xyz") if origin is not None else None, 3)
            rpy = _floats(origin.get("rpy") if origin is not None else None, 3)
            axis_el = j.find("axis")
            axis = _floats(axis_el.get("xyz") if axis_el is not None else None, 3, 0.0)
            if axis_el is None:
                axis = np.array([1.0, 0.0, 0.0])
            lim = j.find("limit")
            jtype = j.get("type", "fixed")
            big = 2.0 * np.pi if jtype == "continuous" else 0.0
            lower = float(lim.get("lower", -big)) if lim is not None else -big
            upper = float(lim.get("upper", big)) if lim is not None else big
            if jtype == "continuous":
                lower, upper = -2.0 * np.pi, 2.0 * np.pi
            velocity = float(lim.get("velocity", np.inf)) if lim is not None else np.inf
            parent, child = j.find("parent").get("link"), j.find("child").get("link")
        except (AttributeError, TypeError, ValueError) as exc:
            raise DocumentError(f"bad joint {j.get('name')!r}: {exc}", file=where) from None
        if np.linalg.norm(axis) < 1e-9 and jtype not in ("fixed",):
            raise DocumentError(f"joint {j.get('name')!r} has a zero axis", file=where)
        from scipy.spatial.transform import Rotation  # here: scipy is slow to import, and only URDFs need it

        T = se3.transform_from(Rotation.from_euler("xyz", rpy).as_matrix(), xyz)
        n = np.linalg.norm(axis)
        joints[child] = UrdfJoint(j.get("name", child), jtype, parent, child, T,
                                  axis / n if n > 0 else axis, lower, upper, velocity)
    return joints


def chain_joints(joints: dict[str, UrdfJoint], base_link: str, tip_link: str) -> list[UrdfJoint]:
    """The joints from ``base_link`` down to ``tip_link``, base first; DocumentError if not connected."""
    out: list[UrdfJoint] = []
    link = tip_link
    while link != base_link:
        if link not in joints:
            links = sorted({j.child for j in joints.values()} | {j.parent for j in joints.values()})
            raise DocumentError(f"no chain from link {base_link!r} to {tip_link!r} (links: {', '.join(links)})")
        out.append(joints[link])
        link = joints[link].parent
    return out[::-1]


def root_link(joints: dict[str, UrdfJoint]) -> str:
    """The link that is nobody's child."""
    roots = {j.parent for j in joints.values()} - set(joints)
    if len(roots) != 1:
        raise DocumentError(f"expected one root link, found {sorted(roots)}")
    return roots.pop()


# ----------------------------------------------------------------------------- chain


@dataclass(frozen=True)
class Chain:
    """A serial chain in product-of-exponentials form.

    ``Slist`` is (6, n): space-frame screw axes ``(omega, v)`` of the moving joints at q = 0;
    ``M`` is ``T_base_tip`` at q = 0; limits are (n,) arrays in rad (or m), rad/s.
    ``joint_points`` is (n, 3), a point on each joint axis at q = 0 (base frame).
    """

    joint_names: tuple[str, ...]
    Slist: Array
    M: Array
    lower: Array
    upper: Array
    velocity: Array
    joint_points: Array

    @property
    def dof(self) -> int:
        """Number of moving joints."""
        return len(self.joint_names)

    @cached_property
    def cache_key(self) -> bytes:
        """The chain's numbers (screws, home pose, limits, joint points) as bytes: the key of what is
        built once per chain (seed tables, batched and closed-form solvers)."""
        return b"".join(np.ascontiguousarray(a, dtype=float).tobytes()
                        for a in (self.Slist, self.M, self.lower, self.upper, self.joint_points))

    @cached_property
    def screw_terms(self) -> list:
        """Per joint the constant parts of its exponential (see :func:`_screw_terms`)."""
        return [_screw_terms(self.Slist[:, i]) for i in range(self.dof)]

    @classmethod
    def from_joints(cls, joints: list[UrdfJoint]) -> "Chain":
        """Build from URDF joints ordered base to tip (fixed joints fold into neighbours)."""
        T = np.eye(4)
        names, screws, lo, hi, vel, pts = [], [], [], [], [], []
        for j in joints:
            T = T @ j.T_parent_joint
            if j.type == "fixed":
                continue
            if j.type not in ("revolute", "continuous", "prismatic"):
                raise DocumentError(f"joint {j.name!r}: type {j.type!r} not supported in a serial chain")
            w = T[:3, :3] @ j.axis
            p = T[:3, 3]
            screws.append(np.concatenate([w, -np.cross(w, p)]) if j.type != "prismatic"
                          else np.concatenate([np.zeros(3), w]))
            names.append(j.name)
            lo.append(j.lower)
            hi.append(j.upper)
            vel.append(j.velocity)
            pts.append(p.copy())
        if not names:
            raise DocumentError("the chain has no moving joints")
        return cls(tuple(names), np.array(screws).T, T, np.array(lo), np.array(hi), np.array(vel), np.array(pts))

    @classmethod
    def from_urdf(cls, source: str | Path, tip_link: str, base_link: str | None = None) -> "Chain":
        """Chain of a URDF from ``base_link`` (default: the root link) to ``tip_link``."""
        joints = parse_urdf(source)
        return cls.from_joints(chain_joints(joints, base_link or root_link(joints), tip_link))


def _exp_batch(S: Array, theta: Array) -> tuple[Array, Array]:
    """Rotation (N, 3, 3) and translation (N, 3) of ``exp([S] theta)`` for one screw, N angles."""
    return _exp_terms(_screw_terms(S), theta, S[3:])


def _screw_terms(S: Array) -> tuple[Array, ...] | None:
    """``[w]``, ``[w]^2``, ``[w] v``, ``[w]^2 v`` of a revolute screw, None for a prismatic one."""
    w, v = S[:3], S[3:]
    if np.dot(w, w) < 1e-12:
        return None
    W = se3.skew(w)
    W2 = W @ W
    return W, W2, W @ v, W2 @ v, v


def _exp_terms(terms: tuple[Array, ...] | None, theta: Array, v: Array | None = None) -> tuple[Array, Array]:
    N = theta.shape[0]
    if terms is None:
        return np.broadcast_to(np.eye(3), (N, 3, 3)), theta[:, None] * v
    W, W2, Wv, W2v, v = terms
    s, c = np.sin(theta)[:, None], np.cos(theta)[:, None]
    R = np.eye(3) + s[:, :, None] * W + (1.0 - c)[:, :, None] * W2
    p = theta[:, None] * v + (1.0 - c) * Wv + (theta[:, None] - s) * W2v
    return R, p


def _cross(a: Array, b: Array) -> Array:
    """Row-wise cross product of (..., 3) arrays (np.cross is slow on small batches)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def _as_batch(chain: Chain, q: ArrayLike) -> tuple[Array, tuple[int, ...]]:
    q = np.asarray(q, dtype=float)
    if q.shape[-1:] != (chain.dof,):
        raise ValueError(f"q: expected shape (..., {chain.dof}), got {q.shape}")
    return q.reshape(-1, chain.dof), q.shape[:-1]


def fk(chain: Chain, q: ArrayLike) -> Array:
    """``T_base_tip`` for joints ``q`` of shape (..., n); returns (..., 4, 4)."""
    T, _ = fk_jacobian(chain, q, jacobian=False)
    return T


def fk_jacobian(chain: Chain, q: ArrayLike, jacobian: bool = True) -> tuple[Array, Array | None]:
    """``T_base_tip`` (..., 4, 4) and the space Jacobian (..., 6, n) (rows ``(omega, v)``) at ``q``."""
    qb, lead = _as_batch(chain, q)
    N, n = qb.shape
    R = np.broadcast_to(np.eye(3), (N, 3, 3)).copy()
    p = np.zeros((N, 3))
    J = np.empty((N, 6, n)) if jacobian else None
    terms = chain.screw_terms
    for i in range(n):
        S = chain.Slist[:, i]
        if J is not None:
            Rw = R @ S[:3]
            J[:, :3, i] = Rw
            J[:, 3:, i] = R @ S[3:] + _cross(p, Rw)
        Ri, pi = _exp_terms(terms[i], qb[:, i], S[3:])
        p = p + (R @ pi[:, :, None])[:, :, 0]
        R = R @ Ri
    T = np.empty((N, 4, 4))
    T[:, :3, :3] = R @ chain.M[:3, :3]
    T[:, :3, 3] = np.einsum("nij,j->ni", R, chain.M[:3, 3]) + p
    T[:, 3] = (0.0, 0.0, 0.0, 1.0)
    return T.reshape(*lead, 4, 4), (J.reshape(*lead, 6, n) if J is not None else None)


def pose_errors(T: Array, T_target: Array) -> tuple[Array, Array]:
    """Space-frame error twists-to-go for stacks of poses (N, 4, 4): rotation vectors of
    ``R_target R^T`` (N, 3) and position differences ``p_target - p`` (N, 3)."""
    e_rot = se3.so3_log(T_target[:, :3, :3] @ np.transpose(T[:, :3, :3], (0, 2, 1))).reshape(-1, 3)
    return e_rot, T_target[:, :3, 3] - T[:, :3, 3]


@dataclass
class IKSolution:
    """Batched IK output: joints (N, n), position error (N,) in m, rotation error (N,) in rad."""

    q: Array
    position_error_m: Array
    rotation_error_rad: Array

    @property
    def success(self) -> Array:
        """(N,) bool: within 1 mm and 0.5 degree."""
        return (self.position_error_m <= IK_POSITION_TOL_M) & (self.rotation_error_rad <= IK_ROTATION_TOL_RAD)


def _cost(e_rot: Array, e_pos: Array) -> Array:
    return (ROTATION_WEIGHT_M**2) * np.einsum("ij,ij->i", e_rot, e_rot) + np.einsum("ij,ij->i", e_pos, e_pos)


def solve_ik(chain: Chain, T_target: ArrayLike, q_seed: ArrayLike, max_iters: int = 60,
             max_step_rad: float = 0.4) -> IKSolution:
    """Damped least squares IK for a batch: targets ``T_base_tip`` (N, 4, 4), seeds (N, n).

    Each row runs Levenberg-Marquardt on the weighted 6-D error (orientation weighted by
    :data:`ROTATION_WEIGHT_M` metres per radian), clipped to the joint limits; a step is kept
    only if it lowers the error. Rows stop when converged well inside the success tolerance, or
    when they stagnate (a kept step lowering the cost by less than 0.1 %).
    Returns the best joints found and their true residuals (checked with FK). A pose the chain
    cannot reach (or a 5-DoF arm asked for a 6-D pose) gives its least-squares best.
    """
    Tt = np.asarray(T_target, dtype=float).reshape(-1, 4, 4)
    q = np.clip(np.asarray(q_seed, dtype=float).reshape(-1, chain.dof), chain.lower, chain.upper).copy()
    N, n = q.shape
    if Tt.shape[0] != N:
        raise ValueError(f"T_target: expected {N} poses to match q_seed, got {Tt.shape[0]}")
    lam = np.full(N, 1e-3)
    T, J = fk_jacobian(chain, q)
    e_rot, e_pos = pose_errors(T, Tt)
    cost = _cost(e_rot, e_pos)
    active = np.arange(N)
    stalled = np.zeros(N, bool)
    W = np.array([ROTATION_WEIGHT_M] * 3 + [1.0] * 3)
    done_cost = (0.05 * IK_POSITION_TOL_M) ** 2
    for _ in range(max_iters):
        keep = (cost[active] > done_cost) & (lam[active] < 1e6) & ~stalled[active]
        active = active[keep]
        if active.size == 0:
            break
        Ta, Ja = T[active], J[active]
        Jw, Jv = Ja[:, :3, :], Ja[:, 3:, :]
        # linear velocity of the tip point: v_s + omega x p
        Jv = Jv + _cross(Jw.transpose(0, 2, 1), Ta[:, None, :3, 3]).transpose(0, 2, 1)
        Jg = np.concatenate([Jw, Jv], axis=1) * W[None, :, None]
        e = np.concatenate([e_rot[active], e_pos[active]], axis=1) * W
        JT = Jg.transpose(0, 2, 1)
        A = JT @ Jg + lam[active, None, None] * np.eye(n)
        dq = np.linalg.solve(A, np.einsum("nij,nj->ni", JT, e)[..., None])[..., 0]
        big = np.abs(dq).max(axis=1)
        dq *= np.minimum(1.0, max_step_rad / np.maximum(big, 1e-12))[:, None]
        q_new = np.clip(q[active] + dq, chain.lower, chain.upper)
        T_new, J_new = fk_jacobian(chain, q_new)
        er_new, ep_new = pose_errors(T_new, Tt[active])
        c_new = _cost(er_new, ep_new)
        better = c_new < cost[active]
        stalled[active] = better & (c_new > 0.999 * cost[active])
        idx = active[better]
        q[idx], T[idx], J[idx] = q_new[better], T_new[better], J_new[better]
        e_rot[idx], e_pos[idx], cost[idx] = er_new[better], ep_new[better], c_new[better]
        lam[active] = np.where(better, np.maximum(lam[active] * 0.3, 1e-7), lam[active] * 10.0)
    return IKSolution(q, np.linalg.norm(e_pos, axis=1), np.linalg.norm(e_rot, axis=1))


def random_configurations(chain: Chain, n: int, rng: np.random.Generator) -> Array:
    """``n`` joint vectors (n, dof) uniform within the limits (continuous joints: within [-pi, pi])."""
    lo, hi = np.maximum(chain.lower, -np.pi), np.minimum(chain.upper, np.pi)
    return rng.uniform(lo, hi, size=(n, chain.dof))


def solve_ik_multistart(chain: Chain, T_target: ArrayLike, q_pref: ArrayLike, restarts: int = 12,
                        rng: np.random.Generator | None = None, rounds: int = 3) -> IKSolution:
    """IK for a batch of targets (N, 4, 4) from preferred joints ``q_pref`` (N, n), then, for the rows
    still unsolved, from ``restarts`` random seeds each (up to ``rounds`` times). Among successful
    solutions the one closest to ``q_pref`` is kept; otherwise the one with the least cost."""
    Tt = np.asarray(T_target, dtype=float).reshape(-1, 4, 4)
    pref = np.asarray(q_pref, dtype=float).reshape(-1, chain.dof)
    rng = rng if rng is not None else np.random.default_rng(0)
    best = solve_ik(chain, Tt, pref)
    for _ in range(rounds):
        todo = np.flatnonzero(~best.success)
        if todo.size == 0 or restarts <= 0:
            break
        seeds = random_configurations(chain, todo.size * restarts, rng)
        sol = solve_ik(chain, np.repeat(Tt[todo], restarts, axis=0), seeds)
        ok = sol.success.reshape(todo.size, restarts)
        cost = (sol.position_error_m**2 + (ROTATION_WEIGHT_M * sol.rotation_error_rad) ** 2).reshape(todo.size, restarts)
        dist = np.abs(sol.q.reshape(todo.size, restarts, -1) - pref[todo, None, :]).sum(axis=2)
        score = np.where(ok, dist, np.inf)
        pick = np.where(ok.any(axis=1), np.argmin(score, axis=1), np.argmin(cost, axis=1))
        flat = np.arange(todo.size) * restarts + pick
        old_cost = best.position_error_m[todo] ** 2 + (ROTATION_WEIGHT_M * best.rotation_error_rad[todo]) ** 2
        take = ok[np.arange(todo.size), pick] | (cost[np.arange(todo.size), pick] < old_cost)
        rows, src = todo[take], flat[take]
        best.q[rows] = sol.q[src]
        best.position_error_m[rows] = sol.position_error_m[src]
        best.rotation_error_rad[rows] = sol.rotation_error_rad[src]
    return best

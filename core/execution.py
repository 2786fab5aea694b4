"""Running tool trajectories on a robot: execution reports and the choice among candidates.

:func:`execute_trajectory` turns a tool trajectory into joints with a per-component report (abort
when the functional component cannot be executed in full, otherwise execute what is reachable);
:func:`choose_candidate` picks, among contact-pose candidates, the reachable one with least joint
motion. Robots with a closed form (``UrdfRobot.analytic``) are tracked branch by branch in
vectorised passes; the others by batched numerical IK (a sampled pass over all candidates, then a few
solved with every pose at once); :func:`execute_trajectory` follows a path pose by pose with seeded
IK. Re-exported by :mod:`tooluse.core.robot`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import ik as ik_lib
from . import kinematics as kin
from . import se3
from .errors import DocumentError
from .robot import Robot, UrdfRobot

Array = kin.Array

COMPONENTS = ("preparation", "contact", "functional", "finishing")
#: poses between global (multi-start) IK attempts while a trajectory's start is still out of reach
_REACQUIRE_EVERY = 8


@dataclass
class ComponentReport:
    """One trajectory component: poses, how many were executed, and the largest IK residual over
    all its poses (m, rad); for skipped poses this is how far the best attempt stayed off."""

    poses: int
    executed: int
    max_position_error_m: float
    max_rotation_error_rad: float

    @property
    def fraction(self) -> float:
        """Executed fraction in [0, 1] (1 for an empty component)."""
        return self.executed / self.poses if self.poses else 1.0


@dataclass
class ExecutionReport:
    """The outcome of :func:`execute_trajectory` for one pose trajectory.

    ``executed`` (P,) marks the poses that are executed; ``joints`` (list of (dof,) arrays) and
    ``flange_poses`` (list of ``T_world_flange``, computed by FK from those joints) hold one entry
    per executed pose, in order. When ``aborted`` nothing is executed and ``reason`` says why.
    """

    components: dict[str, ComponentReport]
    executed: Array
    joints: list[Array]
    flange_poses: list[Array]
    aborted: bool = False
    reason: str | None = None
    total_joint_motion: float = 0.0
    max_joint_step_rad: float = 0.0
    min_duration_s: float = 0.0

    @property
    def complete(self) -> bool:
        """True when nothing was aborted or skipped."""
        return not self.aborted and bool(np.all(self.executed))

    def fraction(self, component: str) -> float:
        """Executed fraction of one component (0 when aborted)."""
        return 0.0 if self.aborted else self.components[component].fraction


@dataclass
class CandidateChoice:
    """The chosen candidate: its index, joints and ``T_world_flange`` per executed pose, its report
    and its total joint motion (sum of absolute joint changes, rad)."""

    index: int
    joints: list[Array]
    flange_poses: list[Array]
    report: ExecutionReport
    total_joint_motion: float
    #: how many candidates there were, and how many were tracked in full
    considered: int = 0
    fully_checked: int = 0


def _target_transforms(robot: Robot, Tw: Array, T_flange_tool: ArrayLike) -> tuple[Array, Array]:
    """Check the world tool poses ``Tw`` (P, 4, 4) and return ``(inv(T_world_base), inv(T_flange_tool))``."""
    if Tw.ndim != 3 or Tw.shape[1:] != (4, 4) or len(Tw) == 0 or not _all_finite(Tw):
        raise DocumentError(f"T_world_tools: expected a non-empty list of finite 4x4 poses, got shape {Tw.shape}")
    return se3.inv(robot.T_world_base), se3.inv(se3.check_transform(T_flange_tool, "T_flange_tool"))


def _flange_targets(robot: Robot, T_world_tools: Any, T_flange_tool: ArrayLike) -> Array:
    """``T_base_flange`` (P, 4, 4) = inv(T_world_base) @ T_world_tool @ inv(T_flange_tool)."""
    Tw = np.asarray(T_world_tools, dtype=float)
    A, B = _target_transforms(robot, Tw, T_flange_tool)
    return se3.sandwich(A, Tw, B)


#: a component label's code in :class:`_Batch` (its index in :data:`COMPONENTS`)
_CODE = {c: i for i, c in enumerate(COMPONENTS)}
_FUNCTIONAL = _CODE["functional"]


class _Batch:
    """Candidates as flat arrays: world tool poses ``W`` (sum P, 4, 4), component codes ``code`` (sum P,)
    (indices into :data:`COMPONENTS`: comparing 30,000 small integers is a tenth of comparing the
    strings), the first pose's index of each candidate ``start`` (K,) and their sizes (K,). Flange
    targets are ``A @ W @ B`` (:func:`_flange_targets`), made only for the poses asked for
    (:meth:`targets`): the closed-form choice needs a few poses of each candidate and all of a few
    candidates only."""

    def __init__(self, W: Array, code: Array, start: Array, size: Array, A: Array, B: Array) -> None:
        self.W, self.code, self.start, self.size, self.A, self.B = W, code, start, size, A, B
        self._T: Array | None = None

    def targets(self, rows: Array) -> Array:
        """Flange targets of the flat poses ``rows`` (any shape): (*rows.shape, 4, 4)."""
        rows = np.asarray(rows)
        if self._T is not None:
            return self._T[rows]
        return se3.sandwich(self.A, self.W[rows.reshape(-1)], self.B).reshape(rows.shape + (4, 4))

    @property
    def T(self) -> Array:
        """Every flange target (sum P, 4, 4)."""
        if self._T is None:
            self._T = se3.sandwich(self.A, self.W, self.B)
        return self._T

    @property
    def lab(self) -> Array:
        """Every pose's component label (sum P,), as strings."""
        return np.asarray(COMPONENTS)[self.code]

    @property
    def Ts(self) -> list[Array]:
        return [self.T[a:a + n] for a, n in zip(self.start, self.size)]

    @property
    def labels(self) -> list[Array]:
        lab = self.lab
        return [lab[a:a + n] for a, n in zip(self.start, self.size)]


def _all_finite(x: Array) -> bool:
    """Whether every entry of ``x`` is finite: its sum is (one pass, no temporary), else ask each entry
    (a sum of finite values can overflow)."""
    return bool(np.isfinite(x.sum()) or np.all(np.isfinite(x)))


def _flange_targets_many(robot: Robot, candidates: list, T_flange_tool: ArrayLike) -> _Batch:
    """:func:`_flange_targets` and :func:`_check_components` of every candidate in one array pass
    (the poses are checked now, the targets made when asked for)."""
    K = len(candidates)
    poses_all = [poses for poses, _ in candidates]
    comps_all = [comps for _, comps in candidates]
    sizes = np.fromiter(map(len, poses_all), int, K)
    lens = np.fromiter(map(len, comps_all), int, K)
    try:
        if all(isinstance(poses, np.ndarray) and poses.ndim == 3 for poses in poses_all):  # apply_skill's
            flat = np.concatenate(poses_all).astype(float, copy=False)
        else:  # lists of 4x4s: numpy walks every pose (~1 us each)
            flat = np.asarray([p for poses in poses_all for p in poses], dtype=float)
    except ValueError:  # ragged: let the per-candidate check say which
        flat = None
    if flat is None or flat.ndim != 3 or flat.shape[1:] != (4, 4) or sizes.min() == 0:
        Ts = [_flange_targets(robot, poses, T_flange_tool) for poses, _ in candidates]
        labs = [_check_components(list(c), len(T)) for T, (_, c) in zip(Ts, candidates)]
        codes = np.array([_CODE[c] for c in np.concatenate(labs)], dtype=np.int8)
        return _Batch(np.concatenate(Ts), codes, np.cumsum(sizes) - sizes, sizes, np.eye(4), np.eye(4))
    A, B = _target_transforms(robot, flat, T_flange_tool)
    if np.any(lens != sizes):
        k = int(np.flatnonzero(lens != sizes)[0])
        raise DocumentError(f"components: expected {sizes[k]} labels (one per pose), got {lens[k]}")
    return _Batch(flat, _label_array(comps_all), np.cumsum(sizes) - sizes, sizes, A, B)


def _label_array(labels: list) -> Array:
    """Every candidate's component labels (``labels``: one sequence per candidate) as one array of
    codes (sum P,) (:data:`_CODE`), each distinct label sequence checked and converted once:
    candidates from one skill mostly share theirs (converting 30,000 strings one candidate at a time
    cost ~3 ms, most of the batch's time). A list equal to the last candidate's (the same object, or
    equal element by element: list equality compares the interned strings by identity first, ~0.1 us
    against ~0.5 us to hash a tuple of them) reuses its codes."""
    seen: dict[tuple, Array] = {}
    per = []
    last, arr = None, None
    for comps in labels:
        if comps is not last and not (type(comps) is list and type(last) is list and comps == last):
            key = tuple(comps)
            arr = seen.get(key)
            if arr is None:
                bad = sorted(set(key) - set(COMPONENTS))
                if bad:
                    raise DocumentError(f"components: unknown labels {bad}; expected {', '.join(COMPONENTS)}")
                arr = seen[key] = np.array([_CODE[c] for c in key], dtype=np.int8)
            last = comps
        per.append(arr)
    return np.concatenate(per)


def _check_components(components: list[str], n: int) -> Array:
    if len(components) != n:
        raise DocumentError(f"components: expected {n} labels (one per pose), got {len(components)}")
    bad = sorted(set(components) - set(COMPONENTS))
    if bad:
        raise DocumentError(f"components: unknown labels {bad}; expected {', '.join(COMPONENTS)}")
    return np.asarray(components)


def _track(robot: Robot, T: Array, lengths: Array, q_pref: Array, functional: Array) -> tuple[Array, ...]:
    """Follow K padded pose paths T (K, P, 4, 4) from joints ``q_pref`` (K, dof): each pose is seeded
    from the last executed joints. A path whose start is out of reach is re-acquired by global IK
    (preferring ``q_pref``) every few poses and at functional poses.
    Returns q (K, P, dof), position and rotation residuals (K, P), ok (K, P).
    """
    K, P = T.shape[:2]
    q = np.zeros((K, P, robot.dof))
    pe, re = np.full((K, P), np.inf), np.full((K, P), np.inf)
    ok = np.zeros((K, P), bool)
    last = q_pref.copy()
    started = np.zeros(K, bool)
    for p in range(P):
        rows = np.flatnonzero(p < lengths)
        if rows.size == 0:
            break
        sol = robot.ik_track(T[rows, p], last[rows])
        fresh = ~started[rows] & ~sol.success & ((p % _REACQUIRE_EVERY == 0) | functional[rows, p])
        if np.any(fresh):
            again = robot.ik_many(T[rows[fresh], p], q_pref[rows[fresh]])
            for name in ("q", "position_error_m", "rotation_error_rad"):
                getattr(sol, name)[fresh] = getattr(again, name)
        good = sol.success
        q[rows, p], pe[rows, p], re[rows, p], ok[rows, p] = sol.q, sol.position_error_m, sol.rotation_error_rad, good
        last[rows[good]] = sol.q[good]
        # an unstarted path keeps its best attempt as the next seed: it approaches the reachable region
        last[rows[~good & ~started[rows]]] = sol.q[~good & ~started[rows]]
        started[rows[good]] = True
    return q, pe, re, ok


def _report(robot: Robot, labels: Array, q: Array, pe: Array, re: Array, ok: Array,
            q_start: Array | None, T_base_flange: Array | None = None) -> ExecutionReport:
    """Build the report of one tracked path (q (P, dof), residuals (P,), ok (P,)). ``T_base_flange``
    (P, 4, 4): the FK of ``q`` where the caller has it already, as ``kin.fk(robot.chain, q)`` (a
    :class:`UrdfRobot`'s batched FK: row by row, so the same floats as FK of the executed rows
    alone), used for the flange poses instead of a second FK."""
    comps = {}
    for c in COMPONENTS:
        m = labels == c
        comps[c] = ComponentReport(int(m.sum()), int((ok & m).sum()), float(pe[m].max()) if m.any() else 0.0,
                                   float(re[m].max()) if m.any() else 0.0)
    f = comps["functional"]
    if f.poses == 0 or f.executed < f.poses:
        first = int(np.flatnonzero((labels == "functional") & ~ok)[0]) if f.poses else -1
        reason = ("the trajectory has no functional component" if f.poses == 0 else
                  f"functional component not executable in full: {f.executed}/{f.poses} poses reachable; "
                  f"pose {first} misses by {pe[first] * 1000:.1f} mm, {np.rad2deg(re[first]):.1f} deg")
        return ExecutionReport(comps, np.zeros(len(labels), bool), [], [], True, reason)
    qs = q[ok]
    if not (np.all(np.isfinite(qs)) and np.all(qs >= robot.lower - 1e-9) and np.all(qs <= robot.upper + 1e-9)):
        raise AssertionError("IK returned joints outside the limits")  # solver invariant, never expected
    path = qs if q_start is None else np.vstack([q_start, qs])
    steps = np.abs(np.diff(path, axis=0)) if len(path) > 1 else np.zeros((1, robot.dof))
    vel = np.where(np.isfinite(robot.velocity_limits) & (robot.velocity_limits > 0), robot.velocity_limits, np.inf)
    reuse = T_base_flange is not None and type(robot).fk is UrdfRobot.fk
    return ExecutionReport(
        comps, ok.copy(), [x.copy() for x in qs], list(robot.T_world_base @ (T_base_flange[ok] if reuse else robot.fk(qs))),
        False, None,
        float(steps.sum()), float(steps.max()), float((steps / vel).max(axis=1).sum()))


def _start_configurations(robot: Robot, T: Array, q0: Array, alternatives: int) -> Array:
    """Joints at pose ``T`` (4, 4): the solution nearest ``q0`` first, then up to ``alternatives``
    distinct others (other IK branches) found from random seeds; (k, dof)."""
    first = robot.ik_many(T[None], q0[None])
    out = [first.q[0]]
    if alternatives > 0 and isinstance(robot, UrdfRobot):
        seeds = kin.random_configurations(robot.chain, 4 * alternatives, robot._rng)
        sol = robot.ik_track(np.repeat(T[None], len(seeds), axis=0), seeds)
        for q in sol.q[sol.success]:
            if len(out) > alternatives:
                break
            if all(np.abs(q - o).max() > 0.3 for o in out):
                out.append(q)
    return np.array(out)


def execute_trajectory(robot: Robot, T_world_tools: list[ArrayLike], components: list[str],
                       T_flange_tool: ArrayLike, q_start: ArrayLike | None = None,
                       alternatives: int = 3) -> ExecutionReport:
    """Joints for a tool trajectory held at grasp ``T_flange_tool`` (4, 4).

    ``T_world_tools`` is a list of P tool poses (4, 4, world frame), ``components`` P labels
    (preparation, contact, functional, finishing). The arm configuration is chosen at the first
    functional pose (nearest ``q_start``, default ``robot.home``, plus up to ``alternatives``
    other IK branches); from there every pose is solved from its neighbour's joints, so joints
    move continuously; the branch executing most poses (then least motion) wins. The report
    aborts (nothing executed) when any functional pose is out of reach; otherwise the reachable
    poses of the other components are executed and the rest skipped and reported. Joints are
    always within limits and finite.
    """
    T = _flange_targets(robot, T_world_tools, T_flange_tool)
    labels = _check_components(list(components), len(T))
    q0 = robot.home if q_start is None else np.asarray(q_start, dtype=float).reshape(robot.dof)
    func = labels == "functional"
    if not func.any():
        return _report(robot, labels, np.zeros((len(T), robot.dof)), np.full(len(T), np.inf),
                       np.full(len(T), np.inf), np.zeros(len(T), bool), None)
    if getattr(robot, "analytic", None) is not None:
        q, pe, re, ok, _ = _track_branches(robot, T[None], np.array([len(T)]), func[None], q0[None])
        return _report(robot, labels, q[0], pe[0], re[0], ok[0], q0)
    starts = _start_configurations(robot, T[int(np.argmax(func))], q0, alternatives)
    K = len(starts)
    q, pe, re, ok = _track(robot, np.repeat(T[None], K, axis=0), np.full(K, len(T)), starts,
                           np.repeat(func[None], K, axis=0))
    reports = [_report(robot, labels, q[k], pe[k], re[k], ok[k], q0) for k in range(K)]
    return min(reports, key=lambda r: (r.aborted, -int(r.executed.sum()), r.total_joint_motion))


#: a joint moving more than this between neighbouring poses of one closed-form branch means the
#: branch left the reachable set and came back elsewhere: the branch stops there
MAX_BRANCH_STEP_RAD = 1.0
#: candidates tracked in full per pass of :func:`_choose_by_branches` (closed-form robots)
_ANALYTIC_FULL_CHECKS = 8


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
                    max_step_rad: float = MAX_BRANCH_STEP_RAD, fk_out: list | None = None
                    ) -> tuple[Array, Array, Array, Array, Array]:
    """Closed-form tracking of K padded paths ``T`` (K, P, 4, 4) (``lengths`` (K,) real poses): every
    branch of every pose in one call, each branch followed as one continuous path from ``q0`` (K, n)
    (:func:`ik.branch_paths`), and per path the branch that executes its whole functional part,
    then most poses, then least joint motion. The chosen joints are FK-checked.
    Returns q (K, P, n), position and rotation residuals (K, P), ok (K, P) and the motion (K,);
    ``fk_out``, when given, receives the FK check's poses (K, P, 4, 4)."""
    K, P = T.shape[:2]
    n = robot.dof
    real = np.arange(P)[None, :] < lengths[:, None]
    qb, valid = robot.analytic.branches(T.reshape(-1, 4, 4))
    B = qb.shape[1]
    qp, okp = ik_lib.branch_paths(qb.reshape(K, P, B, n), valid.reshape(K, P, B) & real[:, :, None],
                                  q0, robot.lower, robot.upper, max_step_rad)
    func = (functional & real)[:, None, :]
    full = np.all(okp | ~func, axis=2)
    motion = _path_motion(qp, okp, q0[:, None, :])
    pick = np.lexsort((motion, -okp.sum(axis=2), ~full), axis=-1)[:, 0]
    rows = np.arange(K)
    q, ok = qp[rows, pick], okp[rows, pick]
    T_fk = kin.fk(robot.chain, q.reshape(-1, n))
    if fk_out is not None:
        fk_out.append(T_fk.reshape(K, P, 4, 4))
    e_rot, e_pos = kin.pose_errors(T_fk, T.reshape(-1, 4, 4))
    pe, re = np.linalg.norm(e_pos, axis=1).reshape(K, P), np.linalg.norm(e_rot, axis=1).reshape(K, P)
    checked = ok & (pe <= kin.IK_POSITION_TOL_M) & (re <= kin.IK_ROTATION_TOL_RAD)
    motion = motion[rows, pick]
    moved = np.flatnonzero(np.any(checked != ok, axis=1))  # a pose FK refused: the motion without it
    if moved.size:
        motion[moved] = _path_motion(q[moved], checked[moved], q0[moved])
    return q, pe, re, checked, motion


def _sampled_estimates(robot: Robot, T: Array, q0: Array) -> tuple[Array, Array]:
    """The sampled pass of :func:`_choose_by_branches`: every branch at the ``m`` sampled functional
    poses ``T`` (K, m, 4, 4) of each candidate, followed from ``q0`` (n,) with no jump test. Returns
    per candidate whether some branch reaches all of them (K,), and the least joint motion (K,) over
    those branches (inf where none does): what :func:`_track_branches` picks there without the FK
    check, the motion summed only along the branches that reach every sample (the others' motion
    is never asked for)."""
    K, m = T.shape[:2]
    n = robot.dof
    qb, valid = robot.analytic.branches(T.reshape(-1, 4, 4))
    B = qb.shape[1]
    q0s = np.broadcast_to(q0, (K, n))
    qp, okp = ik_lib.branch_paths(qb.reshape(K, m, B, n), valid.reshape(K, m, B), q0s, robot.lower, robot.upper, np.inf)
    full = ik_lib._all_last(okp)  # (K, B)
    q = np.moveaxis(qp, 1, 2)  # (K, m, B, n): branch_paths' own layout, contiguous
    # from q0 through every sample, summed as _path_motion sums (joints, then poses, each in order:
    # numpy adds fewer than 8 numbers one after another), by slices instead of short rows, one
    # sample's step at a time (no (K, m, B, n) temporaries)
    motion = None
    prev = np.broadcast_to(q0, (K, B, n))
    for i in range(m):
        d = np.abs(q[:, i] - prev)
        per = d[..., 0].copy()
        for j in range(1, n):
            per += d[..., j]
        if motion is None:
            motion = per
        else:
            motion += per
        prev = q[:, i]
    return full.any(axis=1), np.where(full, motion, np.inf).min(axis=1)


def _pad(batch: _Batch, ks: Array) -> tuple[Array, Array, Array]:
    """Candidates ``ks`` of a flat batch as flange targets (k, P, 4, 4) padded with each one's last
    pose, functional masks (k, P) and lengths (k,)."""
    lengths = batch.size[ks]
    P = int(lengths.max())
    j = np.minimum(np.arange(P)[None, :], lengths[:, None] - 1)
    rows = batch.start[ks][:, None] + j
    func = (batch.code[rows] == _FUNCTIONAL) & (np.arange(P)[None, :] < lengths[:, None])
    return batch.targets(rows), func, lengths


def _functional_samples(batch: _Batch, samples: int) -> tuple[Array | None, Array, Array]:
    """``max(samples, 2)`` functional poses of every candidate, evenly spread (repeats where it has
    fewer): their flange targets (K, m, 4, 4) (None when no candidate has a functional pose), their
    flat pose indices (K, m) and whether each candidate has a functional pose (K,)."""
    K = len(batch.size)
    f_all = np.flatnonzero(batch.code == _FUNCTIONAL)
    owner = np.repeat(np.arange(K), batch.size)[f_all]
    count = np.bincount(owner, minlength=K)
    first = np.cumsum(count) - count
    has = count > 0
    m = max(samples, 2)
    j = np.round(np.arange(m)[None, :] * (np.maximum(count, 1) - 1)[:, None] / (m - 1)).astype(int)
    where = f_all[np.minimum(first[:, None] + j, max(f_all.size - 1, 0))] if f_all.size else np.zeros((K, m), int)
    return (batch.targets(where) if f_all.size else None), where, has


def _chosen(robot: Robot, batch: _Batch, k: int, q: Array, pe: Array, re: Array, ok: Array, q0: Array,
            checked: int, T_fk: Array | None = None) -> CandidateChoice:
    """The choice of candidate ``k`` from its padded joints ``q`` (P, n), residuals and usable poses
    (P,) (and the FK of ``q`` (P, 4, 4) where the tracking made it: see :func:`_report`)."""
    n = batch.size[k]
    a = batch.start[k]
    rep = _report(robot, np.asarray(COMPONENTS)[batch.code[a:a + n]], q[:n], pe[:n], re[:n], ok[:n], q0,
                  None if T_fk is None else T_fk[:n])
    return CandidateChoice(k, rep.joints, rep.flange_poses, rep, rep.total_joint_motion, len(batch.size), checked)


def _choose_by_branches(robot: Robot, batch: _Batch, q0: Array, samples: int,
                        full_checks: int) -> CandidateChoice:
    """:func:`choose_candidate` for a robot with closed-form IK. All candidates at once: every branch
    at ``samples`` functional poses of each (one vectorised call), which rejects candidates no branch
    reaches at all of them and estimates each one's joint motion; then the ``full_checks`` best
    estimates are tracked in full on their best branch in one pass (the next ones if none passes)."""
    from .errors import TaskFailed

    K = len(batch.size)
    T_s, _, has = _functional_samples(batch, samples)
    m = max(samples, 2)
    if T_s is None:
        raise TaskFailed(f"no candidate's functional part is reachable ({K} candidates, none has one)",
                         robot=robot.name)
    reached, estimate = _sampled_estimates(robot, T_s, q0)
    alive = np.flatnonzero(has & reached)
    if alive.size == 0:
        raise TaskFailed(f"no candidate's functional part is reachable ({K} candidates, all rejected by "
                         f"closed-form IK at {m} functional poses each)", robot=robot.name)
    order = alive[np.argsort(estimate[alive], kind="stable")]
    step = max(1, full_checks)
    checked = 0
    for lo in range(0, order.size, step):
        ks = order[lo:lo + step]
        T, func, lengths = _pad(batch, ks)
        fk: list = []
        q, pe, re, ok, motion = _track_branches(robot, T, lengths, func, np.repeat(q0[None], len(ks), axis=0),
                                                fk_out=fk)
        checked += len(ks)
        full = np.all(ok | ~func, axis=1)
        if full.any():
            i = int(np.flatnonzero(full)[np.argmin(motion[full])])
            return _chosen(robot, batch, int(ks[i]), q[i], pe[i], re[i], ok[i], q0, checked, fk[0][i])
    raise TaskFailed(f"no candidate's functional part is fully reachable ({K} candidates, "
                     f"{checked} fully checked)", robot=robot.name)


#: candidates tracked in full per pass of :func:`_choose_numerical` (numerical IK)
_NUMERICAL_FULL_CHECKS = 4
#: a joint moving more than this between neighbouring poses of a path solved in parallel means the
#: solver left the seeded posture there (a redundant arm's self-motion): that pose is solved again
_NUMERICAL_JUMP_RAD = 0.5
#: rounds of re-solving a parallel path's refused or jumping poses from their neighbours' joints
_REPAIR_ROUNDS = 4


def _sampled_numerical(robot: Robot, T: Array, ends: Array, q0: Array) -> tuple[Array, Array, Array, Array]:
    """The sampled pass of :func:`_choose_numerical`, one batch per sample over all candidates: global
    IK (preferring ``q0`` (n,)) at the first of the ``m`` sampled functional poses ``T`` (K, m, 4, 4),
    each later one seeded from the one before; then each candidate's first and last poses ``ends``
    (K, 2, 4, 4) seeded from its first and last functional joints (the path's preparation and
    finishing, which the full pass solves the same way). A functional sample the seeded solve does
    not reach rejects the candidate: its functional part cannot be followed continuously from the
    sample before (tracking in full refuses it there too); an end that is not reached is left out
    (it would be skipped, not executed). Returns whether every functional sample was reached (K,),
    the joints (K, m, n) and at the ends (K, 2, n) (a refused end takes its functional neighbour's),
    and the joint motion from ``q0`` through the first pose, the samples and the last pose (K,)
    (inf where rejected)."""
    K, m = T.shape[:2]
    n = robot.dof
    q = np.zeros((K, m, n))
    alive = np.ones(K, bool)
    last = np.repeat(q0[None], K, axis=0)
    motion = np.zeros(K)
    for s in range(m):
        rows = np.flatnonzero(alive)
        if rows.size == 0:
            break
        sol = robot.ik_track(T[rows, s], last[rows]) if s else robot.ik_many(T[rows, s], last[rows])
        if s:
            motion[rows] += np.abs(sol.q - last[rows]).sum(axis=1)
        q[rows, s] = last[rows] = sol.q
        alive[rows[~sol.success]] = False
    rows = np.flatnonzero(alive)
    q_end = np.stack([q[:, 0], q[:, -1]], axis=1)
    if rows.size:
        sol = robot.ik_track(ends[rows].reshape(-1, 4, 4), q_end[rows].reshape(-1, n))
        got = sol.success.reshape(-1, 2)
        qe = np.where(got[..., None], sol.q.reshape(-1, 2, n), q_end[rows])
        q_end[rows] = qe
        # q0 -> first pose (if reached) -> first functional ... last functional -> last pose (if reached)
        motion[rows] += (np.abs(qe[:, 0] - q0).sum(axis=1) + np.abs(q[rows, 0] - qe[:, 0]).sum(axis=1)
                         + np.abs(qe[:, 1] - q[rows, -1]).sum(axis=1))
    return alive, q, q_end, np.where(alive, motion, np.inf)


def _parallel_seeds(lengths: Array, where: Array, q_s: Array, P: int) -> Array:
    """Seeds (k, P, n) for every pose of k paths from their joints ``q_s`` (k, m, n) at pose indices
    ``where`` (k, m), increasing: joint-space interpolation between samples, the first sample's
    joints before it, the last's after it."""
    k, m, n = q_s.shape
    j = np.minimum(np.arange(P)[None, :], lengths[:, None] - 1).astype(float)  # (k, P)
    out = np.empty((k, P, n))
    for i in range(k):
        x = where[i].astype(float)
        for d in range(n):
            out[i, :, d] = np.interp(j[i], x, q_s[i, :, d])
    return out


def _track_parallel(robot: Robot, T: Array, lengths: Array, seeds: Array, anchor: Array) -> tuple[Array, ...]:
    """Every pose of k padded paths ``T`` (k, P, 4, 4) solved at once by seeded IK from ``seeds``
    (k, P, n); then, for up to :data:`_REPAIR_ROUNDS` rounds, each refused pose, and each whose joints
    jump more than :data:`_NUMERICAL_JUMP_RAD` from its neighbour towards ``anchor`` (k,) (a pose index
    whose joints are trusted: the first functional pose), is solved again from that neighbour's
    joints, all at once. A path still with a refused pose or a jump is then swept pose by pose
    outwards from its anchor (:func:`_sweep`). Returns q (k, P, n), residuals (k, P) and ok (k, P):
    within tolerance (FK-checked) and no jump from the last executed pose."""
    k, P = T.shape[:2]
    n = robot.dof
    real = np.arange(P)[None, :] < lengths[:, None]
    sol = robot.ik_track(T.reshape(-1, 4, 4), seeds.reshape(-1, n))
    q = sol.q.reshape(k, P, n)
    pe, re = sol.position_error_m.reshape(k, P), sol.rotation_error_rad.reshape(k, P)
    good = sol.success.reshape(k, P) & real
    idx = np.arange(P)[None, :]
    nb = np.clip(np.where(idx < anchor[:, None], idx + 1, idx - 1), 0, P - 1)  # the neighbour towards the anchor
    rows = np.arange(k)[:, None]
    off = idx != anchor[:, None]
    for _ in range(_REPAIR_ROUNDS):
        qn = q[rows, nb]
        jump = np.abs(q - qn).max(axis=2) > _NUMERICAL_JUMP_RAD
        redo = real & off & good[rows, nb] & (~good | jump)
        if not redo.any():
            break
        r, c = np.nonzero(redo)
        again = robot.ik_track(T[r, c], qn[r, c])
        q[r, c], pe[r, c], re[r, c] = again.q, again.position_error_m, again.rotation_error_rad
        good[r, c] = again.success
    jump = np.abs(q - q[rows, nb]).max(axis=2) > _NUMERICAL_JUMP_RAD
    bad = np.flatnonzero(np.any(real & (~good | (jump & off)), axis=1))
    if bad.size and _SWEEP:
        _sweep(robot, T, q, pe, re, good, anchor, lengths, bad)
    elif bad.size:
        good &= ~(jump & off)
    return q, pe, re, good


#: whether :func:`_track_parallel` sweeps the paths its parallel rounds left refused poses or jumps in
_SWEEP = True


def _sweep(robot: Robot, T: Array, q: Array, pe: Array, re: Array, good: Array, anchor: Array,
           lengths: Array, rows: Array) -> None:
    """Paths ``rows`` pose by pose outwards from their anchors, both ways, all rows at once (in place):
    a pose keeps its joints when they are within tolerance and within :data:`_NUMERICAL_JUMP_RAD`
    of the last executed pose's, else it is solved again from those; still refused or jumping, it is
    not executed (and the last executed pose stays the seed)."""
    for step in (1, -1):
        last = q[rows, anchor[rows]].copy()
        for j in range(1, int(lengths[rows].max())):
            pos = anchor[rows] + step * j
            live = (pos >= 0) & (pos < lengths[rows])
            if not live.any():
                break
            r, c = rows[live], pos[live]
            cur = q[r, c]
            fine = good[r, c] & (np.abs(cur - last[live]).max(axis=1) <= _NUMERICAL_JUMP_RAD)
            redo = np.flatnonzero(~fine)
            if redo.size:
                again = robot.ik_track(T[r[redo], c[redo]], last[live][redo])
                ok = again.success & (np.abs(again.q - last[live][redo]).max(axis=1) <= _NUMERICAL_JUMP_RAD)
                rr, cc = r[redo], c[redo]
                q[rr, cc], pe[rr, cc], re[rr, cc] = again.q, again.position_error_m, again.rotation_error_rad
                good[rr, cc] = ok
                fine[redo] = ok
            li = np.flatnonzero(live)
            last[li[fine]] = q[r[fine], c[fine]]


def _choose_numerical(robot: Robot, batch: _Batch, q0: Array, samples: int, full_checks: int) -> CandidateChoice:
    """:func:`choose_candidate` for a robot with numerical IK, in batches: the reach-sphere bound and
    numerical IK at ``samples`` functional poses of every candidate, one batch per sample
    (:func:`_sampled_numerical`: it rejects and estimates the joint motion); then the
    ``full_checks`` best estimates solved in full with every pose at once, seeded by interpolating
    the samples' joints (:func:`_track_parallel`), the next ones if none passes. The chosen
    candidate's joints are FK-checked (1 mm, 0.5 degree) pose by pose and continuous."""
    from .errors import TaskFailed

    K = len(batch.size)
    T_s, where, has = _functional_samples(batch, samples)
    if T_s is None:
        raise TaskFailed(f"no candidate's functional part is reachable ({K} candidates, none has one)",
                         robot=robot.name)
    reach = robot.reach()
    if reach is not None:  # the functional poses, all of them, within the reach sphere
        f_all = np.flatnonzero(batch.code == _FUNCTIONAL)
        far = _outside(batch, f_all, reach[0], reach[1])
        owner = np.repeat(np.arange(K), batch.size)[f_all]
        has = has & (np.bincount(owner[far], minlength=K) == 0)
    alive = np.flatnonzero(has)
    m = T_s.shape[1]
    reached, q_s, estimate = np.zeros(0, bool), np.zeros((0, m + 2, robot.dof)), np.zeros(0)
    if alive.size:
        a, z = batch.start[alive], batch.start[alive] + batch.size[alive] - 1
        ends = batch.targets(np.stack([a, z], axis=1))
        reached, q_f, q_e, estimate = _sampled_numerical(robot, T_s[alive], ends, q0)
        q_s = np.concatenate([q_e[:, :1], q_f, q_e[:, 1:]], axis=1)  # the path's first pose, samples, last
    order = alive[reached][np.argsort(estimate[reached], kind="stable")]
    pos = {int(c): i for i, c in enumerate(alive)}
    if order.size == 0:
        raise TaskFailed(f"no candidate's functional part is reachable ({K} candidates, all rejected by "
                         f"the reach bound or numerical IK at {T_s.shape[1]} functional poses each)", robot=robot.name)
    step = max(1, full_checks)
    checked = 0
    for lo in range(0, order.size, step):
        ks = order[lo:lo + step]
        T, func, lengths = _pad(batch, ks)
        sel = np.array([pos[int(c)] for c in ks])
        w = where[ks] - batch.start[ks][:, None]  # sample pose indices within each candidate
        w_all = np.concatenate([np.zeros((len(ks), 1), int), w, lengths[:, None] - 1], axis=1)
        seeds = _parallel_seeds(lengths, w_all, q_s[sel], T.shape[1])
        q, pe, re, ok = _track_parallel(robot, T, lengths, seeds, w[:, 0])
        checked += len(ks)
        full = np.all(ok | ~func, axis=1)
        if full.any():
            motion = _path_motion(q, ok & (np.arange(T.shape[1])[None, :] < lengths[:, None]), q0[None, :])
            i = int(np.flatnonzero(full)[np.argmin(motion[full])])
            return _chosen(robot, batch, int(ks[i]), q[i], pe[i], re[i], ok[i], q0, checked)
    raise TaskFailed(f"no candidate's functional part is fully reachable ({K} candidates, "
                     f"{checked} fully checked)", robot=robot.name)


#: a flange target whose position, computed by :func:`_outside`'s products, is within this of the
#: sphere is decided by its matrix (the two differ by a few ulps, ~1e-15 m)
_OUTSIDE_MARGIN_M = 1e-9


def _outside(batch: _Batch, rows: Array, centre: Array, radius: float) -> Array:
    """Whether the flange targets of the flat poses ``rows`` (M,) lie outside the sphere (``centre``
    (3,), ``radius`` m): the decision of ``norms(batch.targets(rows)[:, :3, 3] - centre) > radius``
    without making the M targets (Baxter's 5,040 functional poses: 1.1 ms of 4x4 products, 0.23 ms
    of positions).
    A target's position is ``R_A (R_W p_B + p_W) + p_A``; computed so it differs from the matrix
    products' by rounding only, so the poses within :data:`_OUTSIDE_MARGIN_M` of the sphere take
    the matrices' answer."""
    A, B = batch.A, batch.B
    W = batch.W.reshape(-1, 16).take(rows, axis=0)[:, :12].reshape(-1, 4)  # rows 0-2 of each pose
    x = (W @ np.append(B[:3, 3], 1.0)).reshape(-1, 3) @ A[:3, :3].T + (A[:3, 3] - centre)
    d = np.sqrt(np.einsum("ij,ij->i", x, x))
    far = d > radius
    unsure = np.flatnonzero(np.abs(d - radius) <= _OUTSIDE_MARGIN_M)
    if unsure.size:
        far[unsure] = se3.norms(batch.targets(rows[unsure])[:, :3, 3] - centre) > radius
    return far


def _prefilter(robot: Robot, Ts: list[Array], labels: list[Array], q0: Array, samples: int) -> tuple[Array, ...]:
    """Candidates (indices) whose functional part passes a reach-sphere bound and a subsampled IK,
    their joints (k, dof) at the first functional pose (the configuration to track from) and the
    joint motion (k,) along the samples (an estimate of the full motion)."""
    reach = robot.reach()
    keep = []
    for k, (T, lab) in enumerate(zip(Ts, labels)):
        f = np.flatnonzero(lab == "functional")
        if f.size == 0:
            continue
        if reach is not None and np.any(np.linalg.norm(T[f, :3, 3] - reach[0], axis=1) > reach[1]):
            continue
        keep.append(k)
    keep = np.array(keep, dtype=int)
    if keep.size == 0:
        return keep, np.zeros((0, robot.dof)), np.zeros(0)
    idx = [np.flatnonzero(labels[k] == "functional") for k in keep]
    picks = [f[np.unique(np.linspace(0, f.size - 1, min(samples, f.size)).round().astype(int))] for f in idx]
    m = max(len(p) for p in picks)
    picks = [np.concatenate([p, np.full(m - len(p), p[-1])]) for p in picks]
    alive = np.ones(keep.size, bool)
    last = np.repeat(q0[None], keep.size, axis=0)
    first = last.copy()
    motion = np.zeros(keep.size)
    for s in range(max(m, 1) if samples > 0 else 1):
        T = np.stack([Ts[k][picks[i][s]] for i, k in enumerate(keep)])
        rows = np.flatnonzero(alive)
        sol = robot.ik_track(T[rows], last[rows]) if s else robot.ik_many(T[rows], last[rows])
        bad = ~sol.success
        if s and np.any(bad):
            again = robot.ik_many(T[rows[bad]], last[rows[bad]])
            sol.q[bad] = again.q
            bad[bad] = ~again.success
        motion[rows] += np.abs(sol.q - last[rows]).sum(axis=1)
        last[rows] = sol.q
        if s == 0:
            first[rows] = sol.q
        alive[rows[bad]] = False
    return keep[alive], first[alive], motion[alive]


def choose_candidate(robot: Robot, candidates: list[tuple[list[ArrayLike], list[str]]], T_flange_tool: ArrayLike,
                     q_start: ArrayLike | None = None, samples: int = 6,
                     full_checks: int | None = None) -> CandidateChoice:
    """Choose among contact-pose candidates, each ``(T_world_tools, components)`` (4x4 world poses
    and their component labels), for a tool held at ``T_flange_tool`` (4, 4).

    Flange targets are ``T_world_tool @ inv(T_flange_tool)``. Candidates are first rejected
    cheaply: functional poses outside the robot's reach sphere, then IK at ``samples`` functional
    poses, which also estimates each one's joint motion. The best estimates are then solved in
    full in one batch (the next ones if none passes); among those whose functional part is fully
    reachable the least total joint motion (from ``q_start``, default ``robot.home``) wins.
    Closed-form robots track their 8 best on every branch (:func:`_choose_by_branches`); numerical
    ones their ``full_checks`` best (default 4) with every pose at once (:func:`_choose_numerical`).
    Raises :class:`TaskFailed` with the reason when none is left.
    """
    from .errors import TaskFailed

    if not candidates:
        raise DocumentError("no candidates given")
    batch = _flange_targets_many(robot, candidates, T_flange_tool)
    q0 = robot.home if q_start is None else np.asarray(q_start, dtype=float).reshape(robot.dof)
    if getattr(robot, "analytic", None) is not None:
        return _choose_by_branches(robot, batch, q0, samples, _ANALYTIC_FULL_CHECKS)
    try:
        full = _NUMERICAL_FULL_CHECKS if full_checks is None else full_checks
        return _choose_numerical(robot, batch, q0, samples, full)
    except TaskFailed:
        # the batched pass rejects a candidate whose samples its seeded solves cannot connect; tracking
        # pose by pose from the preparation may still follow it (a redundant arm's other posture), so
        # "nothing reachable" is only said after the pose-by-pose path has looked too
        return _choose_tracked_batch(robot, batch, q0, samples, 32 if full_checks is None else full)


def _choose_tracked(robot: Robot, candidates: list, T_flange_tool: ArrayLike, q_start: ArrayLike | None = None,
                    samples: int = 6, full_checks: int = 32) -> CandidateChoice:
    """The numerical arms' choice before :func:`_choose_numerical` (session 9 keeps it as the anchor
    of ``benchmarks/bench_robots.py`` and of its tests): the reach bound and seeded IK at ``samples``
    functional poses (:func:`_prefilter`), then the ``full_checks`` best estimates tracked pose by pose
    (:func:`_track`, each pose seeded from the one before)."""
    batch = _flange_targets_many(robot, candidates, T_flange_tool)
    q0 = robot.home if q_start is None else np.asarray(q_start, dtype=float).reshape(robot.dof)
    return _choose_tracked_batch(robot, batch, q0, samples, full_checks)


def _choose_tracked_batch(robot: Robot, batch: _Batch, q0: Array, samples: int, full_checks: int) -> CandidateChoice:
    """:func:`_choose_tracked` on flange targets already converted (``choose_candidate``'s fallback
    passes its own)."""
    from .errors import TaskFailed

    Ts, labels = batch.Ts, batch.labels
    keep, q_first, estimate = _prefilter(robot, Ts, labels, q0, samples)
    if keep.size == 0:
        raise TaskFailed(f"no candidate's functional part is reachable ({len(batch.size)} candidates, "
                         "all rejected by the reach bound or sampled IK)", robot=robot.name)
    order = np.argsort(estimate, kind="stable")
    checked = 0
    for lo in range(0, order.size, max(1, full_checks)):
        sel = order[lo:lo + max(1, full_checks)]
        ks = keep[sel]
        P = max(len(Ts[k]) for k in ks)
        T = np.stack([np.concatenate([Ts[k], np.repeat(Ts[k][-1:], P - len(Ts[k]), axis=0)]) for k in ks])
        lab = np.stack([np.concatenate([labels[k], np.repeat(labels[k][-1:], P - len(labels[k]))]) for k in ks])
        lengths = np.array([len(Ts[k]) for k in ks])
        q, pe, re, ok = _track(robot, T, lengths, q_first[sel], lab == "functional")
        checked += len(ks)
        best: tuple[float, int, ExecutionReport] | None = None
        for i, k in enumerate(ks):
            n = lengths[i]
            rep = _report(robot, labels[k], q[i, :n], pe[i, :n], re[i, :n], ok[i, :n], q0)
            if not rep.aborted and (best is None or rep.total_joint_motion < best[0]):
                best = (rep.total_joint_motion, int(k), rep)
        if best is not None:
            motion, k, rep = best
            return CandidateChoice(k, rep.joints, rep.flange_poses, rep, motion, len(batch.size), checked)
    raise TaskFailed(f"no candidate's functional part is fully reachable ({len(batch.size)} candidates, "
                     f"{checked} fully checked)", robot=robot.name)



__all__ = ["COMPONENTS", "CandidateChoice", "ComponentReport", "ExecutionReport", "MAX_BRANCH_STEP_RAD",
           "choose_candidate", "execute_trajectory"]

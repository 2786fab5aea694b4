"""The robot contract: joints, limits, base frame, flange, FK and IK with honest residuals.

Frames: ``T_world_base`` places the robot's base in the world; ``fk(q)`` gives ``T_base_flange``;
a tool held at grasp ``T_flange_tool`` is at ``T_world_base @ fk(q) @ T_flange_tool``. Joints are
radians (or metres for prismatic joints), numpy arrays of shape ``(dof,)``.

Robot plugins implement ``tooluse_robots()`` returning :class:`RobotFactory`-like objects
(``name``, ``dof``, ``source``, ``create(**params) -> Robot``). :class:`UrdfRobot` is the
general implementation every built-in robot uses. :func:`execute_trajectory` turns a tool
trajectory into joints with a per-component report (abort when the functional component cannot
be executed in full, otherwise execute what is reachable); :func:`choose_candidate` picks, among
contact-pose candidates, the reachable one with least joint motion.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np
from numpy.typing import ArrayLike

from . import ik as ik_lib
from . import ik_numeric
from . import kinematics as kin
from . import se3
from .errors import DocumentError

Array = kin.Array


@dataclass(frozen=True)
class IKResult:
    """Inverse kinematics: joints ``q`` (dof,), the residual of ``fk(q)`` against the target
    (position in m, rotation in rad), and ``success`` (within 1 mm and 0.5 degree)."""

    q: Array
    position_error_m: float
    rotation_error_rad: float

    @property
    def success(self) -> bool:
        """Within :data:`kinematics.IK_POSITION_TOL_M` and :data:`kinematics.IK_ROTATION_TOL_RAD`."""
        return bool(self.position_error_m <= kin.IK_POSITION_TOL_M and self.rotation_error_rad <= kin.IK_ROTATION_TOL_RAD)


@dataclass(frozen=True)
class Workspace:
    """An axis-aligned box (world frame, metres) of flange positions the robot reaches well with its
    flange z axis pointing straight down (top-down tool poses)."""

    lower: tuple[float, float, float]
    upper: tuple[float, float, float]

    def contains(self, p: ArrayLike) -> bool:
        """True when point ``p`` (3,) is inside the box."""
        p = np.asarray(p, dtype=float)
        return bool(np.all(p >= np.asarray(self.lower)) and np.all(p <= np.asarray(self.upper)))


class Robot(ABC):
    """A serial arm with a fixed base. Subclasses set the attributes and implement :meth:`fk`, :meth:`ik`."""

    name: str
    joint_names: tuple[str, ...]
    lower: Array
    upper: Array
    velocity_limits: Array
    T_world_base: Array
    flange_link: str
    home: Array
    workspace: Workspace | None = None
    urdf_path: Path | None = None
    base_link: str | None = None
    source: str = ""

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.joint_names)

    @abstractmethod
    def fk(self, q: ArrayLike) -> Array:
        """``T_base_flange`` (4, 4) for joints ``q`` (dof,)."""

    @abstractmethod
    def ik(self, T_base_flange: ArrayLike, q_seed: ArrayLike | None = None) -> IKResult:
        """Joints reaching ``T_base_flange`` (4, 4), starting near ``q_seed`` (dof,) when given.
        Always returns the best joints found (within limits) and their FK-checked residual."""

    def fk_world(self, q: ArrayLike) -> Array:
        """``T_world_flange`` (4, 4) for joints ``q``."""
        return self.T_world_base @ self.fk(q)

    def ik_world(self, T_world_flange: ArrayLike, q_seed: ArrayLike | None = None) -> IKResult:
        """:meth:`ik` for a flange pose in the world frame."""
        return self.ik(se3.inv(self.T_world_base) @ np.asarray(T_world_flange, dtype=float), q_seed)

    def within_limits(self, q: ArrayLike, tol: float = 1e-9) -> bool:
        """True when ``q`` is finite and inside the joint limits."""
        q = np.asarray(q, dtype=float)
        return bool(np.all(np.isfinite(q)) and np.all(q >= self.lower - tol) and np.all(q <= self.upper + tol))

    # Batched versions; UrdfRobot overrides them with vectorised solvers.
    def ik_track(self, T_base_flange: ArrayLike, q_seed: ArrayLike) -> kin.IKSolution:
        """Seeded IK for a batch (N, 4, 4) from seeds (N, dof), no restarts: used to follow a path."""
        return self._loop(T_base_flange, q_seed)

    def ik_many(self, T_base_flange: ArrayLike, q_pref: ArrayLike) -> kin.IKSolution:
        """Global IK for a batch (N, 4, 4), preferring solutions near ``q_pref`` (N, dof)."""
        return self._loop(T_base_flange, q_pref)

    def _loop(self, T: ArrayLike, q0: ArrayLike) -> kin.IKSolution:
        T = np.asarray(T, dtype=float).reshape(-1, 4, 4)
        q0 = np.asarray(q0, dtype=float).reshape(-1, self.dof)
        res = [self.ik(t, s) for t, s in zip(T, q0)]
        return kin.IKSolution(np.array([r.q for r in res]), np.array([r.position_error_m for r in res]),
                              np.array([r.rotation_error_rad for r in res]))

    def reach(self) -> tuple[Array, float] | None:
        """A sphere (centre (3,) in the base frame, radius m) the flange can never leave, or None."""
        return None


class UrdfRobot(Robot):
    """Any serial arm described by a URDF: the chain from ``base_link`` (default: the root) to
    ``flange_link``, as product of exponentials, with damped least-squares IK and restarts.

    ``T_world_base`` (4, 4) places the base link in the world (default: identity); ``home``
    (dof,) is the preferred configuration (default: mid-range, zero for symmetric limits).
    """

    def __init__(self, urdf_path: str | Path, flange_link: str, *, name: str | None = None,
                 base_link: str | None = None, T_world_base: ArrayLike | None = None,
                 home: ArrayLike | None = None, workspace: Workspace | None = None, source: str = "",
                 restarts: int = 12, seed: int = 0, analytic: ik_lib.AnalyticIK | None = None) -> None:
        self.urdf_path = Path(urdf_path)
        if not self.urdf_path.is_file():
            raise DocumentError("URDF file not found", file=str(self.urdf_path))
        joints = kin.parse_urdf(self.urdf_path)
        self.base_link = base_link or kin.root_link(joints)
        self.chain = kin.Chain.from_joints(kin.chain_joints(joints, self.base_link, flange_link))
        self.name = name or self.urdf_path.stem
        self.flange_link = flange_link
        self.joint_names = self.chain.joint_names
        self.lower, self.upper = self.chain.lower.copy(), self.chain.upper.copy()
        self.velocity_limits = self.chain.velocity.copy()
        self.T_world_base = se3.check_transform(np.eye(4) if T_world_base is None else T_world_base, "T_world_base")
        mid = np.where(np.isfinite(self.lower + self.upper), 0.5 * (self.lower + self.upper), 0.0)
        self.home = np.clip(np.asarray(home, dtype=float) if home is not None else mid, self.lower, self.upper)
        if self.home.shape != (self.dof,):
            raise ValueError(f"home: expected shape ({self.dof},), got {self.home.shape}")
        self.workspace = workspace
        self.source = source or f"URDF {self.urdf_path.name}"
        self.restarts = restarts
        self._rng = np.random.default_rng(seed)
        pts = np.vstack([self.chain.joint_points, self.chain.M[:3, 3]])
        self._reach = (pts[0].copy(), float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) + 1e-3)
        self.analytic = analytic
        self._arm: ik_numeric.PinocchioArm | None | bool = None  # built on first use
        self._table: ik_numeric.SeedTable | None = None

    def reseed(self, seed: int) -> None:
        """Restart the generator of IK's random restarts (and of execution's alternatives) at ``seed``,
        so an answer does not depend on the solves before it (the evaluation does this per trial)."""
        self._rng = np.random.default_rng(seed)

    def fk(self, q: ArrayLike) -> Array:
        """``T_base_flange`` (4, 4) for ``q`` (dof,) (pinocchio where it holds the chain), or
        (N, 4, 4) for a batch (N, dof) (the vectorised product of exponentials)."""
        q = np.asarray(q, dtype=float)
        if q.shape == (self.dof,):
            arm = self._pinocchio()
            if arm is not None:
                return arm.fk(q)
        return kin.fk(self.chain, q)

    def jacobian(self, q: ArrayLike) -> Array:
        """Space Jacobian (6, dof), rows ``(omega, v)``, in the base frame."""
        return kin.fk_jacobian(self.chain, q)[1]

    def ik(self, T_base_flange: ArrayLike, q_seed: ArrayLike | None = None) -> IKResult:
        T = se3.check_transform(T_base_flange, "T_base_flange")
        seed = self.home if q_seed is None else np.asarray(q_seed, dtype=float).reshape(self.dof)
        arm = self._pinocchio() if self.analytic is None else None
        if arm is None:
            sol = self.ik_many(T[None], seed[None])
        else:
            sol = ik_numeric.solve_one(arm, self.chain, T, seed, self._seeds(), self._rng, self.restarts)
        return IKResult(sol.q[0].copy(), float(sol.position_error_m[0]), float(sol.rotation_error_rad[0]))

    def ik_track(self, T_base_flange: ArrayLike, q_seed: ArrayLike) -> kin.IKSolution:
        """Seeded IK for a batch: the closed-form branch nearest each seed where the arm has one,
        else damped least squares from the seeds (25 iterations, no restarts)."""
        if self.analytic is not None:
            return self._ik_analytic(T_base_flange, q_seed)
        return ik_numeric.solve_ik(self.chain, T_base_flange, q_seed, max_iters=25)

    def ik_many(self, T_base_flange: ArrayLike, q_pref: ArrayLike) -> kin.IKSolution:
        """Global IK for a batch: the closed-form branch nearest ``q_pref`` where the arm has one; else
        damped least squares from ``q_pref``, then from the nearest seed-table configurations, then
        from random restarts. Residuals are FK-checked."""
        if self.analytic is not None:
            return self._ik_analytic(T_base_flange, q_pref)
        return ik_numeric.solve_many(self.chain, T_base_flange, q_pref, self._seeds(), self._rng, self.restarts)

    def _ik_analytic(self, T_base_flange: ArrayLike, q_ref: ArrayLike) -> kin.IKSolution:
        T = np.asarray(T_base_flange, dtype=float).reshape(-1, 4, 4)
        ref = np.asarray(q_ref, dtype=float).reshape(-1, self.dof)
        one = getattr(self.analytic, "branches_one", None)
        qb, valid = one(T[0], ref[0]) if one is not None and len(T) == 1 else self.analytic.branches(T, ref)
        q, found, _ = ik_lib.select_branch(qb, valid, ref, self.lower, self.upper)
        arm = self._pinocchio() if len(T) == 1 else None
        if arm is not None:  # one target: the residual by pinocchio, a few microseconds
            dp, dr = arm.residual(q[0], T[0])
            sol = kin.IKSolution(q, np.array([dp]), np.array([dr]))
        else:
            e_rot, e_pos = kin.pose_errors(kin.fk(self.chain, q), T)
            sol = kin.IKSolution(q, np.linalg.norm(e_pos, axis=1), np.linalg.norm(e_rot, axis=1))
        bad = np.flatnonzero(~sol.success)
        if bad.size:  # out of reach (or off the arm's plane): the least-squares best, honestly reported
            ls = kin.solve_ik(self.chain, T[bad], q[bad], max_iters=40)
            better = ls.position_error_m**2 + (kin.ROTATION_WEIGHT_M * ls.rotation_error_rad) ** 2 < (
                sol.position_error_m[bad] ** 2 + (kin.ROTATION_WEIGHT_M * sol.rotation_error_rad[bad]) ** 2)
            rows = bad[better]
            sol.q[rows], sol.position_error_m[rows] = ls.q[better], ls.position_error_m[better]
            sol.rotation_error_rad[rows] = ls.rotation_error_rad[better]
        return sol

    def _pinocchio(self) -> ik_numeric.PinocchioArm | None:
        """The chain as a pinocchio model, or None where pinocchio cannot hold it (continuous joints)."""
        if self._arm is None:
            try:
                self._arm = ik_numeric.PinocchioArm(self.urdf_path, self.base_link, self.flange_link, self.joint_names)
            except (ImportError, ValueError, RuntimeError):
                self._arm = False
        return self._arm or None

    def _seeds(self) -> ik_numeric.SeedTable:
        if self._table is None:
            self._table = ik_numeric.seed_table(self.chain)
        return self._table

    def reach(self) -> tuple[Array, float]:
        """Centre (first joint's axis point, base frame) and the sum of link offsets: an upper bound."""
        return self._reach


@dataclass
class RobotFactory:
    """What ``tooluse_robots()`` returns: a name, DoF, where the numbers came from, and a constructor."""

    name: str
    dof: int
    source: str
    build: Callable[..., Robot] = field(repr=False)
    params: str = ""

    def create(self, **params: Any) -> Robot:
        """A new robot; keyword parameters are robot specific (e.g. ``arm="left"`` for baxter)."""
        return self.build(**params)


def top_down(p: ArrayLike, yaw: float = 0.0) -> Array:
    """``T_world_flange`` (4, 4) at position ``p`` with the flange z axis pointing down, turned by ``yaw``."""
    R = se3.so3_exp([0.0, 0.0, yaw]) @ np.diag([1.0, -1.0, -1.0])
    return se3.transform_from(R, p)


# execution and candidate choice live in .execution (re-exported here: the public robot API)
from .execution import (  # noqa: E402
    COMPONENTS,
    CandidateChoice,
    ComponentReport,
    ExecutionReport,
    choose_candidate,
    execute_trajectory,
)

__all__ = [
    "COMPONENTS", "CandidateChoice", "ComponentReport", "ExecutionReport", "IKResult", "Robot", "RobotFactory",
    "UrdfRobot", "Workspace", "choose_candidate", "execute_trajectory", "top_down",
]

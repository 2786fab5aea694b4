"""A robot in the world: loaded from its URDF, moved in joint space, holding a tool."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
import pybullet as p
from numpy.typing import ArrayLike

from .. import se3
from ._gripper import Gripper, GripHold
from ._world import SimError, World, _pq


#: the box of a body that the broad phase never rules out
_EVERYWHERE = ((-np.inf,) * 3, (np.inf,) * 3)


@dataclass(frozen=True)
class Collision:
    """Two things closer than the check's margin: body names, link names ('' for a body's base), distance (m)."""

    body_a: str
    link_a: str
    body_b: str
    link_b: str
    distance: float


@dataclass
class SimExecution:
    """What :meth:`SimRobot.execute` did: ``ok`` and the ``reason`` it stopped, the waypoints reached,
    the steps simulated, the tool (or flange) poses at each waypoint, and collisions seen."""

    ok: bool
    reason: str | None
    waypoints_done: int
    steps: int
    tool_poses: list[np.ndarray] = field(default_factory=list)
    collisions: list[Collision] = field(default_factory=list)
    max_tracking_error_rad: float = 0.0


class SimRobot:
    """A :class:`tooluse.core.robot.Robot` loaded into a :class:`World` at its ``T_world_base``."""

    def __init__(self, world: World, robot: Any, name: str) -> None:
        if getattr(robot, "urdf_path", None) is None:
            raise SimError(f"robot {robot.name!r} has no URDF to load")
        self.world, self.robot, self.name = world, robot, name
        c = world.client
        pos, quat = _pq(robot.T_world_base)
        # the file's masses and inertias, as written: without the flag pybullet recomputes every link's
        # inertia from its collision shapes (a link without one, such as a flange, gets none), so a
        # swap of collision shapes would also change the arm's dynamics
        self.body = c.loadURDF(str(robot.urdf_path), pos, quat, useFixedBase=True,
                               flags=c.URDF_USE_INERTIA_FROM_FILE)
        world._register(name, self.body)
        by_joint, by_link = {}, {}
        for i in range(c.getNumJoints(self.body)):
            info = c.getJointInfo(self.body, i)
            by_joint[info[1].decode()] = i
            by_link[info[12].decode()] = i
        try:
            self.joint_indices = [by_joint[n] for n in robot.joint_names]
            self.flange_index = by_link[robot.flange_link]
        except KeyError as exc:
            raise SimError(f"URDF of {robot.name!r} lacks {exc.args[0]!r}") from None
        self.link_names = {i: n for n, i in by_link.items()} | {-1: ""}
        self._link_index = by_link
        self.parents = {i: c.getJointInfo(self.body, i)[16] for i in range(c.getNumJoints(self.body))}
        self.tool: str | None = None
        self.T_flange_tool = np.eye(4)
        self._constraint: int | None = None
        self.grip: GripHold | None = None
        self.set_joints(robot.home)
        self._ignored_pairs = self._touching_pairs()
        links = sorted(self.link_names)
        #: the link pairs a self-collision check asks about (one query per pair: asking pybullet for the
        #: whole body, then dropping the touching and adjacent pairs, cost ~10 ms for the iiwa)
        self._self_pairs = [(a, b) for a in links for b in links if a < b and (a, b) not in self._ignored_pairs]
        # the broad phase of collisions(): link boxes in the order of ``links``, the self pairs as rows
        # of that order, and pybullet's functions bound once (the client looks each one up per call)
        self._box_links = links
        row = {l: k for k, l in enumerate(links)}
        self._pair_rows = (np.array([row[a] for a, _ in self._self_pairs], int),
                           np.array([row[b] for _, b in self._self_pairs], int))
        self._closest, self._aabb, self._n_links = c.getClosestPoints, c.getAABB, c.getNumJoints

    # ------------------------------------------------------------------ state
    def set_joints(self, q: ArrayLike) -> None:
        """Put the joints at ``q`` (dof,) at rest, moving a held tool with them; with physics the
        position motors then hold ``q``."""
        q = self._checked(q)
        self.world.client.resetJointStatesMultiDof(self.body, self.joint_indices, [[float(x)] for x in q],
                                                   [[0.0]] * len(self.joint_indices))
        if not self.world.kinematic:
            self._drive(q)
        self._follow(force=True)

    def _drive(self, q: np.ndarray) -> None:
        self.world.client.setJointMotorControlArray(self.body, self.joint_indices, p.POSITION_CONTROL,
                                                    targetPositions=q.tolist(), forces=[200.0] * self.robot.dof)

    def joints(self) -> np.ndarray:
        """Current joints (dof,)."""
        return np.array([s[0] for s in self.world.client.getJointStates(self.body, self.joint_indices)])

    def flange_pose(self) -> np.ndarray:
        """``T_world_flange`` (4, 4) as pybullet computes it (independent of our own FK)."""
        return self._link_pose(self.flange_index)

    def link_pose(self, link: str) -> np.ndarray:
        """``T_world_link`` (4, 4) of the arm's link named ``link`` as pybullet computes it (the base
        link: ``T_world_base``, where it was loaded); ValueError naming the links when it has none."""
        if link == getattr(self.robot, "base_link", None):
            return np.asarray(self.robot.T_world_base, float)
        if link not in self._link_index:
            raise ValueError(f"the arm has no link {link!r} (links: {', '.join(sorted(self._link_index))})")
        return self._link_pose(self._link_index[link])

    def _link_pose(self, index: int) -> np.ndarray:
        st = self.world.client.getLinkState(self.body, index, computeForwardKinematics=True)
        return se3.transform_from_pq(st[4], st[5])

    def tool_pose(self) -> np.ndarray:
        """``T_world_tool`` (4, 4) of the held tool's body (raises when no tool is held)."""
        if self.tool is None:
            raise SimError(f"{self.name} holds no tool")
        return self.world.pose(self.tool)

    def _checked(self, q: ArrayLike) -> np.ndarray:
        q = np.asarray(q, dtype=float).reshape(-1)
        r = self.robot
        if q.shape != (r.dof,) or not np.all(np.isfinite(q)):
            raise SimError(f"{self.name}: expected {r.dof} finite joint values, got {q.tolist()}")
        if np.any(q < r.lower - 1e-9) or np.any(q > r.upper + 1e-9):
            j = int(np.argmax((q < r.lower - 1e-9) | (q > r.upper + 1e-9)))
            raise SimError(f"{self.name}: joint {r.joint_names[j]} = {q[j]:.4f} rad outside "
                           f"[{r.lower[j]:.4f}, {r.upper[j]:.4f}]")
        return q

    # ------------------------------------------------------------------ tool
    def attach_tool(self, tool: str, T_flange_tool: ArrayLike, gripper: Gripper | None = None) -> None:
        """Hold body ``tool`` at grasp ``T_flange_tool`` (4, 4): the tool is moved there, then
        fixed to the flange (a fixed constraint with physics; rigidly carried when kinematic).
        With physics and a ``gripper``, the tool is held by its friction instead
        (:class:`~tooluse.core.sim.GripHold`: it slips beyond the gripper's force and torque limits;
        call :meth:`update_grip` after every physics step)."""
        body = self.world.body(tool)
        self.release_tool()
        self.tool, self.T_flange_tool = tool, se3.check_transform(T_flange_tool, "T_flange_tool")
        self._follow(force=True)
        if not self.world.kinematic and gripper is not None:
            com = self.world._T_com_frame.get(body, np.eye(4))  # T_com_frame of the tool body
            self.grip = GripHold(self.world.client, self.body, self.flange_index, body, self.T_flange_tool, com, gripper)
        elif not self.world.kinematic:
            com = self.world._T_com_frame.get(body, np.eye(4))  # T_com_frame of the tool body
            T_flange_com = self.T_flange_tool @ se3.inv(com)
            pos, quat = _pq(T_flange_com)
            self._constraint = self.world.client.createConstraint(
                self.body, self.flange_index, body, -1, p.JOINT_FIXED, [0, 0, 0],
                parentFramePosition=pos, childFramePosition=[0, 0, 0], parentFrameOrientation=quat)
            self.world.client.changeConstraint(self._constraint, maxForce=5000.0)

    def release_tool(self) -> None:
        """Let go of the held tool, if any."""
        if self._constraint is not None:
            self.world.client.removeConstraint(self._constraint)
        if self.grip is not None:
            self.grip.remove()
        self.tool, self._constraint, self.grip = None, None, None

    def update_grip(self) -> bool:
        """After a physics step: let a gripper's hold slip where the tool was pulled past its limits
        (no-op for a fixed hold). True when it slipped in this step."""
        return self.grip.update() if self.grip is not None else False

    def grip_slip(self) -> dict[str, float]:
        """The held tool's slip in the hand so far (:meth:`GripHold.slip`; zeros for a fixed hold)."""
        if self.grip is None:
            return {"slip_mm": 0.0, "slip_deg": 0.0, "slip_path_mm": 0.0, "slip_path_deg": 0.0, "slip_steps": 0.0}
        return self.grip.slip()

    def _follow(self, force: bool = False) -> None:
        if self.tool is not None and (self.world.kinematic or force):
            self.world.set_pose(self.tool, self.flange_pose() @ self.T_flange_tool)

    # ------------------------------------------------------------------ collisions
    def _touching_pairs(self, margin: float = 0.0) -> set[tuple[int, int]]:
        """Link pairs in contact at the current (home) joints, or adjacent: not checked later."""
        c = self.world.client
        links = sorted(self.link_names)
        pairs = set()
        for a in links:
            for b in links:
                if a < b and (self.parents.get(b) == a or self.parents.get(a) == b
                              or c.getClosestPoints(self.body, self.body, margin, a, b)):
                    pairs.add((a, b))
        return pairs

    def collisions(self, margin: float = 0.0, allowed: set[str] | frozenset[str] = frozenset()) -> list[Collision]:
        """Self collisions (link pairs not touching at home) and collisions of the robot and its tool
        with every other body not named in ``allowed``; ``margin`` (m) counts near misses too.
        The tool is never checked against the flange link holding it.

        A broad phase first: pybullet's axis-aligned boxes of the links, the tool and each other body
        (they bound the collision shapes with their margins), grown by ``margin``; a pair whose boxes
        are apart cannot be closer than ``margin``, so only the pairs whose boxes meet are asked for
        their closest points. The answer is the one of asking every pair (a test compares them)."""
        out: list[Collision] = []
        closest, aabb = self._closest, self._aabb
        boxes = np.array([aabb(self.body, l) for l in self._box_links])  # (L, 2, 3): lo, hi
        lo, hi = boxes[:, 0] - margin, boxes[:, 1]
        ra, rb = self._pair_rows
        near = np.all((lo[ra] <= hi[rb]) & (lo[rb] <= hi[ra]), axis=1)
        for k in np.flatnonzero(near):
            a, b = self._self_pairs[k]
            for pt in closest(self.body, self.body, margin, linkIndexA=a, linkIndexB=b):
                out.append(Collision(self.name, self.link_names[a], self.name, self.link_names[b], pt[8]))
        mine = {self.name} | ({self.tool} if self.tool else set())
        others = [(n, ob) for n, ob in self.world.bodies.items() if n not in mine and n not in allowed]
        tb = self.world.bodies[self.tool] if self.tool else None
        # (N, 2, 3) boxes of the other bodies; a body with links gets an infinite box (always asked)
        B = np.array([self._body_box(ob) for _, ob in others]).reshape(-1, 2, 3)
        B_lo, B_hi = B[:, 0] - margin, B[:, 1]
        arm_near = np.any(np.all((lo[None] <= B_hi[:, None]) & (B_lo[:, None] <= hi[None]), axis=2), axis=1)
        if tb is not None:
            t_lo, t_hi = np.array(aabb(tb))
            tool_near = np.all((t_lo - margin <= B_hi) & (B_lo <= t_hi), axis=1)
        for k, (other, ob) in enumerate(others):
            if arm_near[k]:
                for pt in closest(self.body, ob, margin):
                    if pt[3] >= 0 or other not in ("table", "floor"):  # the base stands on or by them
                        out.append(Collision(self.name, self.link_names[pt[3]], other, "", pt[8]))
            if tb is not None and tool_near[k]:
                for pt in closest(tb, ob, margin):
                    out.append(Collision(self.tool, "", other, "", pt[8]))
        if tb is not None and np.any(np.all((lo <= t_hi) & (t_lo - margin <= hi), axis=1)):
            for pt in closest(tb, self.body, margin):
                if pt[4] != self.flange_index and self.parents.get(self.flange_index) != pt[4]:
                    out.append(Collision(self.tool, "", self.name, self.link_names[pt[4]], pt[8]))
        return out

    def _body_box(self, body: int):
        """The box ((lo), (hi)) bounding a body without links; an infinite one for a body with links
        (always asked)."""
        return self._aabb(body) if self._n_links(body) == 0 else _EVERYWHERE

    # ------------------------------------------------------------------ execution
    def execute(self, joint_path: list[ArrayLike], dt: float = 0.05, check_collisions: bool = True,
                allowed: set[str] | frozenset[str] = frozenset(), settle_steps: int = 0,
                on_step: Callable[[float], None] | None = None) -> SimExecution:
        """Move through joint waypoints (each (dof,)), respecting joint and velocity limits.

        Segments faster than the velocity limits allow in ``dt`` seconds are slowed down (split into
        more steps of ``dt``). Kinematic worlds set the joints; physics worlds drive position motors
        and simulate. Execution stops at the first waypoint outside the limits or in collision
        (bodies in ``allowed``, e.g. the manipulandum the tool should touch, are not collisions).
        ``on_step(dt_s)`` is called after every step with the seconds it stood for (a recorder's clock).
        """
        r, c = self.robot, self.world.client
        vel = np.where(np.isfinite(r.velocity_limits) & (r.velocity_limits > 0), r.velocity_limits, 1e9)
        res = SimExecution(True, None, 0, 0)
        q_prev = self.joints()
        per_dt = max(1, int(round(dt / self.world.time_step)))
        for k, q in enumerate(joint_path):
            try:
                q = self._checked(q)
            except SimError as exc:
                res.ok, res.reason = False, f"waypoint {k}: {exc}"
                return res
            n = max(1, int(np.ceil(np.max(np.abs(q - q_prev) / (vel * dt)))))
            for s in range(1, n + 1):
                q_s = q_prev + (q - q_prev) * s / n
                if self.world.kinematic:
                    self.set_joints(q_s)
                else:
                    self._drive(q_s)
                    for _ in range(per_dt):
                        c.stepSimulation()
                res.steps += 1
                if on_step is not None:
                    on_step(dt)
                if check_collisions:
                    hits = self.collisions(allowed=allowed)
                    if hits:
                        res.ok, res.reason, res.collisions = False, f"waypoint {k}: collision {hits[0]}", hits
                        return res
            for _ in range(settle_steps if not self.world.kinematic else 0):
                c.stepSimulation()
            res.max_tracking_error_rad = max(res.max_tracking_error_rad, float(np.max(np.abs(self.joints() - q))))
            res.tool_poses.append(self.tool_pose() if self.tool else self.flange_pose())
            res.waypoints_done = k + 1
            q_prev = q
        return res

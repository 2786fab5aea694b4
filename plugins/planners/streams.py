"""Streams: samplers and tests that instantiate one ground action in the current geometric state.

A sample draws the affordance-centric parameter (goal pose) -- from the possible affordances (TAMP)
or the feasible ones (TAAMP) -- then the robot-related ones: the tool trajectory from the learned
skill (``apply_skill``), IK along it (``execute_trajectory``), the collision test of the arm, what it
holds and the moving thing along that trajectory, and the motion to its start (RRT-Connect).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tooluse.core import se3
from tooluse.core.documents import Pose, TaskConfig
from tooluse.core.robot import execute_trajectory
from tooluse.core.tristar import apply_skill

from .affordance import Carried, possible_axes, sample_possible
from .motion import plan_motion
from .scenes import BLOCK, GAP_M
from .skills import T_GRASP_GRIPPER, learn


@dataclass
class GeoState:
    """Poses of the movable things, what the arm holds (name, ``T_flange_thing``) and its joints."""

    poses: dict[str, np.ndarray]
    held: tuple[str, np.ndarray] | None
    q: np.ndarray

    def copy(self) -> "GeoState":
        """A copy (poses copied)."""
        return GeoState({k: v.copy() for k, v in self.poses.items()}, self.held, self.q.copy())


@dataclass
class Waypoint:
    """Joints, the held thing (or None), explicit poses of things moved by a tool, bodies allowed to touch."""

    q: np.ndarray
    held: tuple[str, np.ndarray] | None
    moved: dict[str, np.ndarray] = field(default_factory=dict)
    allowed: frozenset[str] = frozenset()


@dataclass
class StepResult:
    """An instantiated action: its parameters (for printing) and waypoints, and the state after."""

    action: tuple[str, ...]
    params: dict
    waypoints: list[Waypoint]
    state: GeoState


def T_flange_gripper(grip_m: float) -> np.ndarray:
    """The gripper's frame (fingertip centre, flange orientation) in the flange frame."""
    return se3.transform_from(p=[0.0, 0.0, grip_m])


def check_waypoint(sw, w: Waypoint, static_env: dict[str, list[str]]) -> set[str]:
    """Bodies hit at a waypoint: arm and held thing (via ``SimRobot.collisions``), and things moved
    by a tool against the environment. Empty when free."""
    arm = sw.arm
    arm.release_tool()
    if w.held is not None:
        sw.world.set_pose(w.held[0], sw.world.pose(w.held[0]))
        arm.attach_tool(w.held[0], w.held[1])
    for n, T in w.moved.items():
        sw.world.set_pose(n, T)
    arm.set_joints(w.q)
    hits = {c.body_b if c.body_a in (arm.name, arm.tool) else c.body_a for c in arm.collisions(allowed=w.allowed)}
    for n, T in w.moved.items():
        hits |= sw.colliders(n, T, static_env.setdefault(n, sw.env_names({n} | set(w.allowed) | ({w.held[0]} if w.held else set()))))
    return hits


#: the coarse test before tracking a push or pull solves IK at every COARSE_STEP-th functional pose
#: (poses are at most 1 cm apart: about 4 cm)
COARSE_STEP = 4


class Failure(Exception):
    """A sample failed: ``kind`` is ``ik``, ``collision``, ``motion`` or ``region``; ``hits`` the bodies
    hit; ``cheap`` when a test before IK failed (the search charges those less)."""

    def __init__(self, kind: str, hits: set[str] | None = None, cheap: bool = False) -> None:
        super().__init__(kind)
        self.kind, self.hits, self.cheap = kind, hits or set(), cheap


def _config(T_start: np.ndarray, T_goal: np.ndarray) -> TaskConfig:
    return TaskConfig(manipulandum_start=Pose.from_matrix(T_start), manipulandum_goal=Pose.from_matrix(T_goal))


class Streams:
    """The samplers and tests of one scene world (``sw``: a :class:`~.world.SceneWorld`)."""

    def __init__(self, sw, rng: np.random.Generator, motion_timeout_s: float = 1.5) -> None:
        self.sw, self.scene, self.rng = sw, sw.scene, rng
        self.robot = getattr(sw, "robot", None)  # None in a world without a robot (affordances only)
        self.F_g = T_flange_gripper(sw.scene.layout.grip_m)
        self.motion_timeout_s = motion_timeout_s
        self._statics: dict = {}
        #: test the arm coarsely along a push or pull before tracking it (:meth:`_test_arm_coarse`).
        #: Off: on the tunnel scenes it cut TAAMP's time by 8-22 % without losing a solve (seeds 0-5),
        #: but TAMP lost scene 4's seed 2 with it (docs/status/i19.md, session 8)
        self.coarse_test = False

    def skill(self, action: str):
        """The learned skill of an action at this scene's scale."""
        contact = (self.scene.contacts or {}).get(action)
        if action in ("push", "pull") and (self.scene.tool_block != BLOCK or contact is not None):
            return learn(action, self.scene.s, block=self.scene.tool_block, contact=contact)
        return learn(action, self.scene.s)

    def axes(self, action: tuple[str, ...], st: GeoState):
        """Possible affordances of a ground action in state ``st``; and the thing they move."""
        name, thing = action[0], (action[2] if action[0] in ("push", "pull") else action[1])
        target = action[2] if name == "place" else (action[4] if name in ("push", "pull") else None)
        T0 = st.poses[thing]
        t = self.scene.things[thing]
        return thing, target, possible_axes(name, self.skill(name), self.scene, thing, T0, target, t.T_thing_grasp, self.rng)

    def grasp_point(self, thing: str):
        """``T_world_thing -> xy`` of the point whose region names where the thing is (a stack of
        poses (N, 4, 4) gives the points (N, 3))."""
        G = self.scene.things[thing].T_thing_grasp
        return lambda T: (T @ G)[..., :3, 3]

    # ------------------------------------------------------------------ one sample
    def sample(self, action: tuple[str, ...], st: GeoState, draw) -> StepResult:
        """One attempt at ``action`` with the goal parameter drawn by ``draw() -> (Axis, t)``; raises
        :class:`Failure`."""
        name = action[0]
        if name in ("wash", "cook"):
            return StepResult(action, {}, [], st.copy())
        ax, t = draw()
        thing = action[2] if name in ("push", "pull") else action[1]
        G = self.scene.things[thing].T_thing_grasp
        if name == "pick":  # the grasp stream: a block is grasped at any quarter turn, a tool either way round
            th = self.scene.things[thing]
            turns = 4 if th.kind == "block" else 2
            if th.grasp_shifts:  # and at one of the points of its handle it may be grasped at
                G = se3.transform_from(p=[th.grasp_shifts[int(self.rng.integers(len(th.grasp_shifts)))], 0.0, 0.0]) @ G
            G = G @ se3.transform_from(se3.so3_exp([0.0, 0.0, 2 * np.pi * int(self.rng.integers(turns)) / turns]))
        elif name == "place":  # the grasp the thing is held by
            G = se3.inv(st.held[1]) @ self.F_g @ se3.inv(T_GRASP_GRIPPER)
        T_goal = ax.goal(t)
        T_start = ax.pose(t) if name == "place" else st.poses[thing]
        if name in ("place", "push", "pull"):
            target = action[2] if name == "place" else action[4]
            if self.scene.region_of(self.grasp_point(thing)(T_goal)) != target:
                raise Failure("region", cheap=True)
        if name in ("pick", "place"):
            tool_poses, comps = self._trajectory(name, T_start @ G, T_goal @ G)
            T_flange_tool = self.F_g
        else:
            V = self._contact_offset(thing, T_start, T_goal)
            tool_poses, comps = self._trajectory(name, V @ T_start, V @ T_goal)
            T_flange_tool = st.held[1]
            self._test_tool_sweep(action[1], thing, tool_poses, comps)
            if self.coarse_test:
                self._test_arm_coarse(thing, st, tool_poses, comps, T_start)
        rep = execute_trajectory(self.robot, list(tool_poses), comps, T_flange_tool, q_start=st.q, alternatives=1)
        if rep.aborted:
            raise Failure("ik")
        labels = [c for c, e in zip(comps, rep.executed) if e]
        poses = [P for P, e in zip(tool_poses, rep.executed) if e]
        wps, after = self._waypoints(name, thing, st, rep.joints, labels, poses, T_start, T_goal)
        env: dict[str, list[str]] = {}
        for w in wps[::2] + [wps[-1]]:
            hits = check_waypoint(self.sw, w, env)
            if hits:
                raise Failure("collision", hits)
        self._restore(st)
        transit = plan_motion(self.sw.arm, st.q, wps[0].q, self.motion_timeout_s, int(self.rng.integers(1 << 30)))
        self._restore(st)
        if transit is None:
            raise Failure("motion")
        wps = [Waypoint(q, st.held) for q in transit] + wps
        return StepResult(action, {"goal": T_goal, "t": t, "axis": ax.S.tolist()}, wps, after)

    def _test_tool_sweep(self, tool: str, thing: str, poses, comps) -> None:
        """Test stream before IK: the held tool's own path (from contact on) against the static
        bodies. No robot is involved; a tool that cannot pass (a T-tool's cross bar a few degrees
        off a tunnel's line) fails here instead of after tracking the whole trajectory."""
        statics = self._statics.setdefault((tool, thing), self.sw.env_names({tool, thing}, movables=False))
        for P, c in list(zip(poses, comps))[::2]:
            if c != "preparation" and self.sw.probe_collides(tool, P, statics):
                raise Failure("collision", self.sw.colliders(tool, P, statics), cheap=True)

    def _test_arm_coarse(self, thing: str, st: GeoState, poses, comps, T_start) -> None:
        """Test before tracking a push or pull in full: the arm, holding the tool, at every
        ``COARSE_STEP``-th pose of the functional part and its last, the thing moved with the tool.
        The first by IK nearest the arm's joints (where tracking starts from), each next one by IK
        seeded from the last, as tracking does over a longer step: about a quarter of the IK solves
        of tracking and of the collision checks after it. A forearm or wrist against a tunnel's roof
        fails here, as it would after tracking. An IK miss ends the test without failing the sample
        (tracking tries another branch); only a collision fails it."""
        held = st.held
        f = [k for k, c in enumerate(comps) if c == "functional"]
        ks = f[::COARSE_STEP] + ([f[-1]] if (len(f) - 1) % COARSE_STEP else [])
        A, B = se3.inv(self.robot.T_world_base), se3.inv(held[1])
        T_tool_thing = se3.inv(poses[f[0]]) @ T_start
        q = st.q
        env: dict[str, list[str]] = {}
        try:
            for i, k in enumerate(ks):
                T = (A @ poses[k] @ B)[None]
                sol = self.robot.ik_many(T, q[None]) if i == 0 else self.robot.ik_track(T, q[None])
                if not sol.success[0]:
                    return
                q = sol.q[0]
                hits = check_waypoint(self.sw, Waypoint(q, held, {thing: poses[k] @ T_tool_thing}, allowed=frozenset({thing})), env)
                if hits:
                    raise Failure("collision", hits)
        finally:
            self._restore(st)

    def carried(self, name: str, tool: str, thing: str, T_start: np.ndarray, T_goal: np.ndarray) -> Carried:
        """The tool of a push or pull towards ``T_goal`` as the affordance layer sees it: rigidly at
        the skill's contact pose for that direction, after the poses that bring it into contact.
        Tool geometry and the learned skill only; no robot."""
        V = self._contact_offset(thing, T_start, T_goal)
        poses, comps = self._trajectory(name, V @ T_start, V @ T_goal)
        f0 = comps.index("functional")
        approach = [P for P, c in zip(poses, comps) if c == "contact"][::2]
        return Carried(tool, se3.inv(T_start) @ poses[f0], approach)

    def _contact_offset(self, thing: str, T_start: np.ndarray, T_goal: np.ndarray) -> np.ndarray:
        """A world translation putting a thing that is not a block where a block would be touched.

        The push and pull contacts were learned on blocks; for another thing (the L-tool pushed by
        the T-tool) the skill is applied to a virtual block resting on the table, its back face on
        the thing's back face along the motion (the block's size: the one the skill was learned for),
        across the motion at the thing's point ``(0, push_y)``. The identity for blocks.
        """
        t = self.scene.things[thing]
        if t.kind == "block":
            return np.eye(4)
        m = T_goal[:3, 3] - T_start[:3, 3]
        m[2] = 0.0
        m /= max(np.linalg.norm(m), 1e-9)
        R = T_start[:3, :3]
        signs = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)], float)
        back = min(float(np.min((np.asarray(c) + signs * np.asarray(h)) @ R.T @ m)) for h, c in t.parts)
        half = self.scene.tool_block * self.scene.s
        half_h = half if self.scene.tool_block_h is None else self.scene.tool_block_h * self.scene.s
        off = (back + half) * m
        if t.push_y:
            side = R @ np.array([0.0, t.push_y, 0.0])
            off += side - (side @ m) * m
        off[2] = half_h + GAP_M - T_start[2, 3]
        return se3.transform_from(p=off)

    def _trajectory(self, name: str, T_start: np.ndarray, T_goal: np.ndarray):
        res = apply_skill(self.skill(name), _config(T_start, T_goal))
        c = res.candidates[0]
        return c.poses, list(c.components)

    def _waypoints(self, name, thing, st, joints, labels, poses, T_start, T_goal):
        """Waypoints of the action path and the state after it (the rigid model of the effect)."""
        fk = self.robot.fk_world
        wps: list[Waypoint] = []
        after = st.copy()
        if name == "pick":
            k0 = labels.index("functional")
            held = (thing, se3.inv(fk(joints[k0])) @ st.poses[thing])
            for k, q in enumerate(joints):
                wps.append(Waypoint(q, held if k >= k0 else None, allowed=frozenset({thing}) if k >= k0 - 3 else frozenset()))
            after.held, after.poses[thing] = held, fk(joints[-1]) @ held[1]
        elif name == "place":
            k1 = len(labels) - 1 - labels[::-1].index("functional")
            held = st.held
            T_end = fk(joints[k1]) @ held[1]
            for k, q in enumerate(joints):
                wps.append(Waypoint(q, held if k <= k1 else None, allowed=frozenset({thing}) if k > k1 else frozenset()))
            after.held, after.poses[thing] = None, T_end
        else:
            f = [k for k, c in enumerate(labels) if c == "functional"]
            T_tool_man = se3.inv(poses[f[0]]) @ T_start
            for k, q in enumerate(joints):
                Tm = poses[k] @ T_tool_man if f[0] <= k <= f[-1] else (T_start if k < f[0] else T_goal)
                wps.append(Waypoint(q, st.held, {thing: Tm}, allowed=frozenset({thing})))
            after.poses[thing] = poses[f[-1]] @ T_tool_man
        after.q = joints[-1]
        return wps, after

    def _restore(self, st: GeoState) -> None:
        """Put the world back into state ``st`` (poses, held thing, joints)."""
        arm = self.sw.arm
        arm.release_tool()
        self.sw.set_poses(st.poses)
        if st.held is not None:
            arm.attach_tool(st.held[0], st.held[1])
        arm.set_joints(st.q)

    def draw_possible(self, axes):
        """A sampler over the possible affordances."""
        return lambda: sample_possible(axes, self.rng)

"""Where a trial starts: with the held tool clear of the scene, so every contact is made in physics.

A plan's first executed pose is normally its first planned pose, the approach above the object. When
the robot cannot reach the first planned poses they are skipped, and the first executed pose may
already touch the object (a scoop under the toy); starting there would place the tool in contact by
a reset. :func:`clear_start` then finds a configuration where the tool is clear (the first executed
pose raised, else the robot's home) and the joint waypoints from there to the plan's first joints,
which the trial drives in physics as preparation. ``docs/tasks.md`` (the common part) states the rule.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..errors import TaskFailed

#: the clearance (m) the held tool must have from every other body of the world (the table and the
#: floor included) where a trial starts: one densification step of a plan (neighbours <= 1 cm apart)
START_CLEARANCE_M = 0.01
#: the height (m) the first executed tool pose is raised by, in 1 cm steps, to find a start above it:
#: the skills' approach height (the preparation starts 6 cm above the contact)
RAISE_M = 0.06
RAISE_STEP_M = 0.01
#: the largest joint change (rad) between two move-in waypoints
MOVE_IN_STEP_RAD = 0.05
#: the rule on (a test turns it off to see the old start, the plan's first joints, come back)
ENFORCED = True
#: distances beyond this (m) are reported as this (the clearance is looked for within it)
_CLEARANCE_RANGE_M = 0.1


@dataclass
class Start:
    """A trial's start: ``waypoints`` (list of (dof,)) to drive before the plan's first joints (empty
    when the plan starts clear), ``moved_in_from`` (None, ``"raised"``, ``"home"``),
    ``raise_m`` (the height of a raised start, m), and the tool's clearance at the plan's first
    joints and at the trial's start (m, capped at 0.1)."""

    waypoints: list[np.ndarray] = field(default_factory=list)
    moved_in_from: str | None = None
    raise_m: float = 0.0
    plan_clearance_m: float = _CLEARANCE_RANGE_M
    start_clearance_m: float = _CLEARANCE_RANGE_M

    def details(self) -> dict[str, float]:
        """The figures a trial reports (``TrialResult.details``: numbers only)."""
        out = {"moved_in": float(self.moved_in_from is not None),
               "plan_start_clearance_mm": round(self.plan_clearance_m * 1000.0, 3),
               "start_clearance_mm": round(self.start_clearance_m * 1000.0, 3)}
        if self.moved_in_from is not None:
            out["moved_in_from_home"] = float(self.moved_in_from == "home")
            out["moved_in_raise_mm"] = round(self.raise_m * 1000.0, 3)
        return out


def tool_clearance(world: Any, tool: str = "tool") -> tuple[float, str | None]:
    """The smallest distance (m) from body ``tool`` to every other body of ``world`` but the robots
    (their collisions with the held tool are off: the gripper holding it is not modelled) (pybullet's
    closest points, looked for within 0.1 m; 0.1 when none is nearer) and that body's name
    (None when none is within 0.1 m). Negative: penetration."""
    c, tb = world.client, world.body(tool)
    robots = {r.body for r in world.robots.values()}  # the arm holds the tool: their collisions are off
    best, name = _CLEARANCE_RANGE_M, None
    for other, body in world.bodies.items():
        if body == tb or body in robots:
            continue
        for pt in c.getClosestPoints(tb, body, _CLEARANCE_RANGE_M):
            if pt[8] < best:
                best, name = float(pt[8]), other
    return best, name


def _clearance_at(world: Any, arm: Any, q: np.ndarray) -> tuple[float, str | None]:
    """:func:`tool_clearance` with the arm (and the tool it holds) put at ``q``: a query before the
    trial's physics starts, never a step of it."""
    arm.set_joints(q)
    return tool_clearance(world, arm.tool)


def _raised(robot: Any, q0: np.ndarray, height_m: float) -> list[np.ndarray]:
    """Joints lifting the flange straight up (world +z, orientation kept) from ``q0`` in
    :data:`RAISE_STEP_M` steps, each solved from the last, up to ``height_m``; stops at the first
    step out of reach. Returns the joints from the top down (excluding ``q0``)."""
    T0 = robot.fk_world(q0)
    out, last = [], q0
    for k in range(1, int(round(height_m / RAISE_STEP_M)) + 1):
        T = T0.copy()
        T[2, 3] += k * RAISE_STEP_M
        sol = robot.ik_world(T, last)
        if not sol.success or np.max(np.abs(sol.q - last)) > 0.5:  # out of reach, or another branch
            break
        last = np.asarray(sol.q, dtype=float)
        out.append(last)
    return out[::-1]


def _line(q_from: np.ndarray, q_to: np.ndarray) -> list[np.ndarray]:
    """Joint waypoints from ``q_from`` (included) towards ``q_to`` (excluded), at most
    :data:`MOVE_IN_STEP_RAD` apart."""
    n = max(1, int(np.ceil(np.max(np.abs(q_to - q_from)) / MOVE_IN_STEP_RAD)))
    return [q_from + (q_to - q_from) * j / n for j in range(n)]


def clear_start(world: Any, arm: Any, joints: list[np.ndarray], first_skipped: bool) -> Start:
    """The start of a trial whose arm ``arm`` holds its tool at the plan's first joints ``joints[0]``
    (where the arm is when called).

    The plan starts as planned when its first planned pose was executed (``first_skipped`` False)
    and the tool there is clear of every other body by :data:`START_CLEARANCE_M`. Otherwise the
    trial starts at the first clear one of: the top of a straight lift of the flange from
    ``joints[0]`` (up to :data:`RAISE_M`, as far as the arm reaches), the robot's home; the tool
    then moves in to ``joints[0]`` in physics (the waypoints: the lift's descent, or a joint-space
    line from home). :class:`TaskFailed` when neither is clear (the trial is unreachable), except
    that a clear ``joints[0]`` stays the start (a skipped approach that leaves the tool clear).
    Leaves the arm at the trial's start. :data:`ENFORCED` False: the old rule (start at ``joints[0]``)."""
    q0 = np.asarray(joints[0], dtype=float)
    d0, near0 = tool_clearance(world, arm.tool)  # the arm is at joints[0] already: not set again
    start = Start(plan_clearance_m=d0, start_clearance_m=d0)
    if not ENFORCED or (not first_skipped and d0 > START_CLEARANCE_M):
        return start
    lift = _raised(arm.robot, q0, RAISE_M)
    if lift:
        d, _ = _clearance_at(world, arm, lift[0])
        if d > START_CLEARANCE_M:
            h = float(arm.robot.fk_world(lift[0])[2, 3] - arm.robot.fk_world(q0)[2, 3])
            arm.set_joints(lift[0])
            return Start(lift, "raised", h, d0, d)
    home = np.asarray(arm.robot.home, dtype=float)
    d, near = _clearance_at(world, arm, home)
    if d > START_CLEARANCE_M:
        return Start(_line(home, q0), "home", 0.0, d0, d)
    arm.set_joints(q0)
    if d0 > START_CLEARANCE_M:
        return start
    raise TaskFailed(f"no clear start: the tool is {d0 * 1000:.1f} mm from {near0} at the plan's first pose "
                     f"and {d * 1000:.1f} mm from {near} at home (needs {START_CLEARANCE_M * 1000:.0f} mm)",
                     robot=arm.robot.name)


__all__ = ["ENFORCED", "MOVE_IN_STEP_RAD", "RAISE_M", "START_CLEARANCE_M", "Start", "clear_start", "tool_clearance"]

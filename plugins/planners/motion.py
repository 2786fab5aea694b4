"""Motion planning: cheap candidate paths, then OMPL's RRT-Connect, in joint space with pybullet
collision checks.

The validity checker puts the arm (and what it holds, carried rigidly) at the joints and asks
``SimRobot.collisions`` (self collisions, the arm and its held thing against every other body).
Every path returned is interpolated so that no joint moves more than ``max_step_rad`` between
waypoints, and every waypoint is checked.

Before RRT-Connect, :func:`plan_motion` tries a few paths a pick-and-place robot usually moves by
(:func:`candidate_paths`): the straight line in joint space, then up from the start, across and down
to the goal, through flange poses lifted :data:`LIFT_M` above both ends (IK from each end's joints).
A candidate is taken only when every waypoint of its interpolation is free; its waypoints are checked
coarse to fine (:func:`coarse_to_fine`), so a blocked candidate is refused after few checks.
"""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from tooluse.core import se3

ou.setLogLevel(ou.LOG_NONE)

#: heights (m, world z) of the flange above a motion's ends through which the lifted candidates pass
LIFT_M = (0.1, 0.2)


def configuration_free(arm, q: np.ndarray, allowed: frozenset[str] = frozenset()) -> bool:
    """True when the arm at ``q`` (dof,) with its held thing collides with nothing (but ``allowed``)."""
    if not arm.robot.within_limits(q):
        return False
    arm.set_joints(q)
    return not arm.collisions(allowed=allowed)


def densify(path: list[np.ndarray], max_step_rad: float = 0.05) -> list[np.ndarray]:
    """Waypoints ``path`` (each (dof,)) interpolated so no joint steps more than ``max_step_rad``."""
    out = [np.asarray(path[0], dtype=float)]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / max_step_rad)))
        out += [a + (b - a) * k / n for k in range(1, n + 1)]
    return out


def coarse_to_fine(n: int) -> list[int]:
    """The indices ``0..n-1``, each once: every ``2**k``-th first, halving the stride (the order in
    which a path's waypoints are checked: a blocked path meets its obstacle after few checks)."""
    order, seen = [], set()
    step = 1 << max(0, (n - 1).bit_length())
    while step >= 1:
        for i in range(0, n, step):
            if i not in seen:
                seen.add(i)
                order.append(i)
        step //= 2
    return order


def free_path(arm, path: list[np.ndarray], allowed: frozenset[str] = frozenset()) -> list[np.ndarray] | None:
    """``path`` (waypoints (dof,)) interpolated by :func:`densify`, when every waypoint of it is free;
    else None (the waypoints are checked coarse to fine, so a blocked path is refused early)."""
    dense = densify(path)
    for i in coarse_to_fine(len(dense)):
        if not configuration_free(arm, dense[i], allowed):
            return None
    return dense


def _lifted(robot, q: np.ndarray, dz: float) -> np.ndarray | None:
    """Joints putting the flange ``dz`` (m) above (world z) where it is at ``q`` (dof,), by IK seeded
    from ``q`` (its tolerance, not loosened), or None when IK misses."""
    T_world_base = robot.T_world_base
    T = T_world_base @ robot.fk(q)
    T[2, 3] += dz
    sol = robot.ik_track((se3.inv(T_world_base) @ T)[None], q[None])
    if not sol.success[0] or not robot.within_limits(sol.q[0]):
        return None
    return sol.q[0].copy()


def candidate_paths(robot, q_start: np.ndarray, q_goal: np.ndarray) -> Iterator[list[np.ndarray]]:
    """The cheap paths tried before RRT-Connect, as waypoint lists (each (dof,)), first to last: the
    straight line; then for each lift of :data:`LIFT_M`, start, start lifted, goal lifted, goal;
    then through the robot's home configuration."""
    yield [q_start, q_goal]
    for dz in LIFT_M:
        a = _lifted(robot, q_start, dz)
        b = None if a is None else _lifted(robot, q_goal, dz)
        if b is not None:
            yield [q_start, a, b, q_goal]
    yield [q_start, np.asarray(robot.home, float), q_goal]


def plan_motion(arm, q_start: np.ndarray, q_goal: np.ndarray, timeout_s: float, seed: int,
                allowed: frozenset[str] = frozenset(), candidates: bool = True) -> list[np.ndarray] | None:
    """A collision-free joint path from ``q_start`` to ``q_goal`` (both (dof,)), or None.

    Tries :func:`candidate_paths` first (only the straight line when ``candidates`` is False);
    otherwise RRT-Connect for at most ``timeout_s`` seconds.
    """
    q_start, q_goal = np.asarray(q_start, float), np.asarray(q_goal, float)
    line = free_path(arm, [q_start, q_goal], allowed)
    if line is not None:
        return line
    if not configuration_free(arm, q_goal, allowed) or not configuration_free(arm, q_start, allowed):
        return None
    if candidates:
        for path in list(candidate_paths(arm.robot, q_start, q_goal))[1:]:
            dense = free_path(arm, path, allowed)
            if dense is not None:
                return dense
    return _rrt_connect(arm, q_start, q_goal, timeout_s, seed, allowed)


def _rrt_connect(arm, q_start: np.ndarray, q_goal: np.ndarray, timeout_s: float, seed: int,
                 allowed: frozenset[str]) -> list[np.ndarray] | None:
    """OMPL's RRT-Connect from ``q_start`` to ``q_goal`` (the validity checker at resolution 0.005
    of the space's extent), simplified, interpolated and checked again; None when it finds none."""
    r = arm.robot
    dof = r.dof
    space = ob.RealVectorStateSpace(dof)
    bounds = ob.RealVectorBounds(dof)
    for i in range(dof):
        bounds.setLow(i, float(max(r.lower[i], -2 * np.pi)))
        bounds.setHigh(i, float(min(r.upper[i], 2 * np.pi)))
    space.setBounds(bounds)
    ou.RNG.setSeed(int(seed) % (2**31 - 1) + 1)
    ss = og.SimpleSetup(space)
    ss.setStateValidityChecker(lambda s: configuration_free(arm, np.array([s[i] for i in range(dof)]), allowed))
    ss.getSpaceInformation().setStateValidityCheckingResolution(0.005)
    a, b = space.allocState(), space.allocState()
    for i in range(dof):
        a[i], b[i] = float(q_start[i]), float(q_goal[i])
    ss.setStartAndGoalStates(a, b)
    ss.setPlanner(og.RRTConnect(ss.getSpaceInformation()))
    solved = ss.solve(float(timeout_s))
    if not solved or not ss.haveExactSolutionPath():
        return None
    ss.simplifySolution(0.2)
    path = ss.getSolutionPath()
    qs = [np.array([path.getState(k)[i] for i in range(dof)]) for k in range(path.getStateCount())]
    dense = densify(qs)
    if not all(configuration_free(arm, q, allowed) for q in dense):
        return None
    return dense

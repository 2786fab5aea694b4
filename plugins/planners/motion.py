"""Motion planning: cheap candidate paths, then OMPL's RRT-Connect, in joint space with pybullet
collision checks.

The validity checker puts the arm (and what it holds, carried rigidly) at the joints and asks
``SimRobot.collisions`` (self collisions, the arm and its held thing against every other body).
Every path returned is interpolated so that no joint moves more than ``max_step_rad`` between
waypoints, and every waypoint is checked.

Before RRT-Connect, :func:`plan_motion` tries the paths a pick-and-place robot usually moves by:
the straight line in joint space, then (:func:`roadmap_path`) up from the start, across (or through
the home configuration) and down to the goal, through flange poses lifted :data:`LIFT_M` above both
ends (IK from each end's joints), searched lazily over a roadmap of those few configurations. A path
is taken only when every waypoint of its interpolation is free; waypoints are checked coarse to fine
(:func:`coarse_to_fine`), so a blocked edge is refused after few checks.
"""

from __future__ import annotations

import heapq

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from tooluse.core import se3

ou.setLogLevel(ou.LOG_NONE)

#: heights (m, world z) of the flange above a motion's ends: the roadmap's lifted via configurations
LIFT_M = (0.05, 0.1, 0.2)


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


def via_configurations(robot, q_start: np.ndarray, q_goal: np.ndarray) -> tuple[list, list, np.ndarray]:
    """The via configurations of the lazy roadmap: the start's lifts, the goal's lifts (for each
    height of :data:`LIFT_M` where IK finds one) and the robot's home configuration."""
    ups = lambda q: [x for x in (_lifted(robot, q, dz) for dz in LIFT_M) if x is not None]  # noqa: E731
    return ups(q_start), ups(q_goal), np.asarray(robot.home, float).copy()


def _edges(n_up0: int, n_up1: int) -> list[tuple[int, int]]:
    """Edges of the roadmap on nodes ``[start, *start lifts, home, *goal lifts, goal]``: start up to
    each of its lifts, goal lifts down to the goal, the start side to home and to the goal side, home
    to the goal side. Not start to goal (the straight line, tried before)."""
    s_side = list(range(0, 1 + n_up0))
    home = 1 + n_up0
    g_side = list(range(home + 1, home + 2 + n_up1))
    goal = g_side[-1]
    out = [(0, i) for i in s_side[1:]] + [(j, goal) for j in g_side[:-1]]
    out += [(i, home) for i in s_side] + [(home, j) for j in g_side]
    out += [(i, j) for i in s_side for j in g_side if (i, j) != (0, goal)]
    return out


def _shortest(n: int, edges: dict[tuple[int, int], float]) -> list[int] | None:
    """Node indices of the cheapest path from 0 to ``n - 1`` over ``edges`` (undirected, by cost)."""
    best, prev, heap = {0: 0.0}, {}, [(0.0, 0)]
    while heap:
        d, u = heapq.heappop(heap)
        if u == n - 1:
            path = [u]
            while path[-1] != 0:
                path.append(prev[path[-1]])
            return path[::-1]
        if d > best.get(u, np.inf):
            continue
        for (a, b), w in edges.items():
            if u in (a, b):
                v = b if u == a else a
                if d + w < best.get(v, np.inf):
                    best[v], prev[v] = d + w, u
                    heapq.heappush(heap, (d + w, v))
    return None


def roadmap_path(arm, q_start: np.ndarray, q_goal: np.ndarray,
                 allowed: frozenset[str] = frozenset()) -> list[np.ndarray] | None:
    """A path through the via configurations (:func:`via_configurations`) by lazy search: the
    cheapest path (joint distance) of a small roadmap over edges not yet refused, its edges checked
    (every waypoint of their interpolation, coarse to fine) only when the path uses them; a blocked
    edge is dropped and the search repeated. None when no path of the roadmap is free."""
    up0, up1, home = via_configurations(arm.robot, q_start, q_goal)
    nodes = [q_start, *up0, home, *up1, q_goal]
    free = [True] + [configuration_free(arm, q, allowed) for q in nodes[1:-1]] + [True]
    edges = {e: float(np.max(np.abs(nodes[e[1]] - nodes[e[0]]))) for e in _edges(len(up0), len(up1))
             if free[e[0]] and free[e[1]]}
    known: set[tuple[int, int]] = set()
    while True:
        path = _shortest(len(nodes), edges)
        if path is None:
            return None
        for e in zip(path[:-1], path[1:]):  # each edge checked as the path runs it (the same floats)
            if e in known:
                continue
            if free_path(arm, [nodes[e[0]], nodes[e[1]]], allowed) is None:
                del edges[e if e in edges else e[::-1]]
                break
            known.add(e)
        else:
            return densify([nodes[i] for i in path])


def plan_motion(arm, q_start: np.ndarray, q_goal: np.ndarray, timeout_s: float, seed: int,
                allowed: frozenset[str] = frozenset(), candidates: bool = True) -> list[np.ndarray] | None:
    """A collision-free joint path from ``q_start`` to ``q_goal`` (both (dof,)), or None.

    Tries the straight line, then (when ``candidates``) :func:`roadmap_path`; otherwise RRT-Connect
    for at most ``timeout_s`` seconds.
    """
    q_start, q_goal = np.asarray(q_start, float), np.asarray(q_goal, float)
    line = free_path(arm, [q_start, q_goal], allowed)
    if line is not None:
        return line
    if not configuration_free(arm, q_goal, allowed) or not configuration_free(arm, q_start, allowed):
        return None
    if candidates:
        via = roadmap_path(arm, q_start, q_goal, allowed)
        if via is not None:
            return via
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

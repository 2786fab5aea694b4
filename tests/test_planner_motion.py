"""The planner's motions: the straight line and the lazy roadmap before RRT-Connect; whatever path
is returned is free at every waypoint of its 0.05 rad interpolation, and a blocked shortcut is refused."""

from __future__ import annotations

import numpy as np
import pybullet as p
import pytest

from tooluse.core import se3
from tooluse.core.robot import top_down
from tooluse.plugins.planners import motion
from tooluse.plugins.planners.scenes import make_scene
from tooluse.plugins.planners.world import SceneWorld


@pytest.fixture()
def world():
    sw = SceneWorld(make_scene("unconstrained", "iiwa", "original"))
    yield sw
    sw.close()


def _box(sw, name: str, half, xyz) -> None:
    c = sw.world.client
    col = c.createCollisionShape(p.GEOM_BOX, halfExtents=list(half))
    sw.world.bodies[name] = c.createMultiBody(0.0, col, -1, list(xyz), [0, 0, 0, 1])


def _ik(sw, xyz) -> np.ndarray:
    """Joints of a top-down flange pose at ``xyz`` (the base is at the origin), IK from home."""
    sol = sw.robot.ik_track(top_down(xyz, 0.0)[None], sw.robot.home[None])
    assert sol.success[0]
    return sol.q[0]


def _checked(sw, path, q0, q1) -> None:
    """Every waypoint free, neighbours at most 0.05 rad apart, from q0 to q1."""
    assert np.allclose(path[0], q0) and np.allclose(path[-1], q1)
    assert np.abs(np.diff(np.array(path), axis=0)).max() <= 0.05 + 1e-9
    assert all(motion.configuration_free(sw.arm, q) for q in path)


def test_coarse_to_fine_checks_every_waypoint_once():
    for n in (1, 2, 3, 7, 8, 9, 64, 65):
        order = motion.coarse_to_fine(n)
        assert sorted(order) == list(range(n))
    assert motion.coarse_to_fine(9)[:3] == [0, 8, 4]


def test_a_straight_line_through_an_obstacle_is_refused_and_the_path_goes_round(world):
    q0, q1 = _ik(world, [0.55, -0.25, 0.12]), _ik(world, [0.55, 0.25, 0.12])
    assert motion.free_path(world.arm, [q0, q1]) is not None  # nothing in the way yet
    _box(world, "wall", (0.15, 0.01, 0.12), (0.55, 0.0, 0.12))  # a wall across the line, 0.24 m high
    assert motion.free_path(world.arm, [q0, q1]) is None
    assert not all(motion.configuration_free(world.arm, q) for q in motion.densify([q0, q1]))
    path = motion.plan_motion(world.arm, q0, q1, 1.5, 0)
    assert path is not None
    _checked(world, path, q0, q1)
    assert len(path) > len(motion.densify([q0, q1]))  # not the line: it went over the wall


def test_a_blocked_roadmap_edge_is_refused(world, monkeypatch):
    q0, q1 = _ik(world, [0.55, -0.25, 0.12]), _ik(world, [0.55, 0.25, 0.12])
    _box(world, "wall", (0.15, 0.01, 0.12), (0.55, 0.0, 0.12))
    checked, refused = [], []
    real = motion.free_path

    def spy(arm, path, allowed=frozenset()):
        out = real(arm, path, allowed)
        (checked if out is not None else refused).append(len(path))
        return out
    monkeypatch.setattr(motion, "free_path", spy)
    _box(world, "roof", (0.3, 0.3, 0.01), (0.55, 0.0, 0.37))  # over both ends: the higher lifts meet it
    path = motion.roadmap_path(world.arm, q0, q1)
    assert refused  # some edge of the cheapest paths was blocked and dropped
    if path is not None:
        _checked(world, path, q0, q1)


def test_when_no_shortcut_is_free_rrt_connect_plans_and_its_path_is_free(world, monkeypatch):
    q0, q1 = _ik(world, [0.55, -0.25, 0.12]), _ik(world, [0.55, 0.25, 0.12])
    _box(world, "wall", (0.15, 0.01, 0.12), (0.55, 0.0, 0.12))
    monkeypatch.setattr(motion, "LIFT_M", ())  # no lifts, and home blocked: the roadmap has no path
    world.arm.set_joints(world.robot.home)
    T = world.arm.flange_pose()
    _box(world, "at_home", (0.05, 0.05, 0.05), T[:3, 3])
    assert not motion.configuration_free(world.arm, world.robot.home)
    assert motion.roadmap_path(world.arm, q0, q1) is None
    calls = []
    real = motion._rrt_connect
    monkeypatch.setattr(motion, "_rrt_connect", lambda *a: calls.append(1) or real(*a))
    path = motion.plan_motion(world.arm, q0, q1, 5.0, 3)
    assert calls == [1]
    assert path is not None
    _checked(world, path, q0, q1)
    # and without the shortcuts the planner goes straight to RRT-Connect
    calls.clear()
    motion.plan_motion(world.arm, q0, q1, 5.0, 3, candidates=False)
    assert calls == [1]

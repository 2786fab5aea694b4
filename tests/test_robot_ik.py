"""IK round trips: reachable poses are solved within 1 mm and 0.5 degree; residuals are honest."""

from __future__ import annotations

import numpy as np
import pytest

from tooluse.core import kinematics as kin
from tooluse.core import se3
from tooluse.core.robot import IKResult, top_down
from tooluse.plugins.robots import baxter, ur5e, youbot

ROBOTS = {"ur5e": ur5e.create, "baxter": baxter.create, "youbot": youbot.create}


def random_configurations(robot, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` joint vectors (n, dof) uniform within any Robot's limits (continuous joints: within
    [-pi, pi]), as :func:`kinematics.random_configurations` draws them from a chain."""
    lo, hi = np.maximum(robot.lower, -np.pi), np.minimum(robot.upper, np.pi)
    return rng.uniform(lo, hi, size=(n, robot.dof))


def _round_trip(robot, n: int, seed: int) -> tuple[np.ndarray, kin.IKSolution]:
    rng = np.random.default_rng(seed)
    q_true = random_configurations(robot, n, rng)
    T = robot.fk(q_true)
    sol = robot.ik_many(T, np.repeat(robot.home[None], n, axis=0))
    return T, sol


# the contract tests run on contract_robot (tests/_contract.py): each simulated robot and, marked
# slow, each ROS back-end connected through the real middleware to its stand-in driver
def test_ik_round_trip_1000_reachable_poses(contract_robot):
    robot, name = contract_robot.robot, contract_robot.name
    T, sol = _round_trip(robot, 1000, seed=7)
    rate = sol.success.mean()
    assert rate >= 0.99, f"{name}: {rate:.3f} solved within 1 mm and 0.5 deg"
    # residuals are FK-checked, joints inside limits and finite
    assert np.all(np.isfinite(sol.q))
    assert np.all(sol.q >= robot.lower - 1e-12) and np.all(sol.q <= robot.upper + 1e-12)
    dp = np.linalg.norm(robot.fk(sol.q)[:, :3, 3] - T[:, :3, 3], axis=1)
    assert np.allclose(dp, sol.position_error_m, atol=1e-12)


def test_public_ik_round_trip(contract_robot):
    robot, name = contract_robot.robot, contract_robot.name
    rng = np.random.default_rng(3)
    for q in random_configurations(robot, 10, rng):
        res = robot.ik(robot.fk(q))
        assert isinstance(res, IKResult) and res.success, (name, res)
        dp, dr = se3.pose_distance(robot.fk(res.q), robot.fk(q))
        assert dp <= 1e-3 and dr <= np.deg2rad(0.5)


def test_ik_world_uses_the_base_placement():
    robot = baxter.create()
    q = robot.home + 0.1
    res = robot.ik_world(robot.fk_world(q), q_seed=q)
    assert res.success and np.allclose(robot.fk_world(res.q), robot.fk_world(q), atol=1e-3)


def test_ik_seeded_near_solution_stays_near():
    robot = ur5e.create()
    q = robot.home.copy()
    res = robot.ik(robot.fk(q + 0.01), q_seed=q)
    assert res.success and np.abs(res.q - (q + 0.01)).max() < 1e-3


def test_youbot_cannot_reach_arbitrary_6d_poses_and_says_so():
    robot = youbot.create()
    # flange z tilted sideways, out of the plane through joint 1's axis
    T = se3.transform_from(se3.so3_exp([0.6, 0.0, 0.0]) @ np.diag([1.0, -1.0, -1.0]), [0.25, 0.05, 0.12])
    res = robot.ik(T)
    assert not res.success
    assert res.rotation_error_rad > np.deg2rad(0.5) or res.position_error_m > 1e-3
    dp, dr = se3.pose_distance(robot.fk(res.q), T)
    assert dp == pytest.approx(res.position_error_m, abs=1e-9) and dr == pytest.approx(res.rotation_error_rad, abs=1e-6)
    assert robot.within_limits(res.q)


def test_out_of_reach_pose_reports_the_distance():
    robot = ur5e.create()
    res = robot.ik(se3.transform_from(p=[2.0, 0.0, 0.3]))
    assert not res.success and res.position_error_m > 0.5


def test_workspace_box_is_reachable_top_down(contract_robot):
    robot = contract_robot.robot
    ws = robot.workspace
    rng = np.random.default_rng(11)
    pts = rng.uniform(ws.lower, ws.upper, size=(100, 3))
    T = np.stack([se3.inv(robot.T_world_base) @ top_down(p, np.pi / 2) for p in pts])
    sol = robot.ik_many(T, np.repeat(robot.home[None], len(T), axis=0))
    assert sol.success.mean() >= 0.95, sol.success.mean()
    assert ws.contains(pts[0]) and not ws.contains(np.asarray(ws.upper) + 0.01)


def test_youbot_workspace_is_smaller_than_the_others():
    vol = {n: np.prod(np.subtract(f().workspace.upper, f().workspace.lower)) for n, f in ROBOTS.items()}
    assert vol["youbot"] < vol["baxter"] < vol["ur5e"]


def _tilted_off_plane(robot, q: np.ndarray, deg: float) -> np.ndarray:
    """FK of ``q`` (base frame) with the flange's z axis turned ``deg`` out of the arm's vertical plane."""
    T = robot.fk(q[None])[0]
    normal = np.array([-np.sin(q[0]), np.cos(q[0]), 0.0])  # the plane through joint 1's axis
    u = np.cross(normal, T[:3, 2])
    T[:3, :3] = se3.so3_exp(u / np.linalg.norm(u) * np.deg2rad(deg)) @ T[:3, :3]
    return T


@pytest.mark.parametrize("deg, reachable", [(0.4, True), (0.6, False)])
def test_youbot_paths_reach_what_its_ik_tolerance_admits_off_the_plane(deg, reachable):
    """The closed form's projection onto the arm's plane errs by exactly the off-plane angle, so a
    path's poses 0.4 degree off the plane are reached within IK's 0.5 degree (as ``robot.ik`` says of
    each), and 0.6 degree off they are not. Before, paths refused anything past 0.25 degree."""
    from tooluse.core.execution import execute_trajectory

    robot = youbot.create()
    qs = robot.home[None] + np.linspace(0.0, 0.05, 6)[:, None] * np.array([1.0, 0.5, -0.5, 0.3, 0.2])
    T_base = [_tilted_off_plane(robot, q, deg) for q in qs]
    assert all(robot.ik(T, q_seed=q).success == reachable for T, q in zip(T_base, qs))
    T_world = [robot.T_world_base @ T for T in T_base]
    rep = execute_trajectory(robot, T_world, ["functional"] * len(T_world), np.eye(4))
    assert bool(np.all(rep.executed)) == reachable
    if reachable:
        dr = [se3.pose_distance(robot.fk(q[None])[0], T)[1] for q, T in zip(rep.joints, T_base)]
        assert np.allclose(dr, np.deg2rad(deg), atol=1e-6)

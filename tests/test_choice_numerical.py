"""Baxter's candidate choice in batches (issue 19, session 9): the batched LM agrees with the product of
exponentials and stays honest; the choice among bench_robots' pushes is fully executable, FK-checked,
continuous and moves no more than the pose-by-pose path it replaces (``execution._choose_tracked``)."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

from tooluse.core.robot import choose_candidate  # first: core.execution is imported through it
from tooluse.core import execution as ex  # noqa: I001
from tooluse.core import ik_numeric as ikn
from tooluse.core import kinematics as kin
from tooluse.core import se3
from tooluse.plugins.robots import baxter

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from bench_robots import GRASP, candidates  # noqa: E402


@pytest.fixture(scope="module")
def robot():
    return baxter.create()


def test_batch_fk_and_jacobian_equal_the_product_of_exponentials(robot):
    bc = ikn.batch_chain(robot.chain)
    q = kin.random_configurations(robot.chain, 200, np.random.default_rng(4))
    R, p, ws, a = bc.fk(q)
    T, J = kin.fk_jacobian(robot.chain, q)
    assert np.abs(R - T[:, :3, :3]).max() < 1e-12 and np.abs(p - T[:, :3, 3]).max() < 1e-12
    assert np.abs(ws - np.transpose(J[:, :3], (0, 2, 1))).max() < 1e-12
    # the axis points: the space Jacobian's linear part is -w x a
    assert np.abs(-se3.cross(ws, a) - np.transpose(J[:, 3:], (0, 2, 1))).max() < 1e-12


def test_batched_lm_solves_near_seeds_honestly(robot):
    """From seeds 0.1 rad off (a tracking step), >= 99.5 % within 1 mm and 0.5 degree; residuals
    are the FK's; joints stay within limits. A wrong Jacobian turns this red."""
    rng = np.random.default_rng(5)
    q = kin.random_configurations(robot.chain, 400, rng)
    T = kin.fk(robot.chain, q)
    sol = ikn.solve_ik(robot.chain, T, q + rng.normal(0, 0.1, q.shape), max_iters=25)
    assert sol.success.mean() >= 0.995
    e_rot, e_pos = kin.pose_errors(kin.fk(robot.chain, sol.q), T)
    assert np.allclose(np.linalg.norm(e_pos, axis=1), sol.position_error_m, atol=1e-12)
    assert np.allclose(np.linalg.norm(e_rot, axis=1), sol.rotation_error_rad, atol=1e-12)
    assert np.all(sol.q >= robot.lower) and np.all(sol.q <= robot.upper)
    far = T.copy()
    far[:, 0, 3] += 3.0  # out of reach: refused, with the honest distance
    bad = ikn.solve_ik(robot.chain, far[:20], q[:20], max_iters=25)
    assert not bad.success.any() and np.all(bad.position_error_m > 1.0)


@pytest.fixture(scope="module")
def pushes():
    """120 of bench_robots' pushes (every third direction), as apply_skill gives them."""
    return [(np.asarray(p), c) for p, c in candidates(120)]


def test_choice_is_executable_checked_continuous_and_moves_no_more_than_the_tracked_path(robot, pushes):
    got = choose_candidate(robot, pushes, GRASP)
    old = ex._choose_tracked(robot, pushes, GRASP)
    rep = got.report
    assert not rep.aborted and rep.fraction("functional") == 1.0
    assert got.fully_checked == ex._NUMERICAL_FULL_CHECKS
    poses, comps = pushes[got.index]
    T_tools = np.asarray(poses)[rep.executed]
    assert len(got.joints) == len(T_tools) == int(rep.executed.sum()) and rep.executed.mean() > 0.95
    for q, T_tool in zip(got.joints, T_tools):  # FK of every executed joint vector, against the target
        dp, dr = se3.pose_distance(robot.fk_world(q) @ GRASP, T_tool)
        assert dp <= 1e-3 and dr <= np.deg2rad(0.5)
        assert robot.within_limits(q)
    steps = np.abs(np.diff(np.asarray(got.joints), axis=0)).max(axis=1)
    assert steps.max() <= ex._NUMERICAL_JUMP_RAD
    assert got.total_joint_motion <= old.total_joint_motion + 1e-9, (got.index, got.total_joint_motion,
                                                                     old.index, old.total_joint_motion)


def test_sampled_rejections_are_refusals_of_the_solver(robot, pushes):
    """A candidate the sampled pass rejects has a functional sample the seeded solve does not reach
    within tolerance; the kept ones reach every sample."""
    batch = ex._flange_targets_many(robot, pushes, GRASP)
    T_s, _, _ = ex._functional_samples(batch, 6)
    a, z = batch.start, batch.start + batch.size - 1
    alive, q, _, est = ex._sampled_numerical(robot, T_s, batch.targets(np.stack([a, z], axis=1)), robot.home)
    assert 0 < alive.sum() < len(alive) and np.all(np.isfinite(est[alive])) and np.all(np.isinf(est[~alive]))
    e_rot, e_pos = kin.pose_errors(robot.fk(q[alive].reshape(-1, robot.dof)), T_s[alive].reshape(-1, 4, 4))
    assert np.linalg.norm(e_pos, axis=1).max() <= 1e-3 and np.linalg.norm(e_rot, axis=1).max() <= np.deg2rad(0.5)


def test_nothing_reachable_is_said_by_the_tracked_path_too(robot):
    far = [(np.asarray(p) + np.array([[0, 0, 0, 2.0], [0] * 4, [0] * 4, [0] * 4]), c) for p, c in candidates(8)]
    from tooluse.core.errors import TaskFailed

    with pytest.raises(TaskFailed, match="reachable"):
        choose_candidate(robot, far, GRASP)


def _one_push(robot):
    poses, comps = candidates(36)[17]  # bench_robots' push #170 of 360
    T = ex._flange_targets(robot, np.asarray(poses), GRASP)
    func = np.asarray(comps) == "functional"
    return T, func


@pytest.mark.parametrize("sweep", [True, False])
def test_parallel_track_refuses_unreachable_poses_with_their_residuals(robot, sweep, monkeypatch):
    monkeypatch.setattr(ex, "_SWEEP", sweep)
    T, func = _one_push(robot)
    T = T.copy()
    T[:5, 0, 3] += 2.0  # the first preparation poses out of reach
    P = len(T)
    seeds = np.repeat(robot.ik(T[int(np.argmax(func))]).q[None, None], P, axis=1)
    q, pe, re, ok = ex._track_parallel(robot, T[None], np.array([P]), seeds, np.array([int(np.argmax(func))]))
    assert not ok[0, :5].any() and np.all(pe[0, :5] > 1.0)
    assert ok[0, 5:].all()
    e_rot, e_pos = kin.pose_errors(robot.fk(q[0]), T)
    assert np.allclose(np.linalg.norm(e_pos, axis=1), pe[0], atol=1e-12)


def test_parallel_track_repairs_or_refuses_a_jump(robot, monkeypatch):
    """Seeds after the functional start from another posture of the arm (the same poses, other joints):
    the repair solves them again from their neighbours; with no repair round and no sweep they are refused."""
    T, func = _one_push(robot)
    P, f0 = len(T), int(np.argmax(func))
    first = robot.ik(T[f0]).q
    seeds = np.repeat(first[None, None], P, axis=1).copy()
    rng = np.random.default_rng(0)
    other = None
    for s in kin.random_configurations(robot.chain, 200, rng):  # a far posture of pose f0 + 10
        sol = robot.ik_track(T[f0 + 10][None], s[None])
        if sol.success[0] and np.abs(sol.q[0] - first).max() > 1.5:
            other = sol.q[0]
            break
    assert other is not None
    seeds[0, f0 + 10:] = other
    q, _, _, ok = ex._track_parallel(robot, T[None], np.array([P]), seeds, np.array([f0]))
    assert ok.all() and np.abs(np.diff(q[0], axis=0)).max() <= ex._NUMERICAL_JUMP_RAD
    monkeypatch.setattr(ex, "_REPAIR_ROUNDS", 0)
    monkeypatch.setattr(ex, "_SWEEP", False)
    q, _, _, ok = ex._track_parallel(robot, T[None], np.array([P]), seeds, np.array([f0]))
    assert not ok[0, f0 + 10]

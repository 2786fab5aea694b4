"""The faster closed-form candidate choice (issue 19, session 5) gives what the code before it gave, to
the bit: ``tests/choice_reference.py`` holds that code (branch paths, path motion, branch tracking,
the choice, the UR closed form) verbatim."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import choice_reference as ref
from tooluse.core import execution as ex
from tooluse.core import ik
from tooluse.core import kinematics as kin
from tooluse.core.robot import choose_candidate
from tooluse.plugins.robots import ur5e, youbot

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from bench_robots import GRASP, candidates  # noqa: E402


@settings(max_examples=150, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(1, 12), st.integers(1, 8), st.integers(1, 6),
       st.sampled_from([0.05, 1.0, 4.0]), st.sampled_from([1.5, np.pi, 2 * np.pi]), st.booleans(),
       st.sampled_from([np.inf, 1.0]))
def test_branch_paths_equal_the_reference(seed, P, B, n, drift, width, holes, max_step):
    """Joints and usable poses equal, bit for bit, with limits narrow enough that the turn test
    shifts joints (the path's values spread over several turns) and NaN branches among them."""
    rng = np.random.default_rng(seed)
    K = int(rng.integers(1, 5))
    qb = rng.uniform(-np.pi, np.pi, (K, P, B, n)) + rng.normal(0, drift, (K, P, B, n)).cumsum(axis=1)
    if holes:
        qb[rng.random(qb.shape) < 0.05] = np.nan
    valid = rng.random((K, P, B)) < 0.8
    lower, upper = -width * rng.uniform(0.5, 1, n), width * rng.uniform(0.5, 1, n)
    q0 = rng.uniform(lower, upper, (K, n))
    want = ref.branch_paths(qb.copy(), valid, q0, lower, upper, max_step)
    got = ik.branch_paths(qb.copy(), valid, q0, lower, upper, max_step)
    assert np.array_equal(got[0], want[0]) and np.array_equal(got[1], want[1])


def test_the_ur_closed_form_equals_the_reference():
    robot = ur5e.create()
    rng = np.random.default_rng(3)
    T = robot.fk(kin.random_configurations(robot.chain, 2000, rng))
    T[::7, :3, 3] *= 3.0  # some out of reach: branches missing
    for got, want in zip(robot.analytic.branches(T), ref.ur_branches(robot.analytic, T)):
        assert np.array_equal(got, want)


@pytest.fixture(scope="module")
def pushes():
    """bench_robots' 360 push candidates as apply_skill gives them (one array per candidate)."""
    return [(np.asarray(p), c) for p, c in candidates()]


def _samples(batch, m=6):
    K = len(batch.size)
    f_all = np.flatnonzero(batch.lab == "functional")
    count = np.bincount(np.repeat(np.arange(K), batch.size)[f_all], minlength=K)
    j = np.round(np.arange(m)[None, :] * (np.maximum(count, 1) - 1)[:, None] / (m - 1)).astype(int)
    return batch.targets(f_all[np.minimum((np.cumsum(count) - count)[:, None] + j, f_all.size - 1)])


@pytest.mark.parametrize("make", [ur5e.create, youbot.create])
def test_the_sampled_pass_equals_the_reference_tracking(make, pushes):
    """What the sampled pass keeps of the reference's full tracking (which candidates some branch
    reaches at every sample, and that branch's least motion) is the same, bit for bit."""
    robot = make()
    T_s = _samples(ex._flange_targets_many(robot, pushes, GRASP))
    K, m = T_s.shape[:2]
    _, _, _, ok_s, est = ref._track_branches(robot, T_s, np.full(K, m), np.ones((K, m), bool),
                                             np.repeat(robot.home[None], K, axis=0), max_step_rad=np.inf,
                                             fk_check=False)
    reached, estimate = ex._sampled_estimates(robot, T_s, robot.home)
    assert np.array_equal(reached, ok_s.all(axis=1)) and 0 < reached.sum()
    assert np.array_equal(estimate[reached], est[reached]) and np.all(np.isinf(estimate[~reached]))


@pytest.mark.parametrize("make, index, motion", [(ur5e.create, 290, 8.525693117413306),
                                                 (youbot.create, 180, 6.331930929405593)])
def test_the_choice_among_bench_robots_pushes_is_unchanged(make, index, motion, pushes):
    robot = make()
    got = choose_candidate(robot, pushes, GRASP)
    want = ref._choose_by_branches(robot, ex._flange_targets_many(robot, pushes, GRASP), robot.home, 6, 8)
    assert (got.index, got.total_joint_motion, got.fully_checked) == (want.index, want.total_joint_motion,
                                                                       want.fully_checked)
    assert all(np.array_equal(a, b) for a, b in zip(got.joints, want.joints)) and len(got.joints) == len(want.joints)
    # the flange poses from the tracking's FK check (session 11) are those of FK of the chosen joints
    assert all(np.array_equal(a, b) for a, b in zip(got.flange_poses, want.flange_poses))
    assert len(got.flange_poses) == len(want.flange_poses) == len(got.joints)
    assert got.index == index and got.total_joint_motion == pytest.approx(motion, abs=1e-9)
    lists = choose_candidate(robot, [(list(p), list(c)) for p, c in pushes[::9]], GRASP)  # lists of 4x4s too
    arrays = ref._choose_by_branches(robot, ex._flange_targets_many(robot, pushes[::9], GRASP), robot.home, 6, 8)
    assert (lists.index, lists.total_joint_motion) == (arrays.index, arrays.total_joint_motion)

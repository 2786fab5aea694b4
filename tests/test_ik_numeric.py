"""Baxter's single-target IK (issue 19, session 9): giving up a seed that stops converging keeps the
success rate (>= 99 % within 1 mm and 0.5 degree, FK-checked) and loses almost none against never
giving up, on the same poses, nor sends more of them to the random restarts (~100 ms each)."""

from __future__ import annotations

import numpy as np
import pytest

from tooluse.core import ik_numeric as ikn
from tooluse.core import kinematics as kin
from tooluse.core import se3
from tooluse.plugins.robots import baxter


def _solve_all(robot, T, monkeypatch):
    """Every pose by ``robot.ik``, and how many fell back to random restarts (no table seed solved it)."""
    calls = []
    real = ikn.solve_many
    monkeypatch.setattr(ikn, "solve_many", lambda *a, **k: calls.append(1) or real(*a, **k))
    out = [robot.ik(t) for t in T]
    monkeypatch.setattr(ikn, "solve_many", real)
    return out, len(calls)


@pytest.fixture(scope="module")
def poses():
    robot = baxter.create()
    q = kin.random_configurations(robot.chain, 200, np.random.default_rng(21))
    return robot.fk(q)


def test_giving_up_a_seed_keeps_the_successes(poses, monkeypatch):
    robot = baxter.create()
    got, fell = _solve_all(robot, poses, monkeypatch)
    ok = np.array([r.success for r in got])
    assert ok.mean() >= 0.99
    for r, T in zip(got, poses):  # FK-checked residuals, joints within limits
        dp, dr = se3.pose_distance(robot.fk(r.q), T)
        assert abs(dp - r.position_error_m) < 1e-9 and abs(dr - r.rotation_error_rad) < 1e-6
        assert robot.within_limits(r.q)
    monkeypatch.setattr(ikn, "_ABANDON", None)
    ref, fell_ref = _solve_all(baxter.create(), poses, monkeypatch)
    ref = np.array([r.success for r in ref])
    assert ok.sum() >= ref.sum() - 1, (ok.sum(), ref.sum())
    # and the seeds given up are solved by the next table seeds, not by the slow random restarts
    assert fell <= fell_ref + 1, (fell, fell_ref)

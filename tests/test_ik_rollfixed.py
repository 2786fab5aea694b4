"""Baxter's closed form with the upper-arm roll held (issue 19, session 9, h19b: core/ik_rollfixed.py).

The closed form is built from the chain's own axes and points; these tests check it against the
product of exponentials: with the third and fifth joints given, its branches reproduce random
configurations' flange poses (a wrong offset or axis in the derivation makes the residuals
centimetres), and as LM's seed for Baxter's single solve it keeps >= 99 % of random reachable poses
within 1 mm and 0.5 degree (FK-checked), and solves nearly all of them on its own (without the table)."""

from __future__ import annotations

import numpy as np
import pytest

from tooluse.core import robot as _robot  # noqa: F401  (core.robot before core.execution's users)
from tooluse.core import ik_numeric as ikn
from tooluse.core import ik_rollfixed as rf
from tooluse.core import kinematics as kin
from tooluse.core import se3
from tooluse.plugins.robots import baxter, ur5e


@pytest.fixture(scope="module")
def arm():
    robot = baxter.create()
    q = kin.random_configurations(robot.chain, 300, np.random.default_rng(7))
    return robot, q, robot.fk(q)


def _best_errors(chain, Q, ok, T):
    N, B, _ = Q.shape
    e_rot, e_pos = kin.pose_errors(kin.fk(chain, Q.reshape(-1, chain.dof)), np.repeat(T, B, axis=0))
    pe = np.where(ok, np.linalg.norm(e_pos, axis=1).reshape(N, B), np.inf)
    re = np.where(ok, np.linalg.norm(e_rot, axis=1).reshape(N, B), np.inf)
    j = np.argmin(pe, axis=1)
    return pe[np.arange(N), j], re[np.arange(N), j]


def test_structure_is_recognised_from_the_chain():
    assert rf.for_chain(baxter.create().chain) is not None
    assert rf.for_chain(baxter.create(arm="right").chain) is not None
    assert rf.for_chain(ur5e.create().chain) is None  # 6 joints: not this structure


def test_fk_round_trip(arm):
    robot, q, T = arm
    cf = rf.for_chain(robot.chain)
    # third and fifth joints given exactly: the branches hold the configuration's own pose
    Q, ok = cf.solve(T, q[:, 2], q[:, 4], passes=1)
    assert np.all((Q[ok] >= robot.lower - 1e-6) & (Q[ok] <= robot.upper + 1e-6))
    pe, re = _best_errors(robot.chain, Q, ok, T)
    exact = (pe < 1e-5) & (re < 1e-6)
    assert exact.mean() >= 0.78, exact.mean()  # measured 0.84; the rest mostly roots the two falsi steps
    assert np.mean(pe < 5e-3) >= 0.9, np.mean(pe < 5e-3)  # leave mm off (measured 0.94), or none found
    # the fifth joint guessed 0.3 rad off: its 1 cm offset moves the wrist point, a second pass fixes it
    off = q[:, 4] + np.random.default_rng(8).normal(0.0, 0.3, len(q))
    pe1, _ = _best_errors(robot.chain, *cf.solve(T, q[:, 2], off, passes=1), T)
    pe2, _ = _best_errors(robot.chain, *cf.solve(T, q[:, 2], off, passes=2), T)
    assert np.median(pe2) < 2e-4 < 5e-4 < np.median(pe1) < 2e-2, (np.median(pe1), np.median(pe2))


def test_seeded_solve_keeps_the_successes(arm):
    robot, q, T = arm
    pin = robot._pinocchio()
    table = robot._seeds()
    alone = []
    for t in T[:150]:  # the closed form alone (third joint at home's, 0 and the 3 nearest table seeds')
        seeds = ikn.closed_seeds(robot.chain, t, robot.home, table.nearest(t[None], 3)[0])
        alone.append(any(pin.solve(t, s)[1] for s in seeds[:3]))
    assert np.mean(alone) >= 0.93, np.mean(alone)
    got = [robot.ik(t) for t in T]  # the default path: table seeds, the closed-form sweep, restarts
    assert np.mean([r.success for r in got]) >= 0.99
    for r, t in zip(got, T):
        dp, dr = se3.pose_distance(robot.fk(r.q), t)
        assert abs(dp - r.position_error_m) < 1e-9 and abs(dr - r.rotation_error_rad) < 1e-6
        assert robot.within_limits(r.q)


def test_sweep_solves_a_target_by_two_limits_without_restarts(monkeypatch):
    """A pose with s1 and e1 within 0.06 and 0.02 rad of their limits (bench_robots_cpu seed 1, #248):
    no table seed reaches it and the random restarts did not either (HEAD: failed after ~110 ms); the
    closed form with the third joint swept over its range, branches just outside a limit clipped, does."""
    robot = baxter.create()
    q = kin.random_configurations(robot.chain, 1000, np.random.default_rng(1))[248]
    T = robot.fk(q)
    calls = []
    real = ikn.solve_many
    monkeypatch.setattr(ikn, "solve_many", lambda *a, **k: calls.append(1) or real(*a, **k))
    res = robot.ik(T)
    assert res.success and not calls
    monkeypatch.setattr(ikn, "_SWEEP", None)  # without the sweep it goes to the restarts
    robot.ik(T)
    assert calls

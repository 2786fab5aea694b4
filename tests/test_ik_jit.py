"""The compiled Levenberg-Marquardt of :mod:`tooluse.core.ik_jit` (issue 19, session 10).

Its FK and tip Jacobian (the code the solver runs) equal pinocchio's to 1e-12 over random joint
vectors, its rotation log equals :func:`se3.so3_log` (near 0 and near pi too), its batched solve
gives numpy's answers and its single-target runs pinocchio's, its answers are FK-checked, and a
process without numba takes the old path (and a process that only imports the robots does not
load numba)."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tooluse.core import robot as _robot  # noqa: F401  (core.robot before the rest: its import order)
from tooluse.core import ik_jit, se3
from tooluse.core import ik_numeric as ikn
from tooluse.core import kinematics as kin
from tooluse.plugins.robots import baxter, ur5e

numba = pytest.importorskip("numba")

_ROBOTS = {"baxter": baxter.create(), "ur5e": ur5e.create()}


def _tip_jacobian_pinocchio(arm: ikn.PinocchioArm, q: np.ndarray) -> np.ndarray:
    """Pinocchio's Jacobian of the tip point in base axes, rows (omega, v): its space Jacobian
    (at the base origin) with v moved to the tip, v_tip = v + omega x p_tip."""
    Js = arm.jacobian(q)
    p = arm.fk(q)[:3, 3]
    return np.vstack([Js[:3], Js[3:] + np.cross(Js[:3].T, p).T])


def _joints(name: str):
    r = _ROBOTS[name]
    return st.tuples(*[st.floats(float(lo), float(hi), allow_nan=False) for lo, hi in zip(r.lower, r.upper)])


@pytest.mark.parametrize("name", ["baxter", "ur5e"])
def test_fk_and_jacobian_equal_pinocchios(name):
    robot = _ROBOTS[name]
    arm = robot._pinocchio()
    jc = ikn.jit_chain(robot.chain)
    assert arm is not None and jc is not None

    @settings(max_examples=150, deadline=None, derandomize=True)
    @given(_joints(name))
    def check(q):
        q = np.array(q)
        T, J = ik_jit.fk_jacobian(jc, q)
        np.testing.assert_allclose(T, arm.fk(q), rtol=0, atol=1e-12)
        np.testing.assert_allclose(J, _tip_jacobian_pinocchio(arm, q), rtol=0, atol=1e-12)

    check()


@settings(max_examples=300, deadline=None, derandomize=True)
@given(st.tuples(*[st.floats(-1, 1)] * 3), st.one_of(st.floats(0, 1e-3), st.floats(1e-3, np.pi - 0.02),
                                                    st.floats(np.pi - 0.02, np.pi)))
def test_rotation_log_equals_so3_log(axis, angle):
    axis = np.array(axis)
    if np.linalg.norm(axis) < 1e-3:
        axis = np.array([0.0, 0.0, 1.0])
    rv = axis / np.linalg.norm(axis) * angle
    rng = np.random.default_rng(int(1e6 * angle) % 2**32)
    R = se3.so3_exp(rng.normal(size=3))
    R_t = se3.so3_exp(rv) @ R  # log(R_t R^T) = rv
    p, p_t = rng.normal(size=3), rng.normal(size=3)
    e = np.empty(6)
    ik_jit.kernels()["log_error"](R_t, p_t, R, p, e)
    np.testing.assert_allclose(e[:3], se3.so3_log(R_t @ R.T), rtol=0, atol=1e-12)
    np.testing.assert_allclose(e[3:], p_t - p, rtol=0, atol=0)


def _batch(n: int, seed: int, spread: float):
    robot = _ROBOTS["baxter"]
    rng = np.random.default_rng(seed)
    q = kin.random_configurations(robot.chain, n, rng)
    return robot, kin.fk(robot.chain, q), q + rng.normal(0.0, spread, q.shape)


def test_batched_solve_gives_numpys_answers(monkeypatch):
    robot, T, seeds = _batch(400, 3, 0.3)
    bc = ikn.batch_chain(robot.chain)
    jit = ikn.solve_batch(bc, T, seeds, max_iters=25)
    monkeypatch.setattr(ikn, "JIT", False)
    ref = ikn.solve_batch(bc, T, seeds, max_iters=25)
    # the same iterations: the same answers to rounding (a different step or stopping rule moves
    # every row that runs more than a few iterations)
    same = np.abs(jit.q - ref.q).max(axis=1) < 1e-9
    assert same.mean() >= 0.99, same.mean()
    assert abs(int(jit.success.sum()) - int(ref.success.sum())) <= 1
    assert 0.5 < jit.success.mean() < 1.0  # the seeds are far enough for some to fail
    # residuals are those of the joints returned (FK-checked)
    e_rot, e_pos = kin.pose_errors(kin.fk(robot.chain, jit.q), T)
    np.testing.assert_allclose(jit.position_error_m, np.linalg.norm(e_pos, axis=1), rtol=0, atol=1e-12)
    np.testing.assert_allclose(jit.rotation_error_rad, np.linalg.norm(e_rot, axis=1), rtol=0, atol=1e-9)
    assert np.all((jit.q >= robot.lower) & (jit.q <= robot.upper))


def test_single_runs_give_pinocchios_answers():
    """The kernel under PinocchioArm.solve's rules (done test, abandonment, damping) from the same
    seeds lands where pinocchio's loop lands."""
    robot, T, seeds = _batch(150, 4, 0.6)
    arm, jc = robot._pinocchio(), ikn.jit_chain(robot.chain)
    same, ok_jit, ok_pin = 0, 0, 0
    for t, s in zip(T, seeds):
        qj, oj = ikn._lm_seeds(arm, jc, t, s[None], s)
        qp, op = ikn._lm_seeds(arm, None, t, s[None], s)
        same += np.abs(qj - qp).max() < 1e-9
        ok_jit, ok_pin = ok_jit + oj, ok_pin + op
    assert same >= 0.98 * len(T), same
    assert abs(ok_jit - ok_pin) <= 1 and 0.3 * len(T) < ok_pin < len(T)


def test_single_solves_are_fk_checked_and_succeed():
    robot = baxter.create()
    q = kin.random_configurations(robot.chain, 300, np.random.default_rng(8))
    T = robot.fk(q)
    arm = robot._pinocchio()
    ok = 0
    for t in T:
        r = robot.ik(t)
        dp, dr = arm.residual(r.q, t)  # pinocchio's FK, not the kernel's
        assert abs(dp - r.position_error_m) < 1e-12 and abs(dr - r.rotation_error_rad) < 1e-12
        assert robot.within_limits(r.q)
        ok += r.success
    assert ok >= 0.99 * len(T), ok


_NO_NUMBA = """
import sys
sys.modules["numba"] = None  # import numba -> ImportError
import numpy as np
from tooluse.core import robot
from tooluse.core import ik_jit, ik_numeric, kinematics as kin
from tooluse.plugins.robots import baxter
r = baxter.create()
q = kin.random_configurations(r.chain, 20, np.random.default_rng(2))
T = r.fk(q)
ok = sum(r.ik(t).success for t in T[:10])
track = r.ik_track(T[10:], q[10:] + 0.05)
print(ik_jit.kernels() is None, ik_numeric.jit_chain(r.chain) is None, ok, int(track.success.sum()))
"""

_LAZY = """
import sys
from tooluse.core import robot, ik_numeric, ik_jit
from tooluse.plugins.robots import baxter
baxter.create()
print("numba" in sys.modules)
"""


def test_without_numba_the_old_path_answers():
    out = subprocess.run([sys.executable, "-c", _NO_NUMBA], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["True", "True", "10", "10"], out.stdout


def test_numba_is_imported_only_when_ik_runs():
    out = subprocess.run([sys.executable, "-c", _LAZY], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False"], out.stdout


def test_the_choice_among_360_is_the_one_without_the_kernels(monkeypatch):
    """Baxter's choice among bench_robots' 360 pushes: the same candidate and joint motion (to
    rounding) with the compiled LM as with numpy's (#171, 8.5939 rad when this was written)."""
    import sys as _sys
    from pathlib import Path

    from tooluse.core.robot import choose_candidate

    _sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    from bench_robots import GRASP, candidates

    cands = [(np.asarray(p), c) for p, c in candidates()]
    jit = choose_candidate(baxter.create(), cands, GRASP)
    monkeypatch.setattr(ikn, "JIT", False)
    ref = choose_candidate(baxter.create(), cands, GRASP)
    assert jit.index == ref.index
    assert abs(jit.total_joint_motion - ref.total_joint_motion) < 1e-9
    assert jit.fully_checked == ref.fully_checked

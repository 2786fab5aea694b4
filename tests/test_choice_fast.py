"""The candidate choice's cheaper pieces (issue 19, session 11) against what they replace, to the bit:
the angle wrap against numpy's remainder, the closed forms against ``tests/choice_reference.py``, the
reach-sphere test without the flange targets against the test on them, and the label codes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import choice_reference as ref
from tooluse.core import execution as ex
from tooluse.core import ik
from tooluse.core import kinematics as kin
from tooluse.core import se3
from tooluse.core.errors import DocumentError
from tooluse.plugins.robots import baxter, ur5e, youbot

EDGES = np.array([-3 * np.pi, np.nextafter(-3 * np.pi, 0), -np.pi, np.nextafter(-np.pi, 0),
                  np.nextafter(-np.pi, -9), -0.0, 0.0, 5e-324, np.pi, np.nextafter(np.pi, 0),
                  np.nextafter(np.pi, 9), np.nextafter(3 * np.pi, 0), 3 * np.pi])


def _bits(x: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(x, dtype=float).view(np.int64)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**31 - 1), st.sampled_from([1.0, 3.0, 3.2, 8.0]))
def test_wrap_is_numpys_remainder_to_the_bit(seed, spread):
    """Inside [-3 pi, 3 pi) the fast path; past it (spread > 3) and with NaN the remainder itself."""
    a = np.random.default_rng(seed).uniform(-spread * np.pi, spread * np.pi, 500)
    a = np.concatenate([a, EDGES])
    assert a.size >= ik._WRAP_FAST_MIN  # the comparisons, not the remainder
    assert np.array_equal(_bits(ik._wrap(a)), _bits(ref._wrap(a)))
    assert np.array_equal(_bits(ik._wrap(a[:9])), _bits(ref._wrap(a[:9])))  # a few: the remainder
    a[3] = np.nan
    assert np.array_equal(ik._wrap(a), ref._wrap(a), equal_nan=True)


def test_sin_odd_cos_even_atan2_odd_to_the_bit():
    """What the closed forms rely on to take sin, cos and atan2 once for both signs of an angle."""
    x = np.concatenate([np.random.default_rng(0).uniform(-7, 7, 200_000), EDGES])
    y = np.random.default_rng(1).uniform(-3, 3, x.size)
    assert np.array_equal(_bits(np.sin(-x)), _bits(-np.sin(x)))
    assert np.array_equal(_bits(np.cos(-x)), _bits(np.cos(x)))
    assert np.array_equal(_bits(np.arctan2(-x, y)), _bits(-np.arctan2(x, y)))


@pytest.mark.parametrize("make, reference", [(ur5e.create, ref.ur_branches), (youbot.create, ref.ypr_branches)])
def test_the_closed_forms_equal_the_reference_to_the_bit(make, reference):
    robot = make()
    rng = np.random.default_rng(5)
    q = kin.random_configurations(robot.chain, 3000, rng)
    T = robot.fk(q)
    T[::7, :3, 3] *= 3.0  # out of reach: branches missing
    T[1::11, :3, :3] = T[1::11, :3, :3] @ se3.so3_exp([0.3, -0.2, 0.1])  # off the youBot's plane
    for q_ref in (None, q):
        got, want = robot.analytic.branches(T, q_ref), reference(robot.analytic, T, q_ref)
        assert np.array_equal(_bits(got[0]), _bits(want[0])) and np.array_equal(got[1], want[1])


@pytest.fixture(scope="module")
def batch():
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
    from bench_robots import GRASP, candidates

    return ex._flange_targets_many(baxter.create(), [(np.asarray(p), c) for p, c in candidates()[::4]], GRASP)


def test_outside_is_the_test_on_the_targets(batch):
    """Radii at the poses' own distances (where only the targets' matrices can decide), between them
    and past them."""
    rows = np.flatnonzero(batch.code == ex._FUNCTIONAL)
    centre = np.array([0.05, -0.1, 0.2])
    d = se3.norms(batch.targets(rows)[:, :3, 3] - centre)
    radii = [*d[::97], *np.nextafter(d[::131], 0), *np.nextafter(d[::131], 9), d.min() / 2, d.max() * 2,
             float(np.median(d))]
    for r in radii:
        assert np.array_equal(ex._outside(batch, rows, centre, r), d > r)


def test_outside_is_decided_by_the_targets_near_the_sphere(batch, monkeypatch):
    """Without the fallback (no margin) a radius at a pose's distance can go the other way; the
    margin exists for that. A check that the fallback runs, not that the estimate is wrong."""
    rows = np.flatnonzero(batch.code == ex._FUNCTIONAL)
    calls = []
    real = ex._Batch.targets
    monkeypatch.setattr(ex._Batch, "targets", lambda self, r: calls.append(len(r)) or real(self, r))
    d = se3.norms(real(batch, rows)[:, :3, 3])
    ex._outside(batch, rows, np.zeros(3), float(d[10]))
    assert calls and calls[0] >= 1  # the pose at the radius went to its matrix


def test_label_codes_share_equal_lists_and_check_each_distinct_one():
    a = ["preparation", "contact", "functional", "finishing"]
    codes = ex._label_array([a, list(a), tuple(a), a, ["functional"] * 2])
    assert codes.tolist() == [0, 1, 2, 3] * 4 + [2, 2]
    with pytest.raises(DocumentError, match="unknown labels \\['functionl'\\]"):
        ex._label_array([a, ["preparation", "contact", "functionl", "finishing"]])
    with pytest.raises(DocumentError, match="unknown labels"):
        ex._label_array([np.array(a), np.array(["x"] * 4)])

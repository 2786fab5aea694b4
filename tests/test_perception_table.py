"""Objects on the table from perception: a near-symmetric one (a generated mug in a random frame)
is not seen with its handle turned or upside down (the free-space check over its turns, issue 14)."""

from __future__ import annotations

import numpy as np
import pytest

from tooluse.core import se3
from tooluse.core.sim import World
from tooluse.plugins.perception import _objects as O
from tooluse.plugins.perception import _registration as R
from tooluse.plugins.perception.rgbd import RgbdPerception
from tooluse.plugins.tasks.substitutes.generate import make

#: the functional angle a perceived mug must be within (upright axis and handle side)
TOL_DEG = 5.0


def mug_placement(k: int, rest: int | None = None):
    """Placement ``k`` of the 12: mug ``k % 4`` (generated, random frame), upright for ``k % 3 < 2``
    else upside down (its two most probable resting poses; or resting pose ``rest``: 2 and 3 lie on
    the side), at a random yaw and table position."""
    mug = make("stir", "manipulandum", "mug", seed=k % 4, random_frame=True)
    rests = O.stable_poses(mug.mesh(), 4)
    rest = (0 if k % 3 < 2 else 1) if rest is None else rest
    T_world_obj = O.random_placement(np.random.default_rng([k, 14]), mug.mesh(), [rests[rest]])
    return mug, T_world_obj


def functional_error_deg(mug, T_est: np.ndarray, T_true: np.ndarray) -> tuple[float, float]:
    """(upright axis, handle side) errors in degrees of a mug's estimate."""
    R_obj_conv = se3.inv(mug.T_conv_obj)[:3, :3]
    return tuple(float(np.degrees(O.direction_error(T_est, T_true, R_obj_conv @ d)))
                 for d in (np.array([0.0, 0.0, 1.0]), mug.truth["handle"]))


def perceive(k: int, free_space: bool = True, rest: int | None = None) -> tuple[float, float]:
    """The functional errors (degrees) of the rgbd estimate of :func:`mug_placement` ``k``."""
    mug, T = mug_placement(k, rest)
    with World(kinematic=True) as w:
        w.add_table()
        w.add_mesh("mug", mug.mesh(), T, mass=0.0)
        est = RgbdPerception(seed=k, table_free_space=free_space).estimate_object_pose(w, "mug", mug.mesh())
    return functional_error_deg(mug, est.T_world_obj, T)


def test_the_placements_are_upright_and_upside_down_in_a_random_frame():
    for k in (0, 2):
        mug, T = mug_placement(k)
        assert not np.allclose(mug.T_conv_obj, np.eye(4))
        up = (T @ se3.inv(mug.T_conv_obj))[:3, 2]
        assert up[2] == pytest.approx(1.0 if k == 0 else -1.0, abs=1e-6)


def test_the_mugs_axis_of_nearest_symmetry_is_its_cups_axis():
    mug = make("stir", "manipulandum", "mug", seed=0, random_frame=True)
    model = R.prepare_model(mug.mesh())
    d, q, res = R.near_symmetry_axis(model)
    T_obj_conv = se3.inv(mug.T_conv_obj)
    axis, on_axis = T_obj_conv[:3, 2], T_obj_conv[:3, 3]
    assert np.degrees(np.arccos(abs(d @ axis))) < 1.0
    assert np.linalg.norm(np.cross(q - on_axis, axis)) < 0.001  # the line through the cup's centre
    assert res < 0.004  # only the handle is off


def test_a_mug_seen_with_its_handle_turned_is_turned_back_by_free_space():
    # placement 0 without the check: the handle 112 degrees off (the fit scores alike either way)
    off = perceive(0, free_space=False)
    assert max(off) > 30.0, off
    on = perceive(0)
    assert max(on) < TOL_DEG, on


@pytest.mark.slow
def test_a_generated_mug_on_the_table_is_perceived_within_5_degrees():
    # benchmarks/bench_perception.py --mug 12 prints the same placements with and without the check
    # (without: 7 of 12 beyond 5 degrees, five of them 30-123)
    errs = [max(perceive(k)) for k in range(12)]
    assert max(errs) < TOL_DEG, errs

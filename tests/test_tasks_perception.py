"""The tasks at ``--realism paper``: what the rgbd cameras can and cannot perceive of screw, stir and
write, and a trial perception fails on reads "not perceived", not "unreachable"."""

from __future__ import annotations

import numpy as np
import pytest

from tooluse.core import evaluation as E
from tooluse.core import se3
from tooluse.core.plugins import get_plugin_manager
from tooluse.core.tristar import learn_skill
from tooluse.plugins.robots import ur5e
from tooluse.plugins.tasks.screw import TASK as SCREW
from tooluse.plugins.tasks.stir import TASK as STIR
from tooluse.plugins.tasks.write import PEN, TASK as WRITE


def _rgbd():
    return get_plugin_manager().get("perception", "rgbd")


def test_the_screw_is_below_the_cameras_resolution_and_its_trial_reads_not_perceived():
    # the 8 mm head is about 2 x 2 pixels of the 424 x 240 depth image at 0.9 m; the slot (1.2 mm) is
    # far below one: the paper, too, ran screw-driving only in simulation with perfect perception
    run = E.evaluate_task(SCREW, ur5e.create(), learn_skill(SCREW.demonstrate(20, 0)), trials=1, seed=0,
                          perception=_rgbd())
    t = run.trials[0]
    assert t.reason.startswith("not perceived: screw not found: no camera sees enough of it"), t.reason
    assert not t.result.success and t.not_perceived
    s = run.summary()
    assert s["not_perceived"] == 1 and s["unreachable"] == 0


def test_a_pen_fit_flipped_end_over_end_is_turned_back_by_the_offered_grasps():
    mesh = PEN.mesh()
    grasps = WRITE.grasps()
    true = grasps[1]
    c = np.asarray(mesh.bounds).mean(axis=0)
    R = np.diag([1.0, -1.0, -1.0])  # half a turn about the pen's short x axis, through its middle
    flipped = true @ se3.transform_from(R, c - R @ c)
    assert np.linalg.norm(flipped[:3, 3] - true[:3, 3]) > 0.1  # what the cameras' fit gave (111 mm off)
    T, was = E.unflip_by_grasps(flipped, mesh, grasps)
    assert was and np.allclose(T, true, atol=1e-9)
    # a fit already held as offered stays as the cameras gave it, a little off included
    near = true @ se3.transform_from(np.eye(3), [0.002, 0.0, 0.004])
    T, was = E.unflip_by_grasps(near, mesh, grasps)
    assert not was and np.allclose(T, near)
    # no model or no grasps: nothing to decide by
    assert E.unflip_by_grasps(flipped, None, grasps)[1] is False


@pytest.mark.parametrize("order", [(0, 1, 2), (0, 2, 1)])
def test_the_unflip_of_a_round_pen_does_not_depend_on_the_order_the_svd_gives_its_equal_short_axes(monkeypatch, order):
    """The pen's two short spreads are equal (a round barrel), so any pair across its long axis is
    principal and LAPACK builds differ in the pair they return: the answer must not."""
    mesh = PEN.mesh()
    grasps = WRITE.grasps()
    true = grasps[1]
    c = np.asarray(mesh.bounds).mean(axis=0)
    R = np.diag([1.0, -1.0, -1.0])
    flipped = true @ se3.transform_from(R, c - R @ c)
    svd = np.linalg.svd

    def reordered(a, *args, **kw):
        u, s, vt = svd(a, *args, **kw)
        return u[:, list(order)], s[list(order)], vt[list(order)]

    monkeypatch.setattr(np.linalg, "svd", reordered)
    T, was = E.unflip_by_grasps(flipped, mesh, grasps)
    assert was and np.allclose(T, true, atol=1e-9)
    assert E.unflip_by_grasps(flipped, mesh, [])[1] is False


def _perceive(task, i):
    robot = ur5e.create()
    cfg = task.sample_config(E.trial_rng(0, task.name, i), robot.workspace)
    return E.perceive_trial(task, robot, cfg, task.grasps()[i % 3], _rgbd())[2]


@pytest.mark.slow
def test_the_clipboard_and_the_pen_are_perceived():
    # a bare 2 mm sheet lies within the depth noise of the table (measured: "sheet not found", 0/6);
    # the clipboard's clip also fixes its yaw
    for i in (0, 1):
        rec = _perceive(WRITE, i)
        assert rec["manipulandum_error_mm"] < 4.0 and rec["manipulandum_error_deg"] < 1.0, rec
        assert rec["grasp_error_mm"] < 10.0 and rec["grasp_error_deg"] < 5.0, rec  # not flipped (111 mm)


@pytest.mark.slow
def test_the_bowl_is_perceived_from_its_model():
    rec = _perceive(STIR, 0)
    assert rec["manipulandum_error_mm"] < 4.0 and rec["manipulandum_tilt_error_deg"] < 5.0, rec
    assert rec["manipulandum_symmetries"] >= 40  # a solid of revolution: its yaw is no error

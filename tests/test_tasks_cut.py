"""The cut task plugin: demonstrations, what TRI-STAR learns from them, the evaluator, one run."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tooluse.core import evaluation as ev
from tooluse.core import se3
from tooluse.core.documents import Demonstrations, loads_document
from tooluse.core.interfaces import Task
from tooluse.core.plugins import get_plugin_manager
from tooluse.core.robot import execute_trajectory
from tooluse.core.tristar import apply_skill, learn_skill
from tooluse.plugins.tasks import cut as C


@pytest.fixture(scope="module")
def demos() -> Demonstrations:
    return C.TASK.demonstrate(20, seed=0)


@pytest.fixture(scope="module")
def skill(demos):
    return learn_skill(demos)


@pytest.fixture(scope="module")
def ur5e():
    return get_plugin_manager().get("robots", "ur5e").create()


def test_plugin_found_and_satisfies_protocol():
    task = get_plugin_manager().get("tasks", "cut")
    assert isinstance(task, Task)
    assert len(task.grasps()) >= 3 and task.higher_is_better


def test_demonstrations_validate_against_the_schema(demos):
    doc = loads_document(json.dumps(demos.model_dump(mode="json")), Demonstrations)
    assert doc.format == "tooluse.demonstrations/1" and doc.task == "cut"
    assert len(doc.demonstrations) == 20
    for d in doc.demonstrations:  # the putty does not move
        assert se3.pose_distance(d.manipulandum_start.matrix(), d.manipulandum_goal.matrix())[0] < 0.006
    assert C.TASK.demonstrate(20, seed=0) == demos


def test_learned_as_non_pose_based_with_two_sides(skill):
    assert skill.task_type == "non_pose_based"
    assert skill.contact.kind == "discrete" and len(skill.contact.angles) == 2
    assert abs(abs(skill.contact.angles[1] - skill.contact.angles[0]) - np.pi) < np.deg2rad(2.0)
    # the rocking cut is three screws (in at the tilt, down at the tilt, rocked level); the stop-23
    # straight slice was one
    assert len(skill.trajectory.functional) == len(C.ROCK) - 1 == 3


def test_cut_mask_geometry():
    """The ideal slice reaches every point; the same slice 2 mm off the line or only 0.5 mm deep none
    (the geometric half of the metric; the material decides whether the edge got there)."""
    fs = se3.inv(C.contact_pose(1))
    down = C.PUTTY[2] - C.CLEARANCE_M
    path = np.array([fs @ C.Tr(-C.DRAW_M * t, 0, down * t) for t in np.linspace(0, 1, 200)])
    ys = C.line_points()
    assert C.cut_mask(path, ys)[0].all()
    assert not C.cut_mask(C.Tr(0.002, 0, 0) @ path, ys)[0].any()
    shallow = np.array([fs @ C.Tr(-C.DRAW_M * t, 0, 0.0005 * t) for t in np.linspace(0, 1, 200)])
    assert not C.cut_mask(shallow, ys)[0].any()
    # the taught rocking cut's edge keys, screw-interpolated, reach the whole line 1 mm deep (and from the top)
    keys = C.TASK.keyframes(np.eye(4), 1)[1:-1]
    rock = np.concatenate([se3.interpolate_poses(a, b, 0.001, np.deg2rad(0.5)) for a, b in zip(keys[:-1], keys[1:])])
    assert C.cut_mask(rock, ys)[0].all()
    # where the edge is over the block it stays 1 mm above the table (at the keys; between them the screw
    # dips about 0.1 mm lower); beyond the line's heel end the tilted blade's heel dips under the table's top
    # at most 1 mm (the teaching noise)
    u = np.linspace(0.0, 1.0, 241)
    edge = C.EDGE[0][None] + u[:, None] * (C.EDGE[1] - C.EDGE[0])[None]
    P = np.einsum("nij,mj->nmi", rock[:, :3, :3], edge) + rock[:, None, :3, 3]
    over = np.abs(P[..., 1]) <= C.PUTTY[1] / 2
    z = P[..., 2] + C.PUTTY[2] / 2  # above the table's top
    assert z[over].min() > C.CLEARANCE_M - 0.0002 and z.min() > -0.001


def _run(task, robot, cfg, poses, comps, grasp):
    rep = execute_trajectory(robot, list(poses), comps, grasp)
    assert not rep.aborted, rep.reason
    mask = rep.executed
    labels = [c for c, e in zip(comps, mask) if e]
    return ev.run_trajectory(task, robot, cfg, grasp, rep.joints, labels, np.asarray(poses)[mask], rep)


@pytest.mark.slow
def test_evaluator_fails_wrong_cuts(skill, ur5e):
    """The right trajectory turned 30 degrees about the vertical through the line's middle (the
    blade crosses the line aslant; sliding, the crossing sweeps part of it), one 28.5 mm higher (it only
    scratches the top, less than 1 mm deep) and one 27 mm higher (2 mm deep: the top layer, one piece)."""
    cfg = C.TASK.sample_config(np.random.default_rng(2), ur5e.workspace)
    T0 = cfg.manipulandum_start.matrix()
    cand = apply_skill(skill, cfg).candidates[0]
    grasp = C.TASK.training_grasp()
    good = _run(C.TASK, ur5e, cfg, cand.poses, cand.components, grasp)
    assert good.success and good.value > 98.0 and good.details["two_pieces"] == 1.0, good
    centre = T0 @ C.Tr(0, 0, C.PUTTY[2] / 2)
    turned = centre @ C.Rz(np.deg2rad(30)) @ se3.inv(centre) @ cand.poses
    bad = _run(C.TASK, ur5e, cfg, turned, cand.components, grasp)
    # the slanted blade crosses the band of cells aslant and is stopped by the uncut ends: it
    # cuts part of the line (about half) but leaves the putty in one piece
    assert not bad.success and bad.value < C.SUCCESS_PCT and bad.details["two_pieces"] == 0.0, bad
    assert bad.details["separated_pct"] < 50.0, bad
    # 28.5 mm higher the edge ends 0.5 mm under the top face: under the metric's 1 mm
    high = C.Tr(0, 0, 0.0285) @ cand.poses
    shallow = _run(C.TASK, ur5e, cfg, high, cand.components, grasp)
    assert not shallow.success and shallow.value < 5.0, shallow
    # 27 mm higher it ends 2 mm deep: since the rocking cut parts the top layer a few cells at a time, the line
    # is cut 1 mm deep (the metric's 100 %), but the putty stays in one piece and the trial fails
    top = _run(C.TASK, ur5e, cfg, C.Tr(0, 0, 0.027) @ cand.poses, cand.components, grasp)
    assert not top.success and top.details["two_pieces"] == 0.0 and top.details["separated_pct"] < 20.0, top


class _FlatKnife(C.Cut):
    """The knife with its blade turned 90 degrees about its own axis: the side face meets the putty."""

    tool_model = C.ToolModel("knife_flat", (
        C.KNIFE.parts[0],
        C.Part("box", (C.BLADE[0], C.BLADE[2], C.BLADE[1]), C.KNIFE.parts[1].T_body_part, (0.8, 0.8, 0.85, 1.0)),
    ), mass=C.KNIFE.mass, friction=C.KNIFE.friction)


class _SpineFirst(C.Cut):
    """The knife turned over about its blade's axis: the spine leads and the edge faces up
    (the blade is a symmetric box, so only the edge's side changes)."""

    edge = (C.EDGE[0] * [1, 1, 0], C.EDGE[1] * [1, 1, 0])
    edge_outward = np.array([0.0, 0.0, -1.0])


@pytest.mark.parametrize("variant", [_FlatKnife, _SpineFirst])
def test_a_blade_presented_flat_or_spine_first_does_not_cut(variant, ur5e):
    """The demonstrator's own motion with the blade presented flat, or spine first: the putty
    resists (the arm feels it) and at most 10 % of the line is cut; it stays in one piece."""
    cfg = C.TASK.sample_config(np.random.default_rng(7), ur5e.workspace)
    T = cfg.manipulandum_start.matrix()
    poses, labels = _taught(C.TASK.keyframes(T, C.natural_side(T)), 1)
    r = _run(variant(), ur5e, cfg, poses, labels, C.TASK.training_grasp())
    assert not r.success and r.value <= 10.0 and r.details["two_pieces"] == 0.0, r
    assert r.details["cells_separated"] == 0.0 and r.details["peak_other_force_N"] > 5.0, r


def test_material_parts_only_along_a_whole_section():
    """Pieces of the cell block: a kerf through every row and layer parts it, one cell left joins it."""
    lay = C._putty.PuttyLayout(C.PUTTY)
    sep = np.zeros(len(lay.centres), bool)
    assert C._putty.pieces(lay, sep) == 1 and not C._putty.ends_apart(lay, sep)
    col0 = lay.index[:, 0] == 0
    sep[col0] = True
    assert C._putty.ends_apart(lay, sep) and C._putty.pieces(lay, sep) == 2
    sep[np.flatnonzero(col0)[7]] = False  # one bond left under the line
    assert not C._putty.ends_apart(lay, sep) and lay.section(sep).mean() < 1.0


def test_end_to_end_ur5e_method_cuts_in_two(skill, ur5e):
    """Two method trials on the UR5e (two different grasps), the tool held by the gripper's friction (the
    2F-85's 0.94 N m about its closing axis) and the whole material model: the rocking cut parts the
    putty, cuts the whole line, leaves the block in place, at a small slice/push ratio (the push felt)."""
    m = ev.evaluate_task(C.TASK, ur5e, skill, trials=2, seed=0, condition="method")
    assert all(t.result.success and t.result.value >= 98.0 for t in m.trials), [t.result for t in m.trials]
    assert all(t.result.details["slice_push_ratio"] < 0.7 for t in m.trials), [t.result for t in m.trials]
    assert all(t.result.details["peak_along_force_N"] > 1.0 for t in m.trials), [t.result for t in m.trials]


def test_end_to_end_ur5e_welded_method_parts_the_putty_and_baseline_does_not(skill, demos, ur5e):
    """The tool welded to the flange (``gripper=None``), the whole material model: the method's two trials
    part the putty along the whole line; the paper baseline, with the gripper, cuts under half the line.
    (Welded, the rigid hold drives the edge harder, 48-58 N against about 30 N in the 2F-85, and the block
    moves 2-6 mm: 5 of 6 trials are successes on seeds 0-1, so the move is not asserted here; the 2F-85's
    test above asks for the success.)"""
    b = ev.evaluate_task(C.TASK, ur5e, skill, trials=2, seed=0, condition="baseline", demos=demos)
    assert np.mean([t.result.value if t.result.reachable else 0.0 for t in b.trials]) < 50.0
    m = ev.evaluate_task(C.TASK, ur5e, skill, trials=2, seed=0, condition="method", gripper=None)
    assert all(t.result.details["two_pieces"] == 1.0 and t.result.value >= 98.0 for t in m.trials), [t.result for t in m.trials]


def test_the_cutting_resistance_falls_with_the_slice_push_ratio(monkeypatch):
    """R / (1 + xi^2) per metre: the pure press's 800 N/m at xi = 0, half at xi = 1, capped at XI_MAX;
    the old rule (slice ratio ignored) keeps 800 N/m at any xi."""
    P = C._putty
    assert P.cutting_resistance(0.0) == P.CUT_RESISTANCE_N_PER_M == 800.0
    assert P.cutting_resistance(1.0) == pytest.approx(400.0)
    xi = C.DRAW_M / (C.PUTTY[2] - C.CLEARANCE_M)  # the taught slice's: 4 cm drawn over 29 mm down
    assert P.cutting_resistance(xi) == pytest.approx(800.0 / (1 + xi * xi)) and 250.0 < P.cutting_resistance(xi) < 300.0
    assert P.cutting_resistance(100.0) == pytest.approx(800.0 / (1 + P.XI_MAX ** 2))
    monkeypatch.setattr(P, "SLICE_RULE", False)
    assert P.cutting_resistance(xi) == 800.0


def test_the_slice_push_ratio_of_an_edge_track():
    """The ratio is the edge's last 4 mm of travel: the taught slice's, 0 for a press, XI_MAX for a draw
    that does not advance; a stalled edge's creep does not change it; an edge moving out is not credited."""
    P = C._putty
    u, out = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0])  # along the edge; into the putty (down)
    down = C.PUTTY[2] - C.CLEARANCE_M
    slice_ = [np.array([-C.DRAW_M * t, 0.0, -down * t]) for t in np.linspace(0, 1, 200)]
    assert P.slice_push_ratio(slice_, u, out) == pytest.approx(C.DRAW_M / down)
    assert P.slice_push_ratio(slice_[::-1], u, out) == P.XI_MAX  # drawn out of the kerf: no advance
    press = [np.array([0.0, 0.0, -0.0004 * k]) for k in range(40)]
    assert P.slice_push_ratio(press, u, out) == 0.0
    assert P.slice_push_ratio([np.array([0.0004 * k, 0.0, 0.0]) for k in range(40)], u, out) == P.XI_MAX
    creep = press + [press[-1] + [0.00001 * k, 0.0, 0.0] for k in range(1, 60)]  # stalled, 0.6 mm of creep
    assert P.slice_push_ratio(creep, u, out) < 0.2


def _press_and_slice(ur5e, seed):
    """The stop-23 demonstrator's noise-free straight slice (``cut.SLICE``) and the same path as a pure press
    (no draw), in the 2F-85."""
    cfg = C.TASK.sample_config(np.random.default_rng(seed), ur5e.workspace)
    T = cfg.manipulandum_start.matrix()
    out = {}
    for name, draw in (("slice", C.DRAW_M), ("press", 0.0)):
        keys = C.TASK.keyframes(T, C.natural_side(T), C.SLICE) if draw else _press_keyframes(T, C.natural_side(T))
        poses, labels = _taught(keys, 1)
        out[name] = _run(C.TASK, ur5e, cfg, poses, labels, C.TASK.training_grasp())
    return out


def _press_keyframes(T_putty, side):
    """The taught keyframes without the draw: straight down to 1 mm above the table."""
    fs = T_putty @ se3.inv(C.contact_pose(side))
    down = C.PUTTY[2] - C.CLEARANCE_M
    end = fs @ C.Tr(0.0, 0.0, down)
    return [C.Tr(0, 0, 0.06) @ fs, fs, fs @ C.Tr(0.0, 0.0, down / 2), end, C.Tr(0, 0, 0.10) @ end]


def test_a_level_press_or_slice_in_the_2f85_does_not_cut_in_two(ur5e):
    """The controls of the rocking cut, in the 2F-85: a level edge pressed straight down asks the pure
    press's 800 N/m on the whole line at once, the knife turns in the hand and the putty stays in one
    piece; the stop-23 straight slice separates its cells at about its slice/push ratio (1.4), the arm
    feels the draw (the along-edge resistance, several newtons), and the knife turns or the block is
    dragged: no success either."""
    r = _press_and_slice(ur5e, 7)
    press, slice_ = r["press"], r["slice"]
    assert not press.success and press.details["two_pieces"] == 0.0, press
    assert press.details["slice_push_ratio"] < 0.2 and press.details["grasp_slip_deg"] > 2.0, press
    assert 1.0 < slice_.details["slice_push_ratio"] < 3.0, slice_
    assert slice_.details["peak_along_force_N"] > 5.0, slice_
    assert not slice_.success, slice_


@pytest.mark.parametrize("name", ["ur5e", "baxter", "youbot"])
def test_sampled_configs_put_the_handle_in_the_workspace(name):
    ws = get_plugin_manager().get("robots", name).create().workspace
    rng = np.random.default_rng(5)
    for _ in range(20):
        T = C.TASK.sample_config(rng, ws).manipulandum_start.matrix()
        handle = (T @ se3.inv(C.contact_pose(C.natural_side(T))))[:3, 3]
        assert ws.contains([handle[0], handle[1], ws.lower[2]])


def _taught(keys, fs_index):
    """Dense poses and labels of noise-free taught keyframes whose functional part starts at
    keyframe ``fs_index``: preparation up to the keyframe before it, contact into it."""
    poses, labels = [keys[0]], ["preparation"]
    for i, (a, b) in enumerate(zip(keys[:-1], keys[1:])):
        seg = se3.interpolate_poses(a, b, 0.009, np.deg2rad(4.5), include_start=False)
        if i + 1 < fs_index:
            lab = "preparation"
        elif i + 1 == fs_index:
            lab = "contact" if fs_index > 1 else "preparation"
        else:
            lab = "finishing" if i + 1 == len(keys) - 1 else "functional"
        poses += seg
        labels += [lab] * (len(seg) - 1) + ["functional" if i + 1 == fs_index else lab]
    return np.array(poses), labels


@pytest.mark.slow
def test_taught_motion_cuts_the_putty(ur5e):
    """The demonstrator's noise-free motion, run by the UR5e with the training grasp, does the task."""
    cfg = C.TASK.sample_config(np.random.default_rng(7), ur5e.workspace)
    T = cfg.manipulandum_start.matrix()
    poses, labels = _taught(C.TASK.keyframes(T, C.natural_side(T)), 1)
    r = _run(C.TASK, ur5e, cfg, poses, labels, C.TASK.training_grasp())
    assert r.success and r.value == 100.0 and r.details["separated_pct"] == 100.0, r
    # the arm pushed through the resistance: the rocking edge loads a few cells at a time (the level slice
    # of stop 23 loaded the whole line, 8 cells: 32 N), at least two cells' pure press here
    assert r.details["peak_edge_force_N"] > 2 * C._putty.CELL_STRENGTH_N


@pytest.mark.slow
def test_ten_trials_ur5e_meet_the_target(skill):
    """The issue's figure: at least 98 % of the line cut on average over 10 UR5e trials (seed 0)."""
    m = ev.evaluate_task(C.TASK, get_plugin_manager().get("robots", "ur5e").create(), skill, trials=10, seed=0)
    assert m.summary()["mean"] >= 98.0 and m.summary()["unreachable"] == 0

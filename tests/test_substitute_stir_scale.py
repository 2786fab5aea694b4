"""Star 2's stir in a substitute container: scaled by the cavity, about its axis, the tool above its floor.

The paper scales a non-pose-based skill by the ratio of the manipulanda's longest sides. A mug's handle
is part of its longest side but not of what is stirred; these tests give a mug whose cavity is the
source bowl's and whose handle makes its box 10 % longer, and a whisk that reaches further past its
contact area than the source spatula does. They measure the planned path (applied, never the library's own
helpers) against the substitute's inside as :func:`tooluse.core.substitution.container` measures it.
"""

from __future__ import annotations

import numpy as np
import pytest

from tooluse.core.documents import Pose, TaskConfig, TaskParams
from tooluse.core.substitution import container, skill as skill_mod
from tooluse.core.substitution.skill import substitute_skill
from tooluse.core.tristar import apply_skill, learn_skill
from tooluse.plugins.tasks import stir
from tooluse.plugins.tasks.substitutes import held_points, source_meshes
from tooluse.plugins.tasks.substitutes.generate import build, make


@pytest.fixture(scope="module")
def skill():
    """The stir learned from the task plugin's own demonstrations (its spatula and bowl: ``source_meshes``)."""
    return learn_skill(stir.TASK.demonstrate(12, seed=0))


def _functional(sk) -> np.ndarray:
    """(N, 4, 4) ``T_man_tool`` of the first candidate's functional part, the manipulandum at the origin."""
    eye = Pose.from_matrix(np.eye(4))
    c = apply_skill(sk, TaskConfig(manipulandum_start=eye, manipulandum_goal=eye, params=TaskParams(circles=1))).candidates[0]
    return c.poses[c.functional_slice()]


def _circle(poses: np.ndarray, tip: np.ndarray, centre: np.ndarray) -> tuple[float, float]:
    """The tip's mean distance from the axis at ``centre`` (2,) and the centre of the circle fitted to it."""
    P = poses[:, :3, :3] @ tip + poses[:, :3, 3]
    r = np.hypot(*(P[:, :2] - centre).T)
    fit = np.linalg.lstsq(np.c_[2 * P[:, :2], np.ones(len(P))], (P[:, :2] ** 2).sum(axis=1), rcond=None)[0]
    return float(r.mean()), float(np.linalg.norm(fit[:2] - centre))


def _mug():
    """A mug whose cavity is the source bowl's (5.5 cm inner radius) with a 3 cm handle: its minimum box's
    longest side is about 10 % longer than the bowl's (the old rule's scale 1.10)."""
    p = {"inner": stir.BOWL_R_IN, "height": 0.07, "wall": 0.005, "reach": 0.03, "grip_w": 0.012, "grip_t": 0.008}
    man = build("stir", "manipulandum", "mug", p, "test-mug")
    assert np.allclose(man.T_conv_obj, np.eye(4))
    return man


def test_a_mugs_handle_does_not_scale_the_stir(skill, monkeypatch):
    st_mesh, sm_mesh = source_meshes("stir")
    mug = _mug().mesh()
    box, src_box = container(mug), container(sm_mesh)
    tip = np.array([0.0, 0.0, stir.TIP_Z])
    r_src, _ = _circle(_functional(skill), tip, src_box.centre)
    res = substitute_skill(skill, st_mesh, st_mesh, sm_mesh, mug, "spatula", "mug", seed=0)
    r, off = _circle(_functional(res.skill), tip, box.centre)
    ratio = box.inner_radius() / src_box.inner_radius()
    assert abs(ratio - 1.0) < 0.03  # the same cavity
    # the circle keeps the source's radius in the same cavity, about the cavity's axis (not the mug's box centre)
    assert abs(r / r_src - ratio) < 0.05, (r, r_src, res.functional_scale)
    assert off < 0.003, off
    # the paper's rule read as written: the handle widens the stir by its share of the longest side
    monkeypatch.setattr(skill_mod, "SCALE_RULE", "longest")
    old = substitute_skill(skill, st_mesh, st_mesh, sm_mesh, mug, "spatula", "mug", seed=0)
    assert old.functional_scale > 1.07, old.functional_scale


def test_a_tool_reaching_further_than_the_source_keeps_its_clearance_above_the_floor(skill):
    st_mesh, sm_mesh = source_meshes("stir")
    whisk = make("stir", "tool", "whisk", 2)  # aligned with its tip 1.7 cm past the spatula's
    floor = container(sm_mesh).floor
    V = np.asarray(whisk.mesh().vertices)

    def lowest(res) -> float:
        return min(float((V @ T[2, :3] + T[2, 3]).min()) for T in _functional(res.skill)) - floor

    src_gap = min(float((st_mesh.vertices @ T[2, :3] + T[2, 3]).min()) for T in _functional(skill)) - floor
    res = substitute_skill(skill, st_mesh, whisk.mesh(), sm_mesh, sm_mesh, whisk.name, "bowl", seed=0,
                           held=held_points("stir", whisk))
    assert 0.0 < lowest(res) and abs(lowest(res) - src_gap) < 0.0015, (lowest(res), src_gap)
    # the tip the evaluator follows stays above the floor's 2 mm tolerance
    tip = whisk.to_obj(whisk.truth["tip"])[0]
    z_tip = min(float(T[2, :3] @ tip + T[2, 3]) for T in _functional(res.skill))
    assert z_tip > floor, (z_tip, floor)


def test_old_rules_fail_these_checks(skill, monkeypatch):
    """The checks above can fail: with the rule before (``SCALE_RULE = "longest"``: the longest sides, the
    manipulandum's alignment as found, no clearance) the mug's stir is 10 % too wide and the whisk reaches
    below the source's clearance."""
    monkeypatch.setattr(skill_mod, "SCALE_RULE", "longest")
    st_mesh, sm_mesh = source_meshes("stir")
    mug = _mug().mesh()
    box, src_box = container(mug), container(sm_mesh)
    tip = np.array([0.0, 0.0, stir.TIP_Z])
    r_src, _ = _circle(_functional(skill), tip, src_box.centre)
    res = substitute_skill(skill, st_mesh, st_mesh, sm_mesh, mug, "spatula", "mug", seed=0)
    r, _ = _circle(_functional(res.skill), tip, box.centre)
    assert r / r_src > 1.07, r / r_src
    whisk = make("stir", "tool", "whisk", 2)  # aligned with its tip 1.7 cm past the spatula's
    res = substitute_skill(skill, st_mesh, whisk.mesh(), sm_mesh, sm_mesh, whisk.name, "bowl", seed=0,
                           held=held_points("stir", whisk))
    V = np.asarray(whisk.mesh().vertices)
    src_gap = min(float((st_mesh.vertices @ T[2, :3] + T[2, 3]).min()) for T in _functional(skill))
    sub_low = min(float((V @ T[2, :3] + T[2, 3]).min()) for T in _functional(res.skill))
    assert src_gap - sub_low > 0.01, (src_gap, sub_low)  # 1 cm into the floor


def test_a_solid_manipulandum_keeps_the_longest_side_rule():
    """No cavity (the knock's bell, a solid cylinder): the paper's rule, unchanged."""
    import trimesh

    from tooluse.core.substitution.skill import containers, functional_scale

    a = trimesh.creation.cylinder(radius=0.03, height=0.05, sections=32).apply_translation([0, 0, 0.025])
    b = trimesh.creation.cylinder(radius=0.045, height=0.05, sections=32).apply_translation([0, 0, 0.025])
    assert containers(a, b) is None
    s = functional_scale(np.asarray(a.vertices), np.asarray(b.vertices), None)
    assert abs(s - 0.09 / 0.06) < 0.02, s

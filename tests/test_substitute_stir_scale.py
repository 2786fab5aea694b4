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


def _mug_stir(skill) -> tuple[float, float, float, float, object]:
    """The spatula's substitute stir in :func:`_mug`: the planned tip circle's radius over the source's, its
    centre off the mug's cavity axis (m), the cavities' size ratio, and the substitute result."""
    st_mesh, sm_mesh = source_meshes("stir")
    mug = _mug().mesh()
    box, src_box = container(mug), container(sm_mesh)
    tip = np.array([0.0, 0.0, stir.TIP_Z])
    r_src, _ = _circle(_functional(skill), tip, src_box.centre)
    res = substitute_skill(skill, st_mesh, st_mesh, sm_mesh, mug, "spatula", "mug", seed=0)
    r, off = _circle(_functional(res.skill), tip, box.centre)
    return r / r_src, off, box.inner_radius() / src_box.inner_radius(), res


def _whisk_depths(skill) -> tuple[float, float, float, float]:
    """A whisk aligned with its tip 1.7 cm past the spatula's, stirring the source bowl: the lowest height
    (m, above the floor) the spatula reaches over the source stir, the whisk over its substitute stir, the
    whisk's tip over it, and the floor's height."""
    st_mesh, sm_mesh = source_meshes("stir")
    whisk = make("stir", "tool", "whisk", 2)
    floor = container(sm_mesh).floor
    res = substitute_skill(skill, st_mesh, whisk.mesh(), sm_mesh, sm_mesh, whisk.name, "bowl", seed=0,
                           held=held_points("stir", whisk))

    def lowest(sk, P: np.ndarray) -> float:
        return min(float((np.atleast_2d(P) @ T[2, :3] + T[2, 3]).min()) for T in _functional(sk)) - floor

    tip = whisk.to_obj(whisk.truth["tip"])[0]
    return (lowest(skill, st_mesh.vertices), lowest(res.skill, whisk.mesh().vertices), lowest(res.skill, tip), floor)


def test_a_mugs_handle_does_not_scale_the_stir(skill, monkeypatch):
    rel, off, ratio, res = _mug_stir(skill)
    assert abs(ratio - 1.0) < 0.03  # the same cavity
    # the circle keeps the source's radius in the same cavity, about the cavity's axis (not the mug's box centre)
    assert abs(rel - ratio) < 0.05, (rel, res.functional_scale)
    assert off < 0.003, off


def test_a_tool_reaching_further_than_the_source_keeps_its_clearance_above_the_floor(skill):
    src_gap, sub_gap, tip_gap, _ = _whisk_depths(skill)
    assert 0.0 < sub_gap and abs(sub_gap - src_gap) < 0.0015, (sub_gap, src_gap)
    assert tip_gap > 0.0, tip_gap  # the tip the evaluator follows stays above the floor (its tolerance is 2 mm below)


def test_old_rules_fail_these_checks(skill, monkeypatch):
    """The checks above can fail: with the rule before (``SCALE_RULE = "longest"``: the longest sides, the
    manipulandum's alignment as found, no clearance) the mug's stir is 10 % too wide and the whisk reaches
    into the floor (2.4 mm; 1 cm while the surface shift's line was narrower than the whisk's sample
    spacing and found an inner wire: stop 24), failing the clearance check above."""
    monkeypatch.setattr(skill_mod, "SCALE_RULE", "longest")
    rel, _, _, res = _mug_stir(skill)
    assert res.functional_scale > 1.07 and rel > 1.07, (res.functional_scale, rel)
    src_gap, sub_gap, _, _ = _whisk_depths(skill)
    assert sub_gap < 0.0 and abs(sub_gap - src_gap) > 0.0015, (src_gap, sub_gap)


def test_a_solid_manipulandum_keeps_the_longest_side_rule():
    """No cavity (the knock's bell, a solid cylinder): the paper's rule, unchanged."""
    import trimesh

    from tooluse.core.substitution.skill import containers, functional_scale

    a = trimesh.creation.cylinder(radius=0.03, height=0.05, sections=32).apply_translation([0, 0, 0.025])
    b = trimesh.creation.cylinder(radius=0.045, height=0.05, sections=32).apply_translation([0, 0, 0.025])
    assert containers(a, b) is None
    s = functional_scale(np.asarray(a.vertices), np.asarray(b.vertices), None)
    assert abs(s - 0.09 / 0.06) < 0.02, s

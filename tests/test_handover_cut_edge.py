"""Which part of the spoon could carry the receiver's cut (issue 15, the spoon's cut at level II).

The spoon/cut case fails for both handovers on every robot. These tests pin what the geometry says:
Star 2's alignment puts the spoon's handle's narrow side (5 mm, flat) on the knife's edge line, with
its bowl hanging below that line, so the receiver's table lift raises the whole cut and the edge ends
above the bottom layer of the putty's cells; Star 2 also keeps hypotheses that put the bowl's rim on
the line (thinner where it first meets the block), but the bowl is a solid 14 mm body, wider than
the kerf the putty opens, so no hypothesis it keeps has a blade that passes the block's depth.
"""

from __future__ import annotations

import numpy as np
import pytest

from tooluse.plugins.tasks import _putty, cut
from tooluse.plugins.tasks.handover import next_task as nt
from tooluse.plugins.tasks.handover.cut_edge import EdgeProfile, cut_hypotheses, edge_profile
from tooluse.plugins.tasks.handover.source import source_skill
from tooluse.plugins.tasks.handover.tools import spoon_mesh

#: how deep the knife goes into the block: from its top to CLEARANCE_M above the table
DEPTH_M = cut.PUTTY[2] - cut.CLEARANCE_M
#: the kerf the putty can open: its band of cells across the cut line
KERF_M = _putty.BAND_COLS * _putty.CELL_M
#: the spoon's handle is x in [0, 0.13] of its own frame, its bowl beyond 0.14 (tools.spoon_mesh)
HANDLE_END_M, BOWL_START_M = 0.13, 0.14


@pytest.fixture(scope="module")
def src():
    return source_skill("cut")


def _span(src, pts: np.ndarray) -> tuple[float, float]:
    e = src.task.edge
    d = (np.asarray(e[1]) - np.asarray(e[0])) / np.linalg.norm(np.asarray(e[1]) - np.asarray(e[0]))
    u = np.asarray(pts) @ d
    return float(u.min()), float(u.max())


@pytest.fixture(scope="module")
def chosen(src):
    from tooluse.plugins.tasks.handover.run import tool_alignment
    from tooluse.plugins.tasks.handover.tools import load_tool

    al = tool_alignment(src, load_tool("spoon"))
    A = al.T_srctool_subtool
    own = np.asarray(spoon_mesh().sample(20000, seed=0))
    contact = al.contact_points @ A[:3, :3].T + A[:3, 3]
    return al, edge_profile(own @ A[:3, :3].T + A[:3, 3], _span(src, contact), src.task.edge, src.task.edge_outward,
                            DEPTH_M, own)


def test_the_knifes_own_edge_is_its_thin_blade(src) -> None:
    """The measure on the source knife itself: a 1.5 mm blade all the way up, nothing below its edge."""
    pts = np.asarray(src.tool_mesh.sample(20000, seed=0))
    p = edge_profile(pts, _span(src, src.contact_points), src.task.edge, src.task.edge_outward, DEPTH_M)
    assert p.tip == pytest.approx(cut.BLADE[1], abs=1e-4) and p.fine_tip == pytest.approx(cut.BLADE[1], abs=1e-4)
    assert p.body == pytest.approx(cut.BLADE[1], abs=1e-4) and p.dip < 1e-4
    with pytest.raises(ValueError, match="at least 10 points along the contact span"):
        edge_profile(pts, (5.0, 6.0), src.task.edge, src.task.edge_outward, DEPTH_M)


def test_star2_puts_the_handles_side_on_the_line_with_the_bowl_below_it(src, chosen) -> None:
    """Star 2's choice for the cut: the handle's narrow side (3.5 times the knife's blade) on the knife's
    edge line, the bowl hanging 4.75 mm below it (the 2.8 degree pitch of the alignment leaves it
    there); the receiver's table lift raises every candidate of the cut by that dip, so the edge ends
    above the putty's bottom layer of cells and the block cannot come apart (0/10 on the UR5e)."""
    from tooluse.core.tristar import apply_skill
    from tooluse.plugins.tasks.handover.run import plan_handover

    al, p = chosen
    assert 0.0 < p.lowest[0] < HANDLE_END_M and abs(p.lowest[1]) > 0.006, p.lowest   # the handle's narrow side
    assert p.tip > 3 * cut.BLADE[1] and p.fine_tip > 3 * cut.BLADE[1], p
    assert p.dip > 0.004, p
    A = al.T_srctool_subtool
    own = np.asarray(spoon_mesh().sample(20000, seed=0))
    h = (own @ A[:3, :3].T + A[:3, 3]) @ np.asarray(src.task.edge_outward, float)
    assert own[np.argmax(h), 0] > BOWL_START_M   # what hangs lowest is the bowl
    plan = plan_handover("cut", "spoon", "ur5e")
    cands = apply_skill(plan.source.skill, plan.config).candidates
    tool_points = np.asarray(plan.tool.mesh.vertices) @ A[:3, :3].T + A[:3, 3]
    box = nt.table_box(plan.source.task, plan.config)
    lifts = np.array([nt.table_lift(np.asarray(c.poses), tool_points, np.asarray(src.tool_mesh.vertices), box)
                      for c in cands])
    assert np.all(np.abs(lifts - p.dip) < 0.001), (lifts, p.dip)
    assert np.all(lifts + cut.CLEARANCE_M > _putty.CELL_M), lifts   # the bottom layer stays whole


def test_star2_keeps_thinner_rims_but_no_hypothesis_passes_the_kerf(src, chosen) -> None:
    """Of Star 2's global hypotheses within 25 % of the best box score, some put the bowl's rim on the
    line: thinner than the handle's side where it first meets the block (at the material's 0.6 mm),
    so "the thinnest edge along the contact line" would take one; but for every one of them the part
    that meets the block first (the whole tool's lowest points) is wider than the putty's kerf within
    the depth the knife goes, the solid 14 mm bowl, so none could cut the block in two."""
    _, p_chosen = chosen
    rows = cut_hypotheses(src.skill, src.tool_mesh, src.man_mesh, spoon_mesh(), src.task.edge, src.task.edge_outward,
                          DEPTH_M)
    assert [c.shape_score for c, _, _ in rows] == sorted(c.shape_score for c, _, _ in rows)
    near = [(c, T, p) for c, T, p in rows if c.shape_score <= 1.25 * rows[0][0].shape_score]
    rims = [p for _, _, p in near if p.lowest[0] > BOWL_START_M and p.fine_tip < 0.7 * p_chosen.fine_tip]
    assert len(rims) >= 2, [(round(c.shape_score, 4), p) for c, _, p in near]
    own = np.asarray(spoon_mesh().sample(20000, seed=0))
    first: list[EdgeProfile] = [edge_profile(own @ T[:3, :3].T + T[:3, 3], None, src.task.edge, src.task.edge_outward,
                                             DEPTH_M, own) for _, T, _ in near]
    assert all(f.dip == 0.0 for f in first)
    assert all(f.body > KERF_M for f in first), [(round(1e3 * f.body, 1), f.lowest.round(3)) for f in first]
    assert all(f.lowest[0] > BOWL_START_M for f in first if f.fine_tip < p_chosen.fine_tip)


def test_the_thinnest_kept_edge_is_the_bowls_rim_placed_where_it_meets_the_block(src) -> None:
    """What ``bench_handover.py --cut-edge thinnest`` runs in physics: the kept hypothesis with the
    thinnest edge at 0.6 mm is a bowl rim (1.4 mm), placed so that the part meeting the block first
    sits on the knife's edge at the contact centre; its body within the knife's depth is the bowl's
    14 mm (the figure: it parts the top cells, 10.4 % of the line, and wedges)."""
    from tooluse.plugins.tasks.handover.cut_edge import thinnest_kept_edge

    e, n = src.task.edge, np.asarray(src.task.edge_outward, float)
    T, contact, c, p = thinnest_kept_edge(src.skill, src.tool_mesh, src.contact_points, src.man_mesh, spoon_mesh(), e, n,
                                          DEPTH_M)
    assert p.lowest[0] > BOWL_START_M and p.fine_tip < 2 * cut.BLADE[1], p
    own = np.asarray(spoon_mesh().sample(20000, seed=0))
    P = own @ T[:3, :3].T + T[:3, 3]
    assert float((P @ n).max()) == pytest.approx(float(np.asarray(e[0]) @ n), abs=1e-6)
    placed = contact @ T[:3, :3].T + T[:3, 3]
    centre = src.contact_points.mean(axis=0)
    assert np.allclose(placed.mean(axis=0)[:2], centre[:2], atol=1e-6), (placed.mean(axis=0), centre)
    assert np.all(contact[:, 0] > BOWL_START_M)
    f = edge_profile(P, None, e, n, DEPTH_M, own)
    assert f.body > KERF_M and f.dip == 0.0, f

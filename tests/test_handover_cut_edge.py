"""Which part of the spoon could carry the receiver's cut (issue 15, the spoon's cut at level II).

The spoon/cut case fails for both handovers on every robot. These tests pin what the geometry says.
Since stop 21 the spoon's bowl is a 1.5 mm shell (``tools.spoon_bowl``; before, a solid 14 mm ellipsoid).
Star 2's own choice (the best box score) then puts the handle's flat face (14 mm) on the knife's edge
line, with the bowl hanging below it, so the receiver's table lift raises the whole cut; Star 2 also keeps
hypotheses that put the bowl's side rim on the line: sharp (about 2 mm where it meets the block) and a
shell whose body across the edge (the bowl's 9 mm depth) is within the putty's 10 mm kerf. The handover's
cut takes the sharpest of them (``run.CUT_EDGE``, ``cut_edge.cut_alignment``). That rim is curved along
the line, so only its middle lies on the straight edge the material counts (a 0.6 mm band).
"""

from __future__ import annotations

import numpy as np
import pytest

from tooluse.plugins.tasks import _putty, cut
from tooluse.plugins.tasks.handover import next_task as nt
from tooluse.plugins.tasks.handover.cut_edge import EdgeProfile, cut_hypotheses, edge_profile
from tooluse.plugins.tasks.handover.source import source_skill
from tooluse.plugins.tasks.handover.tools import SPOON_BOWL, SPOON_SHEET_M, spoon_mesh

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
    """Star 2's own alignment of the spoon for the cut (the best box score; the handover's before stop 21)
    and its profile along the contact."""
    from tooluse.plugins.tasks.handover.alignment import align_tool

    al = align_tool(src.skill, src.tool_mesh, src.contact_points, src.man_mesh, spoon_mesh(), "star2")
    return al, _profile(src, al)


def _profile(src, al, span: bool = True) -> EdgeProfile:
    A = al.T_srctool_subtool
    own = np.asarray(spoon_mesh().sample(20000, seed=0))
    contact = al.contact_points @ A[:3, :3].T + A[:3, 3]
    return edge_profile(own @ A[:3, :3].T + A[:3, 3], _span(src, contact) if span else None, src.task.edge,
                        src.task.edge_outward, DEPTH_M, own)


def _on_the_line(src, T: np.ndarray) -> float:
    """The share of the block's cut line (its width, centred on the knife's contact centre) along which the
    tool placed by ``T`` (tool -> knife frame) has its lowest point within the material's edge band
    (``_putty.EDGE_TOL_M``) of its lowest point overall: where it meets the block as one straight edge."""
    e, n = src.task.edge, np.asarray(src.task.edge_outward, float)
    d = (np.asarray(e[1]) - np.asarray(e[0])) / np.linalg.norm(np.asarray(e[1]) - np.asarray(e[0]))
    P = np.asarray(spoon_mesh().sample(100000, seed=0)) @ T[:3, :3].T + T[:3, 3]
    u, h = P @ d, P @ n
    c = float(src.contact_points.mean(axis=0) @ d)
    bins = np.linspace(c - cut.PUTTY[1] / 2, c + cut.PUTTY[1] / 2, 41)
    top = [h[(u >= lo) & (u < hi)].max() for lo, hi in zip(bins[:-1], bins[1:])]
    return float(np.mean(np.array(top) >= max(top) - _putty.EDGE_TOL_M))


def test_the_knifes_own_edge_is_its_thin_blade(src) -> None:
    """The measure on the source knife itself: a 1.5 mm blade all the way up, nothing below its edge."""
    pts = np.asarray(src.tool_mesh.sample(20000, seed=0))
    p = edge_profile(pts, _span(src, src.contact_points), src.task.edge, src.task.edge_outward, DEPTH_M)
    assert p.tip == pytest.approx(cut.BLADE[1], abs=1e-4) and p.fine_tip == pytest.approx(cut.BLADE[1], abs=1e-4)
    assert p.body == pytest.approx(cut.BLADE[1], abs=1e-4) and p.dip < 1e-4
    with pytest.raises(ValueError, match="at least 10 points along the contact span"):
        edge_profile(pts, (5.0, 6.0), src.task.edge, src.task.edge_outward, DEPTH_M)


def test_the_spoons_bowl_is_a_shell_as_a_table_spoon_is() -> None:
    """The bowl is a sheet 1.3-1.5 mm thick (normal to it), open at the top, watertight; its convex tiles
    fill the shell (within 3 % of its volume; 28 % of a solid half-ellipsoid of its outline) and none is thicker than the bowl's depth would allow a
    solid to be (the solid bowl of stop 20 was one 14 mm ellipsoid)."""
    from scipy.spatial import cKDTree

    from tooluse.plugins.tasks.handover import tools as tl

    bowl = tl.spoon_bowl()
    assert bowl.is_watertight and bowl.is_volume
    c = np.array(tl.SPOON_BOWL_CENTRE)
    outer = tl._bowl_grid(200, 50, False).reshape(-1, 3) - c
    inner = tl._bowl_grid(400, 100, True).reshape(-1, 3) - c
    gap = cKDTree(inner).query(outer)[0]
    assert 0.0012 < gap.min() and gap.max() <= SPOON_SHEET_M + 1e-9, (gap.min(), gap.max())
    solid = 2 / 3 * np.pi * np.prod(SPOON_BOWL)                 # a half-ellipsoid of the same outline
    assert bowl.volume < 0.3 * solid, (bowl.volume, solid)
    assert bowl.volume == pytest.approx(bowl.area / 2 * SPOON_SHEET_M, rel=0.15)   # a sheet: its area times 1.5 mm
    tiles = tl.spoon_bowl_parts()
    assert all(t.is_convex for t in tiles)
    assert sum(t.volume for t in tiles) == pytest.approx(bowl.volume, rel=0.03)
    assert max(float(np.min(t.extents)) for t in tiles) < 0.5 * SPOON_BOWL[2]
    tool = tl.load_tool("spoon")
    assert len(tool.convex_parts()) == 2 + len(tiles)
    assert tool.mass_kg == pytest.approx(sum(m.volume for m in tool.convex_parts()) * tl.STAINLESS_DENSITY)


def test_star2s_own_choice_puts_the_handles_flat_face_on_the_line_pitched(src, chosen) -> None:
    """Star 2's own choice for the cut (stop 21, shell bowl): the handle's flat face (its 14 mm width across
    the edge, nine times the knife's blade) on the knife's edge line, the bowl hanging 2.9 mm below it;
    the receiver's table lift raises every candidate of the cut by how far the tool hangs below the knife's
    edge line (4.8 mm; the lifts 4.6-4.7 mm), so the edge ends that much higher above the table. (With the solid bowl of stop 20 it was the handle's 5 mm narrow side, with the
    bowl 4.75 mm below.)"""
    from tooluse.core.tristar import apply_skill
    from tooluse.plugins.tasks.handover.run import plan_handover

    al, p = chosen
    assert 0.0 < p.lowest[0] < HANDLE_END_M and abs(p.lowest[1]) < 0.002, p.lowest   # the handle's flat face
    assert p.tip > 9 * cut.BLADE[1] and p.fine_tip > 9 * cut.BLADE[1], p
    assert p.dip > 0.002, p
    A = al.T_srctool_subtool
    own = np.asarray(spoon_mesh().sample(20000, seed=0))
    h = (own @ A[:3, :3].T + A[:3, 3]) @ np.asarray(src.task.edge_outward, float)
    assert own[np.argmax(h), 0] < 0.01   # what hangs lowest is the handle's butt end (the alignment's pitch)
    plan = plan_handover("cut", "spoon", "ur5e")
    cands = apply_skill(plan.source.skill, plan.config).candidates
    tool_points = np.asarray(plan.tool.mesh.vertices) @ A[:3, :3].T + A[:3, 3]
    box = nt.table_box(plan.source.task, plan.config)
    lifts = np.array([nt.table_lift(np.asarray(c.poses), tool_points, np.asarray(src.tool_mesh.vertices), box)
                      for c in cands])
    n = np.asarray(src.task.edge_outward, float)
    below = float((tool_points @ n).max() - np.asarray(src.task.edge[0]) @ n)
    assert below > p.dip > 0.002, (below, p.dip)   # the butt end is below the knife's edge line by more than the dip
    assert np.all(np.abs(lifts - below) < 0.001), (lifts, below)


def _rims(src, chosen) -> list[tuple]:
    """Star 2's kept hypotheses (within 25 % of the best box score) whose part meeting the block first is
    the bowl's side rim, sharper there than Star 2's choice: (candidate, T placed on its first contact as
    the handover places its choice, profile on first contact)."""
    from tooluse.plugins.tasks.handover.cut_edge import on_first_contact

    _, p_chosen = chosen
    rows = cut_hypotheses(src.skill, src.tool_mesh, src.man_mesh, spoon_mesh(), src.task.edge, src.task.edge_outward,
                          DEPTH_M)
    assert [c.shape_score for c, _, _ in rows] == sorted(c.shape_score for c, _, _ in rows)
    own = np.asarray(spoon_mesh().sample(20000, seed=0))
    out = []
    for c, T, _ in rows:
        if c.shape_score > 1.25 * rows[0][0].shape_score:
            continue
        n = np.asarray(src.task.edge_outward, float)
        T = on_first_contact(T, own, src.task.edge, n, src.contact_points.mean(axis=0), float(np.asarray(src.task.edge[0]) @ n))
        f = edge_profile(own @ T[:3, :3].T + T[:3, 3], None, src.task.edge, src.task.edge_outward, DEPTH_M, own)
        if f.lowest[0] > BOWL_START_M and abs(f.lowest[1]) > 0.8 * SPOON_BOWL[1] and f.fine_tip < 0.5 * p_chosen.fine_tip:
            out.append((c, T, f))
    return out


def test_star2_keeps_sharp_rims_whose_shell_passes_the_kerf(src, chosen) -> None:
    """Of Star 2's kept hypotheses, at least four put the bowl's side rim first on the block: sharp there
    (1.8-2.6 mm at the material's 0.6 mm, against the flat face's 14 mm) and a shell whose body within the
    knife's depth is the bowl's depth and sheet (9.0-10.0 mm), within the putty's 10 mm kerf. (Solid, the
    bowl's body was 14 mm: no kept hypothesis passed the kerf; that check was this test before stop 21.)"""
    rims = _rims(src, chosen)
    assert len(rims) >= 4, [(round(c.shape_score, 4), f) for c, _, f in rims]
    assert all(f.dip == 0.0 and f.fine_tip < 2 * cut.BLADE[1] for _, _, f in rims), rims
    assert all(SPOON_BOWL[2] <= f.body < KERF_M for _, _, f in rims), [round(1e3 * f.body, 2) for _, _, f in rims]


def test_the_rims_are_curved_along_the_line_unlike_a_blade(src, chosen) -> None:
    """The rim is the bowl's outline (radius of curvature about 35 mm where it meets the block): along the
    block's 40 mm line only a third of it (13-14 mm) lies within the material's 0.6 mm edge band of its lowest point;
    the line's ends are met by the rim 4-7 mm higher, where no contact is the edge's. The knife's blade
    (straight) lies on it along the whole line."""
    for _, T, _ in _rims(src, chosen):
        assert 0.25 < _on_the_line(src, T) < 0.5, _on_the_line(src, T)
    P = np.asarray(src.tool_mesh.sample(100000, seed=0))
    d = (np.asarray(src.task.edge[1]) - np.asarray(src.task.edge[0]))
    u, h = P @ (d / np.linalg.norm(d)), P @ np.asarray(src.task.edge_outward, float)
    c = float(src.contact_points.mean(axis=0) @ (d / np.linalg.norm(d)))
    bins = np.linspace(c - cut.PUTTY[1] / 2, c + cut.PUTTY[1] / 2, 41)
    top = np.array([h[(u >= lo) & (u < hi)].max() for lo, hi in zip(bins[:-1], bins[1:])])
    assert np.all(top >= top.max() - _putty.EDGE_TOL_M)


def test_the_handovers_cut_takes_the_sharpest_kept_edge_the_bowls_rim(src, chosen) -> None:
    """The handover's cut alignment (``run.tool_alignment``, ``CUT_EDGE = "thinnest"``): the kept hypothesis
    with the thinnest edge at 0.6 mm, a bowl rim, placed so that the part meeting the block first sits on
    the knife's edge at the contact centre; sharper there than Star 2's own choice (the flat face) by a
    factor over 5. Fails with the old choice (``CUT_EDGE = "star2"``)."""
    from tooluse.plugins.tasks.handover.run import tool_alignment
    from tooluse.plugins.tasks.handover.tools import load_tool

    al = tool_alignment(src, load_tool("spoon"))
    assert al.method.startswith("thinnest kept edge"), al.method
    T, contact = al.T_srctool_subtool, al.contact_points
    e, n = src.task.edge, np.asarray(src.task.edge_outward, float)
    own = np.asarray(spoon_mesh().sample(20000, seed=0))
    P = own @ T[:3, :3].T + T[:3, 3]
    f = edge_profile(P, None, e, n, DEPTH_M, own)
    assert f.lowest[0] > BOWL_START_M and abs(f.lowest[1]) > 0.8 * SPOON_BOWL[1], f
    assert f.fine_tip < 2 * cut.BLADE[1] and 5 * f.fine_tip < chosen[1].fine_tip, (f, chosen[1])
    assert float((P @ n).max()) == pytest.approx(float(np.asarray(e[0]) @ n), abs=1e-6)
    placed = contact @ T[:3, :3].T + T[:3, 3]
    centre = src.contact_points.mean(axis=0)
    assert np.allclose(placed.mean(axis=0)[:2], centre[:2], atol=1e-6), (placed.mean(axis=0), centre)
    assert np.all(contact[:, 0] > BOWL_START_M)
    assert f.body < KERF_M and f.dip == 0.0, f

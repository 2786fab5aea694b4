"""Which way the spoon faces in the receiver's stir (issue 15, stop 21; ``handover.stir_face``).

The spatula stirs with its blade's face normal along its first stroke (face-on, as a paddle). Star 2's
global step keeps two near-tied families of hypotheses for the spoon: its bowl turned as the blade
(face-on) or a quarter turn about its axis (edge-on). These tests pin, from the geometry only, which
family Star 2 took with the solid bowl (before stop 21) and with the shell, and that the handover's
``face-on`` / ``edge-on`` choices (``run.STIR_FACE``, ``bench_handover.py --stir-face``) take them.
"""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from tooluse.plugins.tasks.handover.alignment import align_tool
from tooluse.plugins.tasks.handover.source import source_skill
from tooluse.plugins.tasks.handover.stir_face import TIE, face_normal, stir_alignment, stir_hypotheses
from tooluse.plugins.tasks.handover.tools import _box, spoon_mesh


@pytest.fixture(scope="module")
def src():
    return source_skill("stir")


@pytest.fixture(scope="module")
def shell(src):
    return stir_hypotheses(src.skill, src.tool_mesh, src.man_mesh, spoon_mesh())


def _solid_spoon() -> trimesh.Trimesh:
    """The spoon before stop 21 (``tools.spoon_mesh`` at a1a18b0): the bowl a solid ellipsoid 50 x 36 x 14 mm."""
    bowl = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    bowl.apply_scale([0.025, 0.018, 0.007])
    bowl.apply_translation([0.165, 0.0, -0.002])
    return trimesh.util.concatenate([_box((0.13, 0.014, 0.005), (0.065, 0.0, 0.0)),
                                     _box((0.02, 0.008, 0.004), (0.14, 0.0, 0.0)), bowl])


def _cos(T: np.ndarray, rows) -> float:
    """|cos| between the source's face normal and the working end of the hypothesis ``rows`` holds whose
    rotation is ``T``'s (Star 2's choice is one of its global hypotheses, then finished within degrees)."""
    r = min(rows, key=lambda r: np.abs(r.T[:3, :3] - T[:3, :3]).max())
    assert np.abs(r.T[:3, :3] - T[:3, :3]).max() < 0.1, "Star 2's choice is none of its global hypotheses"
    return r.cos


def test_the_spatulas_working_end_is_a_flat_blade_facing_its_first_stroke(src, shell) -> None:
    n_src, _ = shell
    # the blade is 30 x 4 mm across the tool's axis, its face normal the tool's y (stir.BLADE)
    assert abs(n_src[1]) > 0.99
    pts = np.asarray(src.tool_mesh.sample(20000, seed=0))
    _, flat = face_normal(pts, np.array([0.0, 0.0, 1.0]), (0.095, 0.105))
    assert flat < 0.3


def test_star2_keeps_both_families_for_the_shell_spoon(shell) -> None:
    _, rows = shell
    best = rows[0].candidate.shape_score
    kept = [r for r in rows if r.candidate.shape_score <= TIE * best]
    assert max(r.cos for r in kept) > 0.95 and min(r.cos for r in kept) < 0.05
    # the best box score is face-on; the edge-on family is 15 % worse (a near-tie)
    edge = min(r.candidate.shape_score for r in kept if r.cos < 0.05)
    assert rows[0].cos > 0.95 and 1.05 < edge / best < 1.25


def test_star2_turned_the_solid_bowl_edge_on_and_turns_the_shell_face_on(src, shell) -> None:
    _, rows = shell
    T_shell = align_tool(src.skill, src.tool_mesh, src.contact_points, src.man_mesh, spoon_mesh()).T_srctool_subtool
    assert _cos(T_shell, rows) > 0.95
    old = _solid_spoon()
    _, rows_old = stir_hypotheses(src.skill, src.tool_mesh, src.man_mesh, old)
    T_old = align_tool(src.skill, src.tool_mesh, src.contact_points, src.man_mesh, old).T_srctool_subtool
    assert _cos(T_old, rows_old) < 0.05


def test_the_handovers_stir_choices_take_each_family(src, shell) -> None:
    _, rows = shell
    for which, ok in (("face-on", lambda c: c > 0.95), ("edge-on", lambda c: c < 0.05)):
        al = stir_alignment(src, spoon_mesh(), which)
        r = min(rows, key=lambda r: np.abs(r.T[:3, :3] - al.T_srctool_subtool[:3, :3]).max())
        assert np.abs(r.T[:3, :3] - al.T_srctool_subtool[:3, :3]).max() < 0.05 and ok(r.cos), (which, al.method)
        assert which in al.method
    with pytest.raises(ValueError):
        stir_alignment(src, spoon_mesh(), "sideways")

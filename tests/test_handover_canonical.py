"""The handover's alignments with the clouds in each mesh's canonical frame (``canonical_clouds``, issue 14
stop 24): other samples than the default's, so these pin the steps a re-sample moved. Red with the rules
off: ``FREE_ROLL_M = 0`` (the blade 48 degrees off), the end sections from samples (3.3 degrees), and
``reach_past = inf`` (the screwdriver knocks with its blade's tip)."""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest

import tooluse.core.substitution as substitution
from tooluse.core.substitution import DEFAULT
from tooluse.plugins.tasks.handover import alignment as al
from tooluse.plugins.tasks.handover import configure as cf
from tooluse.plugins.tasks.handover import run
from tooluse.plugins.tasks.handover import tools as tl
from tooluse.plugins.tasks.handover.run import tool_alignment
from tooluse.plugins.tasks.handover.source import source_skill

ON = dataclasses.replace(DEFAULT, canonical_clouds=True)


@pytest.fixture
def canonical(monkeypatch):
    """Star 2 with canonical clouds for the handover, and its own alignment cache (run computes each once)."""
    monkeypatch.setattr(substitution, "substitute_skill", functools.partial(substitution.substitute_skill, settings=ON))
    monkeypatch.setattr(run, "_ALIGNMENTS", {})


def test_with_canonical_clouds_the_screwdrivers_blade_is_turned_onto_the_sources(canonical) -> None:
    """Star 2 leaves the screwdriver's roll 48 degrees off with these samples (13 with the default's): the
    roll is free (the turned screwdriver stays on its own surface), so the refinement takes it whole."""
    ali = tool_alignment(source_skill("screw"), tl.load_tool("screwdriver"))
    width = ali.T_srctool_subtool[:3, :3] @ np.array([0.0, 1.0, 0.0])
    assert abs(width[0]) >= np.cos(np.deg2rad(3.0)), (width, ali.method)
    assert "roll refined -4" in ali.method, ali.method


def test_with_canonical_clouds_the_screwdriver_knocks_with_its_side(canonical) -> None:
    """The local candidate (step-3 ratio 0.881 < 0.9 with these samples) puts the handle in the hammer's
    head and the shaft 10.6 cm past its face; ``reach_past`` keeps the global one, the side laid flat."""
    src, tool = source_skill("knock"), tl.load_tool("screwdriver")
    ali = tool_alignment(src, tool)
    assert "global step" in ali.method and "laid flat" in ali.method, ali.method
    n, _ = al._face_normal(src.tool_mesh, src.contact_points)
    axis = ali.T_srctool_subtool[:3, :3] @ cf.primary_axis(tool.mesh)[0][:3, 0]
    assert np.degrees(np.arcsin(abs(axis @ n))) < 1.0

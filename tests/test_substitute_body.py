"""The substitute is the body (issue 14, part 1): ``tooluse eval --tool`` simulates the substitute's
own mesh with a mass from its volume, and measures the features a task's evaluator follows (the
cut's edge, the stir's tip) on the substitute's geometry, not the source's."""

import numpy as np
import pytest
import trimesh

from tooluse.core.cli.substitute_eval import TOOL_DENSITY_KG_M3, parts_volume, substitute_edge, substitute_tip


def _knife(blade_m: float) -> trimesh.Trimesh:
    handle = trimesh.creation.box((0.10, 0.016, 0.02))
    handle.apply_translation([0, 0, 0.01])
    blade = trimesh.creation.box((blade_m, 0.0015, 0.035))
    blade.apply_translation([0.05 + blade_m / 2, 0, 0.0175])
    return trimesh.util.concatenate([handle, blade])


def test_the_cut_edge_is_the_substitutes_own_a_shorter_blade_a_shorter_edge():
    from tooluse.plugins.tasks import cut

    full = substitute_edge(_knife(0.12).vertices, cut.EDGE, cut.Cut.edge_outward)
    short = substitute_edge(_knife(0.09).vertices, cut.EDGE, cut.Cut.edge_outward)
    assert np.linalg.norm(full[1] - full[0]) == pytest.approx(0.12, abs=1e-6)
    assert np.linalg.norm(short[1] - short[0]) == pytest.approx(0.09, abs=1e-6)  # the source's would stay 12 cm
    assert short[0][2] == pytest.approx(0.035) and short[0][0] == pytest.approx(0.05)


def test_the_stir_tip_is_the_substitutes_own_a_shorter_tool_a_lower_tip():
    stick = trimesh.creation.cylinder(radius=0.004, height=0.075)
    stick.apply_translation([0, 0, 0.0375])
    assert substitute_tip(stick.vertices, [0, 0, 0.105])[2] == pytest.approx(0.075)


def test_the_mass_is_the_volume_times_the_stated_density():
    from tooluse.core.cli.substitute_eval import convex_parts

    parts = convex_parts(_knife(0.12))
    vol = 0.10 * 0.016 * 0.02 + 0.12 * 0.0015 * 0.035
    assert parts_volume(parts) == pytest.approx(vol, rel=1e-6)
    assert parts_volume(parts) * TOOL_DENSITY_KG_M3 == pytest.approx(vol * 700.0, rel=1e-6)


@pytest.mark.slow
def test_a_rake_3_cm_narrower_is_simulated_as_itself(tmp_path, monkeypatch, narrow_rake):
    """--tool simulates the substitute's mesh: the source rake with its head 3 cm narrower (8 -> 5 cm)
    pushes the block otherwise than the source rake's body put at the same alignment and run on the
    same trajectory would (the control below: the body swapped for the source's; if the --tool path
    simulated the source's body, the two would be identical)."""
    import tooluse.core.cli.substitute_eval as se
    from tooluse.core.plugins import get_plugin_manager
    from tooluse.plugins.tasks import push

    tk = get_plugin_manager().objects("tasks")["push"]
    path = narrow_rake
    out = {}
    for body in ("own", "source"):
        if body == "source":  # the control: the source rake's body in the substitute's frame
            own = se.convex_parts
            monkeypatch.setattr(se, "convex_parts", lambda m: own(push.RAKE.mesh()) if m.extents.max() < 0.2 else own(m))
        runs, res, _ = se.substitute_runs(tk, "ur5e", 2, 0, False, tmp_path / body, None, path, None)
        out[body] = [(round(t.result.value, 6), t.result.success) for t in runs[0].trials]
    assert out["own"] != out["source"], out

"""The substitute generator (issue 14, part 2): families per task, random frames, convex watertight
parts, reproducible by seed, a manifest that rebuilds the same objects; and the cut threshold."""

import json

import numpy as np
import pytest
from typer.testing import CliRunner

from tooluse.plugins.tasks.substitutes import adapters
from tooluse.plugins.tasks.substitutes.generate import FAMILIES, GeneratedSet, generate, load_set


@pytest.mark.parametrize("task", list(FAMILIES))
def test_every_family_appears_with_watertight_convex_parts_and_a_mass(task):
    n = max(len(FAMILIES[task]["tool"]), len(FAMILIES[task]["manipulandum"]))
    pairs = generate(task, n, seed=4)
    assert {t.family for t, _ in pairs} == set(FAMILIES[task]["tool"])
    assert {m.family for _, m in pairs} == set(FAMILIES[task]["manipulandum"])
    for tool, man in pairs:
        for obj in (tool, man):
            for part in obj.parts:
                assert part.is_watertight and part.volume > 0
                assert part.volume == pytest.approx(part.convex_hull.volume, rel=1e-6)  # convex
        assert tool.mass > 0.0 and len(tool.grasps) == 3
        assert not np.allclose(tool.T_conv_obj, np.eye(4))  # a random frame, as a scan would arrive


def test_the_same_seed_gives_the_same_objects_and_another_seed_others():
    a, b, c = generate("cut", 4, 7), generate("cut", 4, 7), generate("cut", 4, 8)
    for (ta, ma), (tb, mb), (tc, _) in zip(a, b, c):
        assert np.array_equal(ta.mesh().vertices, tb.mesh().vertices) and np.array_equal(ma.mesh().vertices, mb.mesh().vertices)
        assert not np.allclose(ta.T_conv_obj, tc.T_conv_obj)


def test_symmetric_thin_and_near_symmetric_shapes_are_included():
    tags = {tag for task in FAMILIES for fam in FAMILIES[task]["tool"].values() for tag in fam[2]}
    assert {"symmetric", "thin", "near-symmetric"} <= tags


def test_the_cli_writes_meshes_parts_and_a_manifest_that_rebuilds_them(tmp_path):
    from tooluse.core.cli import app, root

    root._mount_subcommands()  # what main() does: list the plugins' commands
    r = CliRunner().invoke(app, ["substitutes", "generate", "--task", "scoop", "--n", "3", "--seed", "2", "-o", str(tmp_path)])
    assert r.exit_code == 0, r.output
    doc = GeneratedSet.model_validate(json.loads((tmp_path / "manifest.json").read_text()))
    assert doc.task == "scoop" and len(doc.pairs) == 3 and all(p.tool.watertight_parts for p in doc.pairs)
    import trimesh

    for (tool, man), p in zip(load_set(tmp_path / "manifest.json"), doc.pairs):
        m = trimesh.load(str(tmp_path / p.tool.mesh), force="mesh")
        assert np.allclose(m.bounds, tool.mesh().bounds, atol=1e-5)
        assert tool.mass == pytest.approx(p.tool.mass_kg)
    bad = CliRunner().invoke(app, ["substitutes", "generate", "--task", "fly", "-o", str(tmp_path / "x")])
    assert bad.exit_code == 2 and not (tmp_path / "x").exists()


def test_the_substitute_cut_threshold_is_the_source_tasks():
    from tooluse.plugins.tasks import cut

    assert adapters.CUT_SUCCESS_PCT == cut.SUCCESS_PCT


def test_the_committed_manifest_schema_is_current():
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "docs" / "schemas" / "substitutes-v1.schema.json"
    assert json.loads(path.read_text()) == GeneratedSet.model_json_schema()

"""Scanned models (issue 14, part 5): the default scan is the one that measures better against the
true mesh (benchmarks/bench_perception.py --scan-seeds 0,1,2 --scan-objects bunny,hook,block,mug
measures both on more objects and seeds)."""

from __future__ import annotations

import inspect

import pytest
from typer.testing import CliRunner

from tooluse.core.plugins import get_plugin_manager
from tooluse.plugins.perception import _mesh as M
from tooluse.plugins.perception import _objects as O
from tooluse.plugins.perception import _scan as S


def _chamfer_mm(mesh, **kw) -> float:
    robot = get_plugin_manager().get("robots", "ur5e").create()
    res = S.scan_object(mesh, robot, steps=6, seed=0, **kw)
    true = mesh.copy()
    true.apply_transform(res.T_model_flange @ S.default_grasps(mesh)[0])
    return M.chamfer_mm(res.mesh, true)


def test_the_scan_and_the_command_default_to_the_nominal_axis():
    from tooluse.plugins.perception.scan import scan_app

    for f in (S.scan_object, S.scan_once):
        assert inspect.signature(f).parameters["refine_axis"].default is False
    assert "--refine-axis" in CliRunner().invoke(scan_app, ["--help"]).output


@pytest.mark.slow
def test_the_default_scan_is_the_better_against_the_true_mesh():
    # two scans (about 12 s CPU); the benchmark measures both on four objects and three seeds
    mesh = O.hook().mesh
    default, bfgs = _chamfer_mm(mesh), _chamfer_mm(mesh, refine_axis=True)
    assert default < bfgs, (default, bfgs)

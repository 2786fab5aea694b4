"""The stir judged by the substitute bowl's own inside (issue 14, stop 18): ``Stir.for_manipulandum``
measures a bowl mesh (``tooluse.core.substitution.container``), lays the beads on its floor and judges
the tip, the beads and the circles against it, with the source task's thresholds; the CLI's
``--manipulandum`` path uses it."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from typer.testing import CliRunner

from tooluse.core import se3
from tooluse.core.cli import _mount_subcommands, app
from tooluse.core.documents import Pose, TaskConfig, TaskParams
from tooluse.core.substitution import container
from tooluse.plugins.tasks import stir
from tooluse.plugins.tasks.substitutes.generate import make

START = se3.transform_from(se3.so3_exp([0, 0, 0.7]), [0.5, 0.05, 0.0])
CFG = TaskConfig(manipulandum_start=Pose.from_matrix(START), manipulandum_goal=Pose.from_matrix(START),
                 params=TaskParams(circles=2))


def _conv(family: str):
    obj = make("stir", "manipulandum", family, 0)
    return obj, obj.mesh().copy().apply_transform(obj.T_conv_obj)


def _judge(task, radius: float, height: float, centre=(0.0, 0.0)) -> tuple:
    """The task's evaluation of a tip going twice round a circle of ``radius`` at ``height`` (bowl
    frame) about ``centre``, with the beads where the task lays them and their colours shuffled (mixed)."""
    P, labels = task.bead_layout()
    ends = (START @ np.c_[P, np.ones(len(P))].T).T[:, :3]
    names = [f"tracer{k}" for k in range(len(P))]
    world = SimpleNamespace(pose=lambda n: se3.transform_from(np.eye(3), ends[names.index(n)]))
    a = np.linspace(0, 4 * np.pi, 200)
    tips = np.c_[centre[0] + radius * np.cos(a), centre[1] + radius * np.sin(a), np.full(len(a), height)]
    tips = (START @ np.c_[tips, np.ones(len(a))].T).T[:, :3]
    mixed = np.random.default_rng(0).permutation(labels)
    log = {"tips": list(tips), "scene": {"tracers": names, "tracer_starts": ends, "tracer_labels": mixed}}
    return task.evaluate(world, CFG, log), P


def test_the_source_bowl_measured_is_the_source_cylinder():
    box = container(stir.bowl_mesh())
    assert box.floor == pytest.approx(stir.BOWL_FLOOR, abs=1e-6) and box.rim == pytest.approx(stir.BOWL_H, abs=1e-6)
    assert np.allclose(box.centre, 0.0, atol=1e-6)
    assert box.radii.min() > stir.BOWL_R_IN * np.cos(np.pi / 40) - 1e-6 and box.radii.max() < stir.BOWL_R_IN + 1e-6
    own = stir.TASK.container()
    assert own.wall_radius(np.array([0.3]), 0.02) == pytest.approx(stir.BOWL_R_IN) and stir.TASK.bead_layout()[0].shape == (50, 3)


@pytest.mark.parametrize("family", ["bowl", "square box", "mug"])
def test_a_generated_bowl_is_measured_from_its_mesh(family):
    obj, mesh = _conv(family)
    box = container(mesh)
    t = obj.truth
    assert box.floor == pytest.approx(t["floor"], abs=2e-4) and box.rim == pytest.approx(t["height"], abs=2e-4)
    assert np.linalg.norm(box.centre) < 1e-3  # the generator puts its axis on the frame's
    r = box.radii
    assert r.min() == pytest.approx(t["inner"], rel=0.01)
    assert (r.max() == pytest.approx(t["inner"] * np.sqrt(2), rel=0.01)) if not t["round"] else r.max() < t["inner"] * 1.01


def test_the_stir_judges_the_substitute_bowls_inside_and_fails_outside_it():
    obj, mesh = _conv("mug")  # inner radius 4.8 cm, 8.8 cm high: narrower and taller than the source's bowl
    t = obj.truth
    task = stir.TASK.for_manipulandum(mesh)
    assert stir.TASK.bowl is None  # a copy: the registered task keeps its own bowl
    res, P = _judge(task, 0.03, t["floor"] + 0.003)
    assert np.allclose(P[:, 2], t["floor"] + stir.TRACER_R + 0.0005) and len(P) >= 30  # on the mug's floor
    assert res.success and res.value == pytest.approx(100.0) and res.details["beads_in_bowl"] == len(P)
    # the tip between the mug's wall (4.8 cm) and the source's (5.5 cm): outside the mug, the stir fails
    res, _ = _judge(task, 0.051, t["floor"] + 0.003)
    assert res.value == 0.0 and not res.success
    assert _judge(stir.TASK, 0.051, t["floor"] + 0.003)[0].value == pytest.approx(100.0)  # the source's cylinder: in
    # the tip 7 cm up: inside the tall mug, above the source bowl's rim (the source's judge fails it)
    assert _judge(task, 0.03, 0.07)[0].value == pytest.approx(100.0)
    assert _judge(stir.TASK, 0.03, 0.07)[0].value == 0.0
    # beads out of the mug count as out: the stir fails although the tip stayed inside
    box = task.container()
    assert not box.inside(np.array([[0.0, 0.06, box.floor + 0.01]]), np.inf).any()


def test_a_stir_circled_about_a_substitute_bowls_own_axis():
    obj, mesh = _conv("bowl")
    off = np.array([0.012, -0.008, 0.0])
    task = stir.TASK.for_manipulandum(mesh.copy().apply_translation(off))  # its axis off the frame's origin
    assert np.allclose(task.container().centre, off[:2], atol=1e-4)
    res, P = _judge(task, 0.03, obj.truth["floor"] + 0.003, off[:2])
    assert res.success and res.details["circles"] == pytest.approx(2.0, abs=0.02)
    assert np.allclose(P[:, :2].mean(axis=0), off[:2], atol=0.01)  # the beads about its axis


@pytest.mark.slow
def test_eval_manipulandum_stirs_in_a_generated_bowl(tmp_path):
    """The CLI path with a generated bowl (convention frame): the beads on its floor and the stir judged
    inside it; before stop 18 every such stir failed (the beads at the source's floor, judged by its
    cylinder: 39 of 50 out). Covered by benchmarks/bench_own_frame.py --tasks stir, which reports the
    success rate: the spoon's mixing index in these bowls is 0.4-0.7 about the 0.6 threshold from trial to
    trial, so this test asks that the beads were stirred (well past the sorted start's index), not that one
    trial crossed 0.6 (it did, 0.657, with V-HACD's parts; 0.588 with CoACD's at stop 19)."""
    if not any(c.name == "substitute" for c in app.registered_commands):
        _mount_subcommands()
    make("stir", "tool", "spoon", 0).mesh().export(str(tmp_path / "spoon.obj"))
    make("stir", "manipulandum", "bowl", 0).mesh().export(str(tmp_path / "bowl.obj"))
    r = CliRunner().invoke(app, ["eval", "--task", "stir", "--tool", str(tmp_path / "spoon.obj"), "--manipulandum",
                                 str(tmp_path / "bowl.obj"), "--manipulandum-frame", "convention", "--trials", "1",
                                 "--seed", "0", "--out", str(tmp_path / "ev")])
    assert r.exit_code in (0, 1), r.output  # 1: the trial failed (a mixing index under 0.6)
    trial = json.loads((tmp_path / "ev" / "stir" / "ur5e" / "method" / "results.json").read_text())["trials"][0]
    d = trial["details"]
    assert trial["value"] == 100.0 and d["beads_in_bowl"] == 50.0 and abs(d["circles"] - 2.0) <= stir.CIRCLES_TOL
    task = stir.TASK.for_manipulandum(make("stir", "manipulandum", "bowl", 0).mesh())
    P, labels = task.bead_layout()
    assert d["mixing_index"] > stir.mixing_index(P[:, :2], labels) + 0.2  # the sorted start: about 0.25


def test_a_flared_bowl_is_judged_by_its_wall_at_each_height():
    import trimesh

    prof = [(0, 0), (0.05, 0), (0.075, 0.06), (0.07, 0.06), (0.045, 0.005), (0, 0.005)]  # 4.5 cm at the floor, 7 cm at the rim
    box = container(trimesh.creation.revolve(np.array(prof), sections=48))
    assert box.floor == pytest.approx(0.005, abs=1e-4) and box.rim == pytest.approx(0.06, abs=1e-4)
    low, high = [[0.05, 0.0, 0.008]], [[0.05, 0.0, 0.055]]  # 5 cm out: outside near the floor, inside near the rim
    assert not box.inside(np.array(low)).any() and box.inside(np.array(high)).all()


@pytest.mark.slow
@pytest.mark.parametrize("method", ["vhacd", "coacd"])
def test_the_wall_of_a_decomposed_box_is_met_along_its_parts_seams(method):
    """The body physics has (its convex parts: V-HACD's, and CoACD's, the default since stop 19) is what
    the CLI path judges: V-HACD's walls meet on the
    axes, where one ray slipped between two parts (a wall radius of 0 there: the tip judged out). Slow
    (V-HACD, 13 s); covered by benchmarks/bench_own_frame.py --tasks stir (the square box)."""
    import trimesh

    from tooluse.core.cli.substitute_eval import convex_parts

    obj, mesh = _conv("square box")
    box = container(trimesh.util.concatenate(convex_parts(mesh, method)))
    assert box.radii.min() > 0.97 * obj.truth["inner"]
    assert box.floor == pytest.approx(obj.truth["floor"], abs=1.5e-3)

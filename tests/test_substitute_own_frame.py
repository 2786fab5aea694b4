"""A user's manipulandum mesh in a frame of its own on the CLI paths (issue 14): ``tooluse eval
--manipulandum`` sets it down resting and estimates its frame; ``tooluse substitute`` estimates it and
writes the mesh in that frame."""

from __future__ import annotations

import json

import numpy as np
import pytest
import trimesh
from typer.testing import CliRunner

from tooluse.core.cli import _mount_subcommands, app
from tooluse.core.cli.substitute_eval import convex_parts
from tooluse.core.documents import Skill, load_document
from tooluse.core.substitution.evaluate import parts_inertia
from tooluse.core.substitution.frame import resting_frame
from tooluse.plugins.tasks.substitutes.generate import make

runner = CliRunner()
if not any(c.name == "substitute" for c in app.registered_commands):
    _mount_subcommands()


def _turned(mesh: trimesh.Trimesh, k: int) -> tuple[trimesh.Trimesh, np.ndarray]:
    """``mesh`` written in a random frame (any orientation, origin within 5 cm) and that frame's
    transform from the mesh's."""
    rng = np.random.default_rng([7, k])
    T = trimesh.transformations.random_rotation_matrix(rng.random(3))
    T[:3, 3] = rng.uniform(-0.05, 0.05, 3)
    return mesh.copy().apply_transform(T), T


@pytest.fixture(scope="module")
def push_files(tmp_path_factory):
    """A generated rake and block (the block in its convention frame and in two random ones)."""
    d = tmp_path_factory.mktemp("own")
    make("push", "tool", "rake", 0).mesh().export(str(d / "rake.obj"))
    block = make("push", "manipulandum", "block", 0).mesh()
    assert np.allclose(make("push", "manipulandum", "block", 0).T_conv_obj, np.eye(4))
    block.export(str(d / "block.obj"))
    for k in (1, 2):
        _turned(block, k)[0].export(str(d / f"block-{k}.obj"))
    return d


def test_a_mesh_in_two_frames_is_set_down_as_the_same_body():
    """The truth physics uses: the same body, at the same place, with the same inertia, whatever frame
    its mesh is written in (pybullet's own inertia, from the mesh's bounding box in its frame, was up to
    twice as large for the turned block)."""
    from tooluse.core.plugins import get_plugin_manager
    from tooluse.core.sim import World
    from tooluse.core.substitution.evaluate import SubstituteTask

    push = get_plugin_manager().objects("tasks")["push"]
    cfg = push.sample_config(np.random.default_rng(0))
    block = make("push", "manipulandum", "block", 0).mesh()
    src = trimesh.creation.box((0.04, 0.04, 0.04))
    bodies = []
    for k in (1, 2, 3):
        mesh, _ = _turned(block, k)
        parts = convex_parts(mesh)
        T, rec = resting_frame(src, parts)
        V = np.asarray(mesh.vertices) @ T[:3, :3].T + T[:3, 3]
        diag, R = parts_inertia(parts, 0.1)
        world = World(kinematic=True)
        try:  # the scene's body: pybullet's inertia is the parts' own
            st = SubstituteTask(push, man_parts=parts, T_conv_man=T)
            name = st.manipulandum_body(st.build_scene(world, cfg))[0]
            info = world.client.getDynamicsInfo(world.body(name), -1)
            assert np.allclose(info[2], parts_inertia(parts, info[0])[0], rtol=1e-4), (info[2], k)
        finally:
            world.close()
        bodies.append((np.sort(np.round(V, 5), axis=0), diag))
        assert abs(V[:, 2].min() + 0.02) < 1e-9  # its lowest point on the source cube's (the table)
    for V, diag in bodies[1:]:  # the same surface in the world (the frame may differ by the block's symmetry)
        assert np.allclose(V, bodies[0][0], atol=2e-5)
        assert np.allclose(diag, bodies[0][1], rtol=1e-6)


def _eval(d, man: str, out, *extra) -> tuple[int, dict]:
    r = runner.invoke(app, ["eval", "--task", "push", "--tool", str(d / "rake.obj"), "--manipulandum", str(d / man),
                            "--trials", "1", "--out", str(out), *extra])
    assert r.exit_code in (0, 1), r.output
    return r.exit_code, json.loads((out / "summary.json").read_text())


def _trial(summary: dict) -> tuple[float, bool]:
    """The method's one trial: its final translation error (cm) and whether it succeeded."""
    run = summary["runs"][0]
    assert run["condition"] == "method" and run["trials"] == 1
    return run["mean"], run["successes"] == 1


def test_eval_gives_the_same_outcome_in_two_random_frames_and_the_raw_frame_fails(push_files, tmp_path):
    """``tooluse eval --manipulandum``: the block in two random frames pushes as well as each other (the
    frame estimated: up exact, the origin within 0.1 mm of the truth); taken in its raw frame
    (``--manipulandum-frame convention``, the behaviour before) it fails."""
    got = []
    for k in (1, 2):
        code, s = _eval(push_files, f"block-{k}.obj", tmp_path / f"ev{k}")
        est = s["manipulandum_frame"]["estimate"]
        assert s["manipulandum_frame"]["given"] == "own" and est["up_error_deg"] < 0.01 and est["origin_error_mm"] < 0.1
        got.append((code, _trial(s)))
    (c1, (e1, ok1)), (c2, (e2, ok2)) = got
    assert ok1 and ok2 and c1 == c2 == 0, got
    assert abs(e1 - e2) < 0.5, got  # cm
    code, s = _eval(push_files, "block-1.obj", tmp_path / "raw", "--manipulandum-frame", "convention")
    e_raw, ok_raw = _trial(s)
    assert code == 1 and not ok_raw and e_raw > 2.0, (e_raw, got)
    assert s["manipulandum_frame"] == {"given": "convention", "estimate": None}


def test_eval_where_the_method_takes_the_raw_frame_fails(push_files, tmp_path, monkeypatch):
    """The check on the method's side: physics sets the body down honestly, but the method's estimate is
    replaced by the mesh's raw frame (the identity): the push misses."""
    import tooluse.core.substitution.frame as frame

    monkeypatch.setattr(frame, "estimate_frame", lambda src, sub, up: (np.eye(4), {}))
    code, s = _eval(push_files, "block-1.obj", tmp_path / "ev")
    e, ok = _trial(s)
    assert code == 1 and not ok and e > 2.0, e


def test_substitute_writes_the_manipulandum_in_the_frame_it_estimated(tmp_path):
    """``tooluse substitute --manipulandum``: a puck written turned comes back upright on the source's
    table, its centre over the source's, and the skill names that mesh."""
    from tooluse.core.documents import dump_document
    from tooluse.core.synthetic import make_demonstrations
    from tooluse.core.tristar import learn_skill

    d = tmp_path
    trimesh.creation.box((0.02, 0.02, 0.12)).export(d / "stick.obj")
    trimesh.creation.box((0.04, 0.04, 0.04)).export(d / "block.obj")
    skill = learn_skill(make_demonstrations("push", n=12, seed=0))
    skill = skill.model_copy(update={"tool": skill.tool.model_copy(update={"mesh": str(d / "stick.obj")}),
                                     "manipulandum": skill.manipulandum.model_copy(update={"mesh": str(d / "block.obj")})})
    dump_document(skill.with_hash(), d / "skill.json")
    puck = trimesh.creation.cylinder(0.025, 0.03)
    turned, _ = _turned(puck, 4)
    turned.export(d / "puck.obj")
    r = runner.invoke(app, ["substitute", str(d / "skill.json"), "--tool", str(d / "stick.obj"), "--manipulandum",
                            str(d / "puck.obj"), "-o", str(d / "sub.json")])
    assert r.exit_code == 0, r.output
    sk = load_document(d / "sub.json", Skill)
    assert sk.verify_hash() and sk.manipulandum.mesh == str(d / "sub.manipulandum.obj")
    m = trimesh.load(d / "sub.manipulandum.obj", force="mesh")
    lo, hi = m.bounds
    assert np.allclose(hi - lo, [0.05, 0.05, 0.03], atol=1e-3)  # upright: its axis on +z
    assert abs(lo[2] + 0.02) < 1e-3 and np.allclose((lo[:2] + hi[:2]) / 2, 0.0, atol=1e-3)
    r = runner.invoke(app, ["substitute", str(d / "skill.json"), "--tool", str(d / "stick.obj"), "--manipulandum",
                            str(d / "puck.obj"), "--manipulandum-frame", "convention", "-o", str(d / "raw.json")])
    assert r.exit_code == 0, r.output
    assert load_document(d / "raw.json", Skill).manipulandum.mesh == str(d / "puck.obj")
    assert not (d / "raw.manipulandum.obj").exists()


def test_a_bowl_is_set_down_open_side_up_in_any_frame():
    """A body whose parts are its hull (a solid of the bowl's outline) rests as well on the rim as on the
    base (the poses tie, and which comes first depends on the frame: the rim in frames 0, 5 and 6): the
    bowl's cavity decides, in every frame."""
    from tooluse.core.substitution.frame import resting_rotation

    bowl = make("stir", "manipulandum", "bowl", 0).mesh()  # upright in its convention frame
    for k in (0, 1, 5):
        mesh, T = _turned(bowl, k)
        R, _ = resting_rotation([mesh.convex_hull], mesh)
        up_in_bowl = T[:3, :3].T @ (R.T @ np.array([0.0, 0.0, 1.0]))
        assert up_in_bowl[2] > 0.999, (k, up_in_bowl)


@pytest.mark.slow
def test_a_concave_bowl_is_decomposed_into_many_parts():
    """V-HACD writes its hulls as one object: taken whole it was one hull, a solid lump as big as the
    bowl's hull (the stir's beads had no inside to stay in). Covered by benchmarks/bench_own_frame.py (stir)."""
    bowl = make("stir", "manipulandum", "bowl", 0).mesh()
    parts = convex_parts(bowl)
    assert len(parts) > 5 and sum(p.volume for p in parts) < 2.0 * bowl.volume < bowl.convex_hull.volume

"""Recordings (issue 20): the document, the recorder's meshes and frames, a recorded trial, the
tasks' goal geometry (on strips and in recordings), ``tooluse eval --record`` and ``tooluse view``."""

from __future__ import annotations

import gzip
import json

import numpy as np
import pytest
from typer.testing import CliRunner

from tooluse.core.cli import app, root
from tooluse.core.errors import DocumentError
from tooluse.core.plugins import get_plugin_manager
from tooluse.core.recording import Blob, Recorder, Recording, load_recording, recording_path, save_recording
from tooluse.core.sim import World

runner = CliRunner()
root._mount_subcommands()  # the lazy commands (eval, view) as `tooluse` lists them
TASKS = get_plugin_manager().objects("tasks")


# ----------------------------------------------------------------------------- the document


def test_blob_round_trip_and_its_checks():
    a = np.arange(12, dtype=float).reshape(4, 3) / 7
    b = Blob.of(a)
    assert b.shape == [4, 3] and np.allclose(b.array(), a, atol=1e-6)
    assert np.array_equal(Blob.of([[1, 2, 3]], "int32").array(), [[1, 2, 3]])
    with pytest.raises(ValueError, match="finite"):
        Blob.of([0.0, np.nan])
    with pytest.raises(ValueError, match=r"needs 24 bytes, got 12"):
        Blob(dtype="float32", shape=[2, 3], data=Blob.of(np.zeros(3)).data)


def test_recording_file_round_trip_and_bad_files(tmp_path):
    rec = Recording(kind="trial", rate_hz=30, times=Blob.of([0.0, 0.1]), figures={"value": 1.5, "success": True})
    p = save_recording(rec, tmp_path / "a.rec")
    assert p.read_bytes()[:2] == b"\x1f\x8b"  # gzip
    assert load_recording(p) == rec
    (tmp_path / "plain.rec").write_text(rec.model_dump_json())
    assert load_recording(tmp_path / "plain.rec") == rec
    with pytest.raises(DocumentError, match="cannot read"):
        load_recording(tmp_path / "missing.rec")
    (tmp_path / "bad.rec").write_bytes(gzip.compress(b'{"format": "tooluse.recording/1", "kind": "trial"}'))
    with pytest.raises(DocumentError, match="rate_hz"):
        load_recording(tmp_path / "bad.rec")
    d = json.loads(rec.model_dump_json())
    d["times"] = Blob.of([0.2, 0.1]).model_dump()
    (tmp_path / "desc.rec").write_text(json.dumps(d))
    with pytest.raises(DocumentError, match="ascending"):
        load_recording(tmp_path / "desc.rec")


def test_recording_path_names_each_of_several():
    assert recording_path("out/run.rec", "push", "ur5e", "00") == "out/run-push-ur5e-00.rec"
    assert recording_path("run", "ours") == "run-ours.rec"
    assert recording_path("a/b.rec.gz", 3) == "a/b-3.rec.gz"


# ----------------------------------------------------------------------------- the recorder


def _world_aabb(part, pose):
    from tooluse.core import se3

    T = se3.transform_from_pq(pose[:3], pose[3:])
    V = part.vertices.array() @ T[:3, :3].T + T[:3, 3]
    return V.min(axis=0), V.max(axis=0)


def test_meshes_in_their_link_frames_match_pybullets_boxes():
    """Every recorded link's triangles, put at its recorded pose, lie in the world box pybullet reports
    for it and share its centre: a box, a triangle mesh, a tool of two parts, a URDF arm (links placed
    by joints) and the cut task's putty (a body of many links)."""
    import trimesh

    from tooluse.core.taskkit import Part, ToolModel, Tr

    # the figure-built body (cylinders): pybullet's box of a mesh link is its local box turned into the
    # world (centre off the mesh's own by up to ~7 mm for the maker's UR5e shoulder), not the mesh's box
    robot = get_plugin_manager().objects("robots")["ur5e"].create(model="figure")
    cut = TASKS["cut"]
    w = World(kinematic=False)
    try:
        w.add_box("box", (0.02, 0.03, 0.04), Tr(0.5, 0.1, 0.04) @ np.diag([1.0, 1, 1, 1]))
        w.add_mesh("mesh", trimesh.creation.box((0.05, 0.02, 0.01)), Tr(0.3, -0.2, 0.1))
        ToolModel("t", (Part("box", (0.1, 0.02, 0.02), Tr(0.05, 0, 0)), Part("cylinder", (0.01, 0.1), Tr(0, 0, 0.05)))
                  ).add_to(w, Tr(0.6, 0.3, 0.3), "tool")
        import pybullet as pb

        c = w.client  # a body whose centre of mass is off its frame (pybullet reports the COM's pose)
        col = c.createCollisionShape(pb.GEOM_BOX, halfExtents=[0.02, 0.01, 0.01], collisionFramePosition=[0.05, 0, 0])
        vis = c.createVisualShape(pb.GEOM_BOX, halfExtents=[0.02, 0.01, 0.01], visualFramePosition=[0.05, 0, 0])
        w.bodies["offset"] = c.createMultiBody(0.3, col, vis, [0.4, 0.4, 0.2], [0, 0, 0.38268343, 0.92387953],
                                               baseInertialFramePosition=[0.03, 0.01, 0])
        arm = w.add_robot(robot)
        arm.set_joints(robot.home + 0.3)
        cut.build_scene(w, cut.sample_config(np.random.default_rng(1)))
        rec = Recorder("trial", rate_hz=None)
        rec.sample(w, 0.0, "preparation")
        got = {(b.name): b for b in rec.recording().bodies}
        body_of = {n: b for n, b in w.bodies.items()}
        checked = 0
        for name, track in got.items():
            if not track.parts:
                continue
            base, _, link = name.partition("/")
            bid = body_of.get(base)
            if bid is None:
                continue
            li = -1
            if link and link != "base":
                li = next(j for j in range(c.getNumJoints(bid)) if c.getJointInfo(bid, j)[12].decode() == link)
            lo = np.min([_world_aabb(p, track.poses.array()[0])[0] for p in track.parts], axis=0)
            hi = np.max([_world_aabb(p, track.poses.array()[0])[1] for p in track.parts], axis=0)
            a_lo, a_hi = (np.array(v) for v in c.getAABB(bid, li))
            margin = 0.006  # pybullet pads its boxes by a collision margin; cylinders are 20-gons here
            assert np.all(lo >= a_lo - margin) and np.all(hi <= a_hi + margin), (name, lo, hi, a_lo, a_hi)
            # pybullet's box of a turned shape is loose, but centred on it like ours (symmetric shapes)
            assert np.allclose((lo + hi) / 2, (a_lo + a_hi) / 2, atol=0.003), (name, lo, hi, a_lo, a_hi)
            checked += 1
        assert checked >= 12, sorted(got)
    finally:
        w.close()


def test_the_recorder_samples_at_its_rate_holds_still_bodies_once_and_marks_spans():
    w = World(kinematic=False)
    try:
        w.add_table()
        w.add_box("falling", (0.02, 0.02, 0.02), np.array([[1, 0, 0, 0.5], [0, 1, 0, 0], [0, 0, 1, 0.2], [0, 0, 0, 1.0]]))
        every, at30 = Recorder("trial", rate_hz=None), Recorder("trial", rate_hz=30.0)
        for k in range(240):
            w.step()
            label = "preparation" if k < 120 else "contact"
            every.sample(w, (k + 1) / 240, label)
            at30.sample(w, (k + 1) / 240, label)
        a, b = every.recording(), at30.recording()
        assert len(a.times.array()) == 240 and 29 <= len(b.times.array()) <= 31
        tracks = {t.name: t for t in b.bodies}
        assert tracks["table"].poses.shape == [1, 7]  # static: one pose
        z = tracks["falling"].poses.array()[:, 2]
        assert z[0] > z[-1] + 0.05  # it fell
        assert [s.label for s in b.spans] == ["preparation", "contact"]
        assert abs(b.spans[0].t1 - 0.5) < 0.01 and abs(b.spans[1].t1 - 1.0) < 1e-6
        assert b.contacts is not None and b.contacts.force.array().max() > 0  # it landed on the table
    finally:
        w.close()


def test_contacts_carry_the_friction_that_slows_a_sliding_box():
    """A box sliding along +x on the table: at each contact the recorded friction lies in the table's
    plane, the box feels it against its motion, and sliding it is mu_box * mu_table of the normal force."""
    with World() as w:
        w.add_table()
        box = w.add_box("box", (0.02, 0.02, 0.02), np.array([[1, 0, 0, 0.5], [0, 1, 0, 0], [0, 0, 1, 0.0201], [0, 0, 0, 1.0]]),
                        mass=0.2, friction=0.5)
        w.step(60)  # settled on the table (its friction 0.6)
        w.client.resetBaseVelocity(box, [0.5, 0, 0])
        rec = Recorder("trial", rate_hz=None)
        for k in range(30):  # it stops after about 40 steps (0.5 m/s at 0.3 g)
            w.step(1)
            rec.sample(w, k / 240)
        c = rec.recording().contacts
    fr, n, N, L = c.frame.array(), c.normal.array(), c.force.array(), c.friction.array()
    assert len(fr) > 30 and np.abs(np.einsum("ij,ij->i", n, L)).max() < 1e-4  # lateral: across the normal
    on_box = np.sign(n[:, 2:3]) * L  # on the first body (+L) where the normal points up to it, else -L
    assert (on_box[:, 0] < 0).all() and np.abs(on_box[:, 1]).max() < 0.02 * np.abs(on_box[:, 0]).max()
    assert np.linalg.norm(L, axis=1).sum() / N.sum() == pytest.approx(0.5 * 0.6, rel=0.03)


def test_a_body_added_late_and_removed_is_shown_only_meanwhile():
    w = World(kinematic=True)
    try:
        rec = Recorder("plan", rate_hz=None, contacts=False)
        rec.sample(w, 0.0)
        w.add_box("late", (0.01, 0.01, 0.01), np.eye(4))
        rec.sample(w, 0.1)
        w.remove("late")
        rec.sample(w, 0.2)
        (late,) = [b for b in rec.recording().bodies if b.name == "late"]
        assert late.first == 1 and late.last == 1
    finally:
        w.close()


# ----------------------------------------------------------------------------- goal geometry


def test_goal_geometry_of_push_cut_and_write_is_where_their_goals_are():
    from tooluse.plugins.tasks import cut, write

    rng = np.random.default_rng(3)
    cfg = TASKS["push"].sample_config(rng)
    (g,) = TASKS["push"].goal_geometry(cfg)
    assert g.kind == "pose" and np.allclose(g.pose, cfg.manipulandum_goal.matrix())
    cfg = TASKS["cut"].sample_config(rng)
    (line,) = TASKS["cut"].goal_geometry(cfg)
    T = cfg.manipulandum_start.matrix()
    local = (line.points - T[:3, 3]) @ T[:3, :3]  # in the block's frame
    assert np.allclose(local[:, 0], 0.0, atol=1e-9) and np.allclose(local[:, 2], cut.PUTTY[2] / 2, atol=1e-3)
    assert np.isclose(np.ptp(local[:, 1]), cut.PUTTY[1])
    cfg = TASKS["write"].sample_config(rng)
    (r,) = TASKS["write"].goal_geometry(cfg)
    assert r.kind == "line" and len(r.points) > 50
    d = np.linalg.norm(r.points[:, None, :2] - write.target_trace(cfg)[None, ::20, :2], axis=2).min(axis=0)
    assert d.max() < 0.003  # the drawn R follows the target trace


def test_the_cut_line_is_drawn_on_the_strip_frames():
    """Issue 13's item: cut's line is on the pictures (magenta pixels where the line projects)."""
    from tooluse.core.evaluation import media

    cut = TASKS["cut"]
    cfg = cut.sample_config(np.random.default_rng(0))
    lines = media.goal_polylines(cut, cfg)
    assert any(c == (220, 0, 220) for _, c in lines)
    w = World(kinematic=True)
    try:
        c = np.array(cfg.manipulandum_start.position)
        cam = {"eye": tuple(c + [0.3, -0.3, 0.3]), "target": tuple(c), "width": 160, "height": 120}
        img = np.zeros((120, 160, 3), np.uint8)
        drawn = media.draw_goal(img, lines, w.client, cam)
        assert ((drawn[..., 0] == 220) & (drawn[..., 1] == 0)).sum() >= 10
    finally:
        w.close()


# ----------------------------------------------------------------------------- a recorded trial, eval --record, view


@pytest.fixture(scope="module")
def push_trial(recorded_push):
    """``tooluse eval --task push --trials 1 --record push.rec --out OUT`` (conftest.py, once a session)."""
    return recorded_push


def test_eval_record_writes_a_recording_of_the_trial_linked_from_results_and_report(push_trial):
    rec = load_recording(push_trial / "push.rec")
    res = json.loads((push_trial / "out" / "push" / "ur5e" / "method" / "results.json").read_text())
    trial = res["trials"][0]
    assert trial["recording"] == str(push_trial / "push.rec")
    assert rec.kind == "trial" and rec.figures["value"] == pytest.approx(trial["value"], abs=1e-6)
    assert rec.figures["success"] is trial["success"] and "metric" in rec.figures
    assert [s.label for s in rec.spans][:4] == ["preparation", "contact", "functional", "finishing"]
    names = {b.name for b in rec.bodies}
    assert {"block", "tool", "table"} <= names and any(n.startswith("ur5e/") for n in names)
    block = next(b for b in rec.bodies if b.name == "block").poses.array()
    assert np.linalg.norm(block[-1, :2] - block[0, :2]) > 0.05  # the block was pushed
    goal = np.array(res["trials"][0]["config"]["manipulandum_goal"]["position"])
    assert np.linalg.norm(block[-1, :2] - goal[:2]) < 0.02
    assert {ln.kind for ln in rec.lines} >= {"commanded", "reached", "goal"}
    assert rec.markers and np.allclose(rec.markers[0].pose[:3], goal, atol=1e-6)
    assert rec.contacts is not None and rec.images  # the tool touched the block; the strip's frames
    assert 28 <= len(rec.times.array()) / rec.duration_s() <= 32  # 30 Hz by default
    page = (push_trial / "out" / "report.html").read_text()
    assert 'href="../push.rec"' in page and "trial_00.png" in page and "tooluse view" in page


def _world_points(track, k: int) -> np.ndarray:
    """The track's mesh vertices (all parts) in the world at sample ``k``."""
    from tooluse.core import se3

    P = track.poses.array()
    q = P[min(max(k - track.first, 0), len(P) - 1)].astype(float)
    T = se3.transform_from_pq(q[:3], q[3:])
    V = np.vstack([part.vertices.array() for part in track.parts])
    return V @ T[:3, :3].T + T[:3, 3]


def test_the_trial_draws_the_gripper_on_the_flange_closed_on_the_tool_and_says_it_is_drawn(push_trial):
    """The physics holds the tool by friction constraints (no finger bodies): the recording draws a
    gripper, marked visual-only and named so, whose two fingers touch the tool's handle from either side
    at every sample and which moves with the flange (not with the tool, when it slips)."""
    rec = load_recording(push_trial / "push.rec")
    drawn = [b for b in rec.bodies if b.visual_only]
    assert [b.name for b in drawn] == ["gripper (drawn, not simulated)"]
    assert rec.figures["gripper"] == "drawn, not simulated" and "friction hold" in rec.figures["grip_model"] and not any(b.visual_only for b in rec.bodies if b is not drawn[0])
    grip, flange = drawn[0], next(b for b in rec.bodies if b.name == "ur5e/flange")
    tool = next(b for b in rec.bodies if b.name == "tool")
    assert np.allclose(grip.poses.array(), flange.poses.array()[grip.first - flange.first:][:len(grip.poses.array())], atol=1e-6)
    assert grip.poses.shape[0] > 10 and grip.last is None  # it moves along the whole trial
    from tooluse.core import se3

    for k in (0, len(rec.times.array()) // 2, len(rec.times.array()) - 1):  # in the flange's frame at sample k
        q = flange.poses.array()[min(k - flange.first, flange.poses.shape[0] - 1)].astype(float)
        T_flange_world = se3.inv(se3.transform_from_pq(q[:3], q[3:]))
        T = _world_points(tool, k) @ T_flange_world[:3, :3].T + T_flange_world[:3, 3]
        slab = T[(T[:, 2] > -1e-3) & (T[:, 2] < 0.045)]  # the handle between the fingers
        a, b = (part.vertices.array() for part in grip.parts[:2])  # the fingers, already in the flange frame
        across = int(np.argmax(np.abs(a.mean(axis=0) - b.mean(axis=0))))
        lo, hi = sorted((a, b), key=lambda F: F[:, across].mean())
        assert abs(lo[:, across].max() - slab[:, across].min()) < 1e-3  # each finger's inner face on the handle
        assert abs(hi[:, across].min() - slab[:, across].max()) < 1e-3
        assert hi[:, across].min() - lo[:, across].max() > 0.01  # on either side of it (the handle is 16 mm)


def test_view_writes_a_self_contained_player_and_refuses_bad_files(push_trial, tmp_path):
    out = tmp_path / "p.html"
    r = runner.invoke(app, ["view", str(push_trial / "push.rec"), "--html", str(out)])
    assert r.exit_code == 0, r.output
    page = out.read_text()
    assert "__VISER_EMBED_DATA__" in page  # the scene is in the page, with the figures and components beside
    assert "<td>success</td><td>True</td>" in page and "<td>functional</td>" in page
    import re  # nothing is fetched from the network (only XML namespaces name a host): it works offline

    assert "https://" not in page and set(re.findall(r"http://[\w.]+", page)) <= {"http://www.w3.org"}
    r = runner.invoke(app, ["view", str(tmp_path / "none.rec")])
    assert r.exit_code == 2 and "cannot read" in r.output
    (tmp_path / "junk.rec").write_bytes(b"\x1f\x8bnot gzip")
    r = runner.invoke(app, ["view", str(tmp_path / "junk.rec")])
    assert r.exit_code == 2 and "gzip" in r.output


def test_the_viewer_puts_bodies_where_the_recording_has_them_at_each_time(push_trial):
    from tooluse.core.recording.viewer import _free_port, serve

    rec = load_recording(push_trial / "push.rec")
    v = serve(rec, port=_free_port())
    try:
        i = next(k for k, b in enumerate(rec.bodies) if b.name == "block")
        frame, P, first, _ = v.scene._bodies[i]
        for t in (0.0, rec.duration_s() / 2, rec.duration_s()):
            k = v.set_time(t)
            assert np.allclose(frame.position, P[k - first, :3], atol=1e-6)
            assert np.allclose(frame.wxyz, P[k - first, [6, 3, 4, 5]], atol=1e-6)
        assert v.slider.value == pytest.approx(rec.duration_s(), abs=1e-5)
        func = next(s for s in rec.spans if s.label == "functional")  # the "go to" list of components
        v.goto.value = next(c for c in v.goto.options if "functional" in c)
        assert v.slider.value == pytest.approx(func.t0, abs=1e-5)
        assert v.scene.k == v.scene.index(func.t0)
        fr, lat = rec.contacts.frame.array(), rec.contacts.friction.array()
        k = int(fr[np.argmax(np.linalg.norm(lat, axis=1))])  # the sample of the largest friction force
        v.set_time(float(rec.times.array()[k]))
        seg = np.asarray(v.scene._friction_node.points)  # its yellow strokes, one a contact point, along the force
        assert v.scene._friction_node.visible and len(seg) == (fr == k).sum()
        i = int(np.argmax(np.linalg.norm(lat[fr == k], axis=1)))
        d = seg[i, 1] - seg[i, 0]
        assert np.dot(d, lat[fr == k][i]) > 0.99 * np.linalg.norm(d) * np.linalg.norm(lat[fr == k][i])
    finally:
        v.close()


def test_view_serves_on_the_given_port_for_a_while(push_trial):
    from tooluse.core.recording.viewer import _free_port

    port = _free_port()
    r = runner.invoke(app, ["view", str(push_trial / "push.rec"), "--port", str(port), "--for", "0.3"])
    assert r.exit_code == 0, r.output
    assert f"http://127.0.0.1:{port}/" in r.output


# ----------------------------------------------------------------------------- plugins' recordings


def test_a_ros_run_is_recorded_from_the_joint_states_it_received(tmp_path):
    """``tooluse run --record``: the arm in the recording follows the joint states the driver sent
    back (here made up: the commanded path with a lag), with the task's scene and its goal."""
    from tooluse.plugins.robots.ros.backend import FollowReport
    from tooluse.plugins.robots.ros.motion import joint_move, time_trajectory
    from tooluse.plugins.robots.ros.profiles import resolve
    from tooluse.plugins.robots.ros.run import Plan, RunReport, record_run

    rb = resolve("ros1:ur5e")
    push = TASKS["push"]
    cfg = push.sample_config(np.random.default_rng(0), rb.model.workspace)
    q0 = rb.model.home
    q = np.array([q0 + [0.0, 0.01 * k, -0.01 * k, 0.0, 0.0, 0.0] for k in range(20)])
    motion = time_trajectory(q, rb.limits, 0.2)
    approach = joint_move(q0, q[0], rb.limits, 0.1)
    plan = Plan(rb, q0, approach, motion, ["functional"] * len(motion.t), push.training_grasp(), task=push, config=cfg)
    samples = [(float(t), q[max(0, k - 1)]) for k, t in enumerate(motion.t)]  # one waypoint behind
    report = RunReport(FollowReport(0.0, 0.0, 0.1, 0.0, [(0.0, q0)]), FollowReport(0.0, 0.01, motion.duration, 0.001, samples))
    rec = load_recording(record_run(plan, report, tmp_path / "run.rec"))
    assert rec.kind == "run" and rec.figures["joint_state_samples"] == len(samples) + 1
    assert {"block", "tool"} <= {b.name for b in rec.bodies} and rec.markers  # the task's scene and its goal
    wrist = next(b for b in rec.bodies if b.name == "ur5e/wrist_3_link").poses.array()
    assert len(wrist) > 3 and np.linalg.norm(wrist[-1, :3] - wrist[0, :3]) > 0.02  # the arm moved
    assert {ln.kind for ln in rec.lines} >= {"commanded", "reached"}


def test_the_planners_tested_affordances_are_drawn_feasible_and_rejected():
    from types import SimpleNamespace

    from tooluse.plugins.planners.affordance import AffordanceResult, Axis
    from tooluse.plugins.planners.record import record_affordances

    S = np.array([0, 0, 0, 1.0, 0, 0])  # translation along world x
    ax = Axis(S, "world", np.eye(4), 0.0, 0.1)
    res = AffordanceResult(True, True, [ax], [[(0.0, 0.04)]])
    planner = SimpleNamespace(scene=SimpleNamespace(s=1.0), cache={("push", "celery", "table", ()): (res, False)})
    rec = Recorder("plan", rate_hz=None)
    assert record_affordances(rec, planner) == 1
    lines = rec.recording().lines
    assert [ln.kind for ln in lines] == ["sampled", "rejected"]
    ok, bad = (ln.points.array() for ln in lines)
    # feasible up to 0.04 on the 1 cm grid; the green run reaches the first rejected point (0.05), red goes on to 0.1
    assert ok[:, 0].max() == pytest.approx(0.05, abs=1e-6) and bad[:, 0].min() == pytest.approx(0.05, abs=1e-6)
    assert bad[:, 0].max() == pytest.approx(0.1, abs=1e-6)


def test_eval_with_a_substitute_tool_records_the_substitutes_own_body(tmp_path, narrow_rake):
    """``tooluse eval --task push --tool MESH --trials 1 --record FILE``: the recording holds the trial
    with the substitute's own body (its convex parts, here a rake whose head is 3 cm narrower than
    the source's), the reached path and the figures."""
    from tooluse.plugins.tasks import push

    mesh = narrow_rake
    root._mount_subcommands()
    out, rec_path = tmp_path / "out", tmp_path / "sub.rec"
    r = runner.invoke(app, ["eval", "--task", "push", "--tool", str(mesh), "--trials", "1", "--record", str(rec_path),
                            "--out", str(out)])
    assert r.exit_code in (0, 1), r.output  # 1: the trial failed (a figure); the recording is made either way
    rec = load_recording(rec_path)
    assert rec.kind == "trial" and "substitute" in rec.title and rec.figures["task"] == "push"
    tool = next(b for b in rec.bodies if b.name.startswith("tool"))
    verts = np.vstack([p.vertices.array() for p in tool.parts])
    widths = sorted(np.ptp(verts, axis=0))
    assert abs(widths[1] - (push.BAR[1] - 0.03)) < 0.004 or abs(widths[0] - (push.BAR[1] - 0.03)) < 0.004, widths
    assert len(rec.times.array()) > 10


def test_a_portfolio_plan_records_the_winners_plan_as_its_process_replayed_it(tmp_path):
    """``tooluse plan constrained1 --planner portfolio --record FILE``: TAAMP answers first (about 1 s
    against TAMP's 8 s); its process replays its plan in its own world and that recording is kept, with
    its tested affordance axes, the celery moving to the stove, and the race's figures."""
    from tooluse.plugins.planners.cli import plan_app
    from tooluse.plugins.planners.scenes import make_scene

    path = tmp_path / "portfolio.rec"
    r = runner.invoke(plan_app, ["constrained1", "--planner", "portfolio", "--timeout", "60", "--json",
                                 "--record", str(path)])
    assert r.exit_code == 0, r.output
    out = json.loads(r.output.strip().splitlines()[-1])
    assert out["status"] == "solved" and out["winner"] == "taamp" and out["recording"] == str(path)
    rec = load_recording(path)
    assert rec.kind == "plan" and rec.figures["portfolio_winner"] == rec.figures["planner"] == "taamp"
    assert rec.figures["replay_ok"] is True and rec.figures["status"] == "solved"
    assert rec.figures["plan"] == "; ".join(f"{a['action']}({', '.join(a['args'])})" for a in out["plan"])
    assert [s.label.split()[0] for s in rec.spans[1:]] == [a["action"] for a in out["plan"] if a["action"] not in ("wash", "cook")]
    celery = next(b for b in rec.bodies if b.name == "celery").poses.array()
    scene = make_scene("constrained1", "iiwa")
    assert scene.region_of(celery[0, :3]) != "stove" and scene.region_of(celery[-1, :3]) == "stove"
    assert any(b.poses.shape[0] > 10 for b in rec.bodies if b.name.startswith("iiwa"))  # the arm moved
    axes = [ln for ln in rec.lines if ln.kind in ("sampled", "rejected")]
    assert rec.figures["affordance_axes_drawn"] > 0 and any(ln.kind == "sampled" for ln in axes)
    assert not list(tmp_path.glob(".portfolio-*"))  # the racers' own files are gone

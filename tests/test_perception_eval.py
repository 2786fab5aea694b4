"""``tooluse eval --perception``: the plumbing with a fake back-end, symmetries, and one rgbd trial."""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
import trimesh
import typer
from typer.testing import CliRunner

from tooluse.core import cli_eval, se3
from tooluse.core import evaluation as E
from tooluse.core.documents import ObjectRef
from tooluse.core.interfaces import GraspEstimate, NotFound, PoseEstimate
from tooluse.core.plugins import get_plugin_manager
from tooluse.core.tristar import learn_skill
from tooluse.plugins.robots import ur5e
from tooluse.plugins.tasks.cut import TASK as CUT
from tooluse.plugins.tasks.knock import TASK as KNOCK
from tooluse.plugins.tasks.push import TASK as PUSH


class FakePerception:
    """Poses off the truth by a known offset (or not found at all)."""

    name = "fake"

    def __init__(self, dx_m: float = 0.005, missing: bool = False) -> None:
        self.dx_m, self.missing, self.calls = dx_m, missing, []

    def estimate_object_pose(self, world, name, model_mesh=None):
        self.calls.append(("object", name, model_mesh is not None))
        if self.missing:
            raise NotFound(f"{name} not found: fake camera is blind")
        return PoseEstimate(se3.transform_from(p=[self.dx_m, 0, 0]) @ world.pose(name), 0.9, "fake")

    def estimate_tool_in_gripper(self, world, robot, tool_name, tool_mesh=None):
        self.calls.append(("tool", tool_name, tool_mesh is not None))
        F = robot.flange_pose()
        T = world.pose(tool_name)
        return GraspEstimate(se3.inv(F) @ T, T, F, 0.95, "fake")


@pytest.fixture(scope="module")
def push_skill():
    return learn_skill(PUSH.demonstrate(20, 0))


def test_symmetries_of_box_and_bell_and_the_upright_choice():
    assert len(E.symmetries(trimesh.creation.box((0.04, 0.04, 0.04)))) == 24
    assert len(E.symmetries(trimesh.creation.box((0.08, 0.04, 0.03)))) == 4
    _, bell = KNOCK.manipulandum_body({})
    syms = E.symmetries(bell)
    # a 32-sided cylinder: its 32 turns about the axis, each also end over end about the middle
    assert len(syms) == 64
    assert len(E.symmetries(trimesh.creation.cylinder(0.01, 0.05, sections=7))) == 14  # no quarter turn: 7 x 2
    T_true = se3.transform_from(se3.so3_exp([0, 0, 0.3]), [0.5, 0.1, 0.0])
    flipped = T_true @ next(S for S in syms if S[2, 2] < 0)  # the same cylinder, frame at its top
    T = E.canonical_pose(flipped, syms)
    assert T[2, 2] > 0.99 and np.allclose(T[:3, 3], T_true[:3, 3], atol=1e-9)
    assert E.pose_errors(flipped, T_true, syms)[0] == pytest.approx(0.0, abs=1e-6)


def test_manipulandum_body_from_the_task_or_the_scene():
    assert PUSH.manipulandum_body({})[0] == "block"
    assert CUT.manipulandum_body({})[1].extents == pytest.approx([0.08, 0.04, 0.03])
    old = SimpleNamespace(manipulandum=ObjectRef(name="thing"))
    assert E.manipulandum_body(old, {"target": "bell"}) == ("bell", None)
    assert E.manipulandum_body(old, {}) == ("thing", None)
    assert E.manipulandum_body(old, {"a": "x", "b": "y"}) == ("thing", None)


def test_fake_perception_plans_with_its_poses_and_records_the_errors(push_skill, tmp_path):
    fake = FakePerception(0.005)
    run = E.evaluate_task(PUSH, ur5e.create(), push_skill, trials=1, seed=0, perception=fake)
    t = run.trials[0]
    assert [c[0] for c in fake.calls] == ["object"] + ["tool"] * len(E.GRASP_VIEWS)
    assert all(c[2] for c in fake.calls)  # the task's models were passed on
    assert t.result.details["manipulandum_error_mm"] == pytest.approx(5.0, abs=0.01)
    assert t.result.details["grasp_error_mm"] == pytest.approx(0.0, abs=0.01)
    assert t.result.reachable and t.perception["backend"] == "fake"
    doc = run.to_json()
    assert doc["perception"] == "fake" and doc["trials"][0]["details"]["manipulandum_error_mm"] == pytest.approx(5.0, abs=0.01)
    assert doc["summary"]["perception"]["manipulandum_error_mm"]["median"] == pytest.approx(5.0, abs=0.01)
    json.dumps(doc)


def test_not_found_fails_the_trial_with_the_reason(push_skill):
    run = E.evaluate_task(PUSH, ur5e.create(), push_skill, trials=2, seed=0, perception=FakePerception(missing=True))
    assert len(run.trials) == 2
    for t in run.trials:
        assert not t.result.success and "not found" in t.reason and "not found" in t.perception["error"]
        assert t.reason.startswith("not perceived: ") and t.to_json()["perceived"] is False
    s = run.summary()
    assert s["successes"] == 0 and s["perception"]["failed"] == 2 and s["perception"]["estimated"] == 0
    # a trial perception failed on was never planned: "not perceived", not "unreachable"
    assert s["not_perceived"] == 2 and s["unreachable"] == 0
    from tooluse.core.cli.eval import _fmt_seeds
    from tooluse.core.cli.outcomes import cell

    assert cell(run).startswith("0/2 perceived: ") and "reached" not in cell(run)
    assert _fmt_seeds([run, run]).startswith("not perceived (4/4): ") and "unreachable" not in _fmt_seeds([run, run])


def test_unknown_perception_plugin_exits_2():
    app = typer.Typer()
    cli_eval.register(app)
    app.command("noop")(lambda: None)
    r = CliRunner().invoke(app, ["eval", "--task", "push", "--perception", "nope", "--trials", "1"])
    assert r.exit_code == 2 and "no perception plugin named 'nope'" in r.stderr


def test_rgbd_eval_trial_runs_and_records_a_small_perceived_error(push_skill, tmp_path):
    # about 10 s: five grasp views and the block, then the trial in physics; recorded (tooluse view):
    # the perception cameras' clouds and depth images are in the recording, and the same trial
    # unrecorded perceives the same (recording the captures changes nothing)
    from tooluse.core.recording import load_recording

    rgbd = get_plugin_manager().get("perception", "rgbd")
    run = E.evaluate_task(PUSH, ur5e.create(), push_skill, trials=1, seed=0, perception=rgbd,
                          record=lambda i: tmp_path / f"push-{i}.json")
    d = run.trials[0].result.details
    assert run.trials[0].reason is None
    assert d["manipulandum_error_mm"] < 3.0 and d["grasp_error_mm"] < 5.0
    assert run.trials[0].perception["manipulandum_symmetries"] == 24
    rec = load_recording(run.trials[0].recording)
    names = {c.name for c in rec.clouds}
    assert {n.split("/")[1] for n in names} == {"left", "right"} and len(names) >= 4
    assert len(rec.images) == len(rec.clouds) and all(c.points.array().shape[0] > 500 for c in rec.clouds)
    plain = E.evaluate_task(PUSH, ur5e.create(), push_skill, trials=1, seed=0, perception=rgbd)
    assert plain.trials[0].result.details["manipulandum_error_mm"] == d["manipulandum_error_mm"]
    assert rgbd.keep_captures is False and rgbd.take_captures() == []


def test_knife_seen_edge_up_from_one_view_is_turned_back_by_free_space():
    # cut's second grasp, last joint turned a quarter: the plain fit (without RgbdPerception._unflip)
    # puts the knife edge up here, 23.6 mm and 179 degrees off
    from tooluse.core.sim import World
    from tooluse.plugins.perception.rgbd import RgbdPerception

    robot = ur5e.create()
    G = CUT.grasps()[1]
    with World(kinematic=True) as w:
        CUT.build_scene(w, CUT.sample_config(E.trial_rng(0, "cut", 1), robot.workspace))
        arm = w.add_robot(robot)
        CUT.add_tool(w, arm.flange_pose() @ G, "tool")
        arm.attach_tool("tool", G)
        q = np.array(arm.joints())
        q[-1] += np.pi / 2
        arm.set_joints(q)
        per = RgbdPerception(seed=0)
        g = per.estimate_tool_in_gripper(w, arm, "tool", CUT.tool_mesh())
    dp, dr = se3.pose_distance(g.T_flange_tool, G)
    assert dp < 0.006 and np.degrees(dr) < 3.0


def test_a_manipulandum_perceived_nearly_level_is_set_level_on_the_table():
    """Gravity's prior on a perceived object at rest: within 5 degrees of level it is turned level (about
    its origin, its yaw kept) and put on the z = 0 table; tilted further it is left as seen."""
    import trimesh

    from tooluse.core import se3
    from tooluse.core.evaluation.perception import level_on_table

    box = trimesh.creation.box((0.04, 0.04, 0.04))  # centred: its bottom 2 cm below its frame
    seen = se3.transform_from(se3.so3_exp([np.deg2rad(3.0), 0.0, 0.0]) @ se3.so3_exp([0, 0, 0.7]), [0.5, 0.1, 0.0185])
    T, deg = level_on_table(seen, box)
    assert deg == pytest.approx(3.0, abs=1e-6) and np.allclose(T[:3, 2], [0, 0, 1], atol=1e-9)
    assert T[2, 3] == pytest.approx(0.02, abs=1e-9) and np.allclose(T[:2, 3], seen[:2, 3])
    assert np.degrees(np.arctan2(T[1, 0], T[0, 0])) == pytest.approx(np.degrees(0.7), abs=0.2)  # the yaw stays
    lying = se3.transform_from(se3.so3_exp([np.deg2rad(12.0), 0.0, 0.0]), [0.5, 0.1, 0.03])
    T, deg = level_on_table(lying, box)
    assert deg == 0.0 and np.allclose(T, lying)


def test_level_on_table_levels_by_the_face_a_mesh_rests_on_not_its_frame_axes():
    """A mesh written in a frame whose z axis is 3 degrees off its standing axis (a scan, a generated
    substitute), seen resting level with half a degree of sensor tilt, is levelled onto the face it stands
    on: its bottom flat on the table, within 0.1 degrees of the truth. The rule that made the frame's
    nearest body axis vertical tilted it by the frame's 3 degrees."""
    import trimesh

    from tooluse.core import se3
    from tooluse.core.evaluation.perception import level_on_table, pose_errors

    F = se3.transform_from(se3.so3_exp([np.deg2rad(3.0), np.deg2rad(1.0), 0.0]), [0.01, -0.02, 0.015])
    block = trimesh.creation.box((0.06, 0.04, 0.03)).apply_transform(se3.inv(F))  # conv frame at F in its own
    for yaw in (0.0, 1.1, 2.5):
        T_true = se3.transform_from(se3.so3_exp([0.0, 0.0, yaw]), [0.5, 0.1, 0.015]) @ F  # resting level, z = 0
        noise = se3.transform_from(se3.so3_exp([0.0, np.deg2rad(0.5), 0.0]), [0.0, 0.0, 0.001])
        seen = noise @ T_true
        T, deg = level_on_table(seen, block)
        v = np.asarray(block.vertices) @ T[:3, :3].T + T[:3, 3]
        bottom = np.sort(v[:, 2])[:4]
        assert np.allclose(bottom, 0.0, atol=1e-6)  # four corners on the table: flat on its face
        dp, dr, _ = pose_errors(T, T_true, [np.eye(4)])
        assert dr < 0.1 and dp < 1.0 and deg == pytest.approx(0.5, abs=0.05)
    raised = se3.transform_from(p=[0.0, 0.0, 0.024]) @ T_true  # resting on something 2.4 cm up (a tray's filler)
    c = raised[:3, :3] @ block.center_mass + raised[:3, 3]  # the sensor's tilt about the block's centre
    about = se3.transform_from(p=c) @ se3.transform_from(se3.so3_exp([0.0, np.deg2rad(0.5), 0.0])) @ se3.transform_from(p=-c)
    T, _ = level_on_table(about @ raised, block)
    dp, dr, _ = pose_errors(T, raised, [np.eye(4)])
    assert dr < 0.1 and dp < 0.1  # levelled where it lies, not dropped onto the table


def test_up_as_seen_takes_gravitys_prior_on_a_tilted_estimate_of_a_random_frame_manipulandum():
    """``up_as_seen`` with a back-end whose estimate is the truth tilted 2 degrees (a sensor's tilt): the
    up it returns is the truth's within 0.05 degrees (levelled onto the generated block's resting face,
    in its random frame); the raw estimate's up is 2 degrees off."""
    from tooluse.core import se3
    from tooluse.core.documents import Pose, TaskConfig
    from tooluse.core.interfaces import PoseEstimate
    from tooluse.core.substitution.frame import up_as_seen
    from tooluse.plugins.tasks.substitutes import make_task
    from tooluse.plugins.tasks.substitutes.generate import generate

    tool, man = generate("push", 1, 10_000)[0]  # a block in a random frame
    st = make_task("push", tool, man)
    cfg = TaskConfig(manipulandum_start=Pose.from_matrix(se3.transform_from(se3.so3_exp([0, 0, 0.4]), [0.5, 0.0, 0.02])))
    tilt = se3.transform_from(se3.so3_exp([np.deg2rad(2.0), 0.0, 0.0]))

    class Tilted:
        name = "tilted"

        def estimate_object_pose(self, world, name, mesh=None):
            return PoseEstimate(tilt @ world.pose(name), 1.0, "test")

    up_true = up_as_seen(st, cfg)
    up = up_as_seen(st, cfg, Tilted())
    assert np.degrees(np.arccos(np.clip(up @ up_true, -1, 1))) < 0.05
    raw = (tilt @ st.body_pose(cfg))[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    assert np.degrees(np.arccos(np.clip(raw @ up_true, -1, 1))) == pytest.approx(2.0, abs=0.01)

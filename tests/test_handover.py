"""Task-oriented handovers (issues 10, 15): grasp, presentation, the simulated receiver (arm, handle
from shape, RULA, the next task in physics), baseline, CLI.

The default run uses the UR5e and a few cases without the receiver's physics (source skills learned
once per session); the receiver doing the task in physics, and the whole test set on several robots,
are the slow tests below and the benchmark's (``benchmarks/bench_handover.py``).
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from tooluse.core import se3
from tooluse.plugins.tasks.handover import alignment as al
from tooluse.plugins.tasks.handover import configure as cf
from tooluse.plugins.tasks.handover import human as hu
from tooluse.plugins.tasks.handover import next_task as nt
from tooluse.plugins.tasks.handover import receiver as rc
from tooluse.plugins.tasks.handover import tools as tl
from tooluse.plugins.tasks.handover.cases import TEST_SET
from tooluse.plugins.tasks.handover.run import flipped_condition, make_robot, plan_handover, run_handover, simulate, summary


@pytest.fixture(scope="module")
def ur5e():
    return make_robot("ur5e")


@pytest.fixture(scope="module")
def screw_plan(ur5e):
    return run_handover("screw", "screwdriver", ur5e, use=False)


@pytest.fixture(scope="module")
def knock_upright(ur5e):
    return run_handover("knock", "screwdriver", ur5e, xylophone="upright", use=False)


def _angle_deg(Ra: np.ndarray, Rb: np.ndarray) -> float:
    return float(np.degrees(se3.rotation_angle(Ra.T @ Rb)))


# ------------------------------------------------------------------ geometry of the grasp


def test_primary_axis_is_the_longest_box_edge() -> None:
    T_tool_box, ext = cf.primary_axis(tl.screwdriver_mesh())
    assert ext[0] == pytest.approx(0.203, abs=2e-3)
    assert abs(T_tool_box[0, 0]) == pytest.approx(1.0, abs=1e-6)  # the screwdriver lies along its own x


def test_grasp_from_above_across_the_primary_axis() -> None:
    mesh = tl.spoon_mesh()
    T_world_tool = cf.table_pose(mesh, (0.45, 0.2), 0.3)
    assert (np.asarray(mesh.vertices) @ T_world_tool[:3, :3].T + T_world_tool[:3, 3])[:, 2].min() == pytest.approx(0.0, abs=1e-9)
    contact = np.array([[0.16, 0.0, 0.0], [0.17, 0.01, 0.0], [0.18, -0.01, 0.0]])
    g = cf.grasp_configuration(mesh, T_world_tool, contact)
    R = g.T_world_flange[:3, :3]
    assert R[:, 2] == pytest.approx([0.0, 0.0, -1.0], abs=1e-9)  # fingers perpendicular to the table
    pa = (T_world_tool @ cf.primary_axis(mesh)[0])[:3, 0]
    assert abs(R[:, 1] @ pa) < 1e-9  # opening (flange y) across the primary axis
    assert abs(R[:, 0] @ pa) == pytest.approx(1.0, abs=1e-9)
    assert g.T_world_flange[2, 3] == pytest.approx(cf.FINGER_LENGTH_M + cf.FINGER_CLEARANCE_M)  # fingertips clear the table
    # the grasp point is the contact area's box centre projected onto the axis
    assert g.point_tool[0] == pytest.approx(0.17, abs=1e-3)


@pytest.mark.parametrize("task,tool,off_handle", [("screw", "screwdriver", True), ("knock", "screwdriver", False),
                                                  ("stir", "spoon", True), ("push", "spoon", True)])
def test_grasp_point_on_the_tool_and_away_from_the_handle(task: str, tool: str, off_handle: bool, ur5e) -> None:
    plan = plan_handover(task, tool, ur5e)
    mesh = plan.tool.mesh
    g = plan.ours.grasp
    # on the tool: inside its hull (the grasp point lies on the primary axis, within the tool)
    assert trimesh.convex.convex_hull(mesh).contains(g.point_tool[None])[0]
    assert np.min(np.linalg.norm(np.asarray(mesh.vertices) - g.point_tool, axis=1)) < 0.03
    # the handle a person takes, found from the tool's shape alone: the robot's grasp (at the contact area)
    # leaves it free, except where the task strikes with the handle itself (the screwdriver knocking with
    # its butt): there the person's hand goes beside the fingers, still on the tool
    handle = hu.find_handle(mesh)
    keep = rc.HAND_M / 2 + cf.FINGER_WIDTH_M / 2 + rc.HAND_CLEARANCE_M
    s_take = nt.take_position(handle, g.s_m)
    assert abs(s_take - g.s_m) >= keep - 1e-9
    _, ext = cf.primary_axis(mesh)
    assert abs(s_take) <= ext[0] / 2
    if off_handle:
        assert abs(g.s_m - handle.s_mid) >= keep and s_take == handle.s_mid
    else:
        assert abs(g.s_m - handle.s_mid) < keep and s_take != handle.s_mid


def test_a_grasp_on_the_handle_fails_the_away_from_handle_check() -> None:
    mesh = tl.screwdriver_mesh()
    contact = np.array([[0.19, 0.0, 0.0], [0.195, 0.0, 0.001], [0.2, 0.0, 0.0]])  # the blade
    s_task, _, _ = rc.task_handle(mesh, contact)
    handle_grasp = cf.grasp_configuration(mesh, cf.table_pose(mesh, (0.4, 0.0), 0.0), np.array([[0.05, 0.0, 0.0]]))
    assert abs(handle_grasp.s_m - s_task) < rc.HAND_M / 2  # grasping the handle leaves no room for the hand
    a = rc.adjustment(mesh, contact, np.eye(4), np.eye(3)[None], handle_grasp.s_m)
    assert a.translation_m > 0.03


# ------------------------------------------------------------------ presentation


def test_presented_orientation_is_the_usage_orientation(screw_plan) -> None:
    p = screw_plan.ours.presentation
    assert p.exact
    R_used = screw_plan.usage[p.candidate, :3, :3]
    assert _angle_deg(screw_plan.ours.T_world_tool_presented[:3, :3], R_used) <= 1.0
    assert screw_plan.ours.adjustment.rotation_deg <= 1.0
    # at the fixed handover point (the tool's box centre)
    c = cf.primary_axis(screw_plan.tool.mesh)[0][:3, 3]
    T = screw_plan.ours.T_world_tool_presented
    assert np.linalg.norm(T[:3, :3] @ c + T[:3, 3] - np.asarray(screw_plan.setup.handover)) < 2e-3
    assert not screw_plan.ours.collisions


def test_level_three_follows_the_manipulandum(knock_upright, ur5e) -> None:
    flat = run_handover("knock", "screwdriver", ur5e, xylophone="flat", use=False)
    up = knock_upright
    assert flat.ours.presentation.exact and up.ours.presentation.exact
    for plan in (flat, up):
        assert plan.ours.adjustment.rotation_deg <= 1.0
        assert plan.baseline.adjustment.rotation_deg > 45.0
    # the two presentations differ by about the xylophone's turn (90 degrees)
    R_f, R_u = flat.ours.T_world_tool_presented[:3, :3], up.ours.T_world_tool_presented[:3, :3]
    assert _angle_deg(R_f, R_u) > 45.0


def test_baseline_presents_the_handle_horizontally_towards_the_person(screw_plan) -> None:
    T = screw_plan.baseline.T_world_tool_presented
    T_tool_box, ext = cf.primary_axis(screw_plan.tool.mesh)
    axis = (T @ T_tool_box)[:3, 0]
    assert abs(axis[2]) < 1e-2  # horizontal
    handle_end = T[:3, :3] @ np.array([0.0, 0.0, 0.0]) + T[:3, 3]  # the screwdriver's handle end is its origin
    centre = T[:3, :3] @ T_tool_box[:3, 3] + T[:3, 3]
    toward = screw_plan.receiver.toward
    assert (handle_end - centre) @ toward > 0.08  # the handle points at the person
    assert screw_plan.baseline.adjustment.rotation_deg > 45.0  # a screwdriver is used upright


def test_receiver_metric_counts_rotation_and_sliding() -> None:
    mesh = tl.screwdriver_mesh()
    contact = np.array([[0.19, 0.0, 0.0], [0.2, 0.0, 0.0]])
    Rz = se3.transform_from(se3.so3_exp([0.0, 0.0, np.deg2rad(30.0)]))
    T_tool_box, _ = cf.primary_axis(mesh)
    s_blade = float((se3.inv(T_tool_box) @ np.array([0.195, 0.0, 0.0, 1.0]))[0])
    a = rc.adjustment(mesh, contact, Rz, np.eye(3)[None], s_gripper_m=s_blade)
    assert a.rotation_deg == pytest.approx(30.0, abs=1e-6)
    assert a.translation_m == 0.0
    # the nearest of several usage orientations counts
    a2 = rc.adjustment(mesh, contact, Rz, np.array([np.eye(3), Rz[:3, :3]]), s_gripper_m=s_blade)
    assert a2.rotation_deg == pytest.approx(0.0, abs=1e-4)
    # the robot's fingers on the handle: the hand slides away from them
    s_handle = float((se3.inv(T_tool_box) @ np.array([0.05, 0.0, 0.0, 1.0]))[0])
    a3 = rc.adjustment(mesh, contact, Rz, np.eye(3)[None], s_gripper_m=s_handle)
    assert a3.translation_m >= rc.HAND_M / 2


def test_stand_in_alignment_finds_the_working_end() -> None:
    src = tl.screwdriver_mesh()
    src.apply_scale(0.6)
    contact = np.array([[0.118, 0.0, 0.0], [0.12, 0.0, 0.0]])
    res = al.principal_axis_alignment(src, contact, tl.screwdriver_mesh())
    assert res.method == al.STAND_IN
    assert res.contact_points[:, 0].mean() > 0.17  # the blade, not the handle


def test_test_set_covers_the_papers_pairs() -> None:
    pairs = {(c.tool, c.task) for c in TEST_SET}
    assert pairs == {("spoon", "stir"), ("spoon", "push"), ("spoon", "cut"), ("screwdriver", "push"),
                     ("screwdriver", "knock"), ("screwdriver", "screw")}
    assert {c.xylophone for c in TEST_SET if c.level == "III"} == {"flat", "upright"}


def test_unknown_tool_is_a_document_error() -> None:
    with pytest.raises(tl.ToolError, match="unknown tool 'hammer2'"):
        tl.load_tool("hammer2")


# ------------------------------------------------------------------ command line


def _cli(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tooluse.core", "handover", *args], capture_output=True, text=True,
                          timeout=300, cwd=cwd)


def _run_in_process(*args: str):
    """The ``handover`` command's own typer app, run in this process (what ``tooluse handover`` mounts)."""
    from typer.testing import CliRunner

    from tooluse.plugins.tasks.handover.cli import app

    return CliRunner().invoke(app, list(args))


def test_cli_json(tmp_path) -> None:
    r = _cli("--task", "screw", "--tool", "screwdriver", "--robot", "ur5e", "--json", "--no-use", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    data = json.loads(r.stdout)
    assert set(data) == {"ours", "baseline"}
    assert set(data["ours"]) == {"aim_rotation_deg"}
    assert data["ours"]["aim_rotation_deg"] <= 1.0 < data["baseline"]["aim_rotation_deg"]
    assert list(tmp_path.glob("*-ours.png")) and list(tmp_path.glob("*-baseline.png"))


@pytest.mark.parametrize("args,match", [
    (("--task", "nope", "--tool", "spoon"), "no task plugin named 'nope'"),
    (("--task", "push", "--tool", "missing.obj"), "tool mesh file not found"),
    (("--task", "push", "--tool", "spoon", "--xylophone", "flat"), "knock task"),
    (("--task", "knock", "--tool", "spoon", "--robot", "r2d2"), "no robot plugin named 'r2d2'"),
])
def test_cli_bad_input(tmp_path, args, match) -> None:
    r = _run_in_process(*args, "--out", str(tmp_path / "out"))
    assert r.exit_code == 2
    assert match in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1 and "Traceback" not in r.stderr
    assert not (tmp_path / "out").exists()


def test_cli_bad_pose_file(tmp_path) -> None:
    bad = tmp_path / "pose.json"
    bad.write_text('{"position": [0.5, 0.0, 0.0], "quaternion": [0, 0, 0, 3]}')
    r = _run_in_process("--task", "push", "--tool", "spoon", "--manipulandum-pose", str(bad), "--out", str(tmp_path / "o"))
    assert r.exit_code == 2 and "unit norm" in r.stderr


def test_cli_unreachable_is_exit_1(tmp_path) -> None:
    long_stick = trimesh.creation.box((1.6, 0.02, 0.02))
    path = tmp_path / "stick.stl"
    long_stick.export(path)
    r = _run_in_process("--task", "push", "--tool", str(path), "--robot", "youbot", "--out", str(tmp_path / "o"))
    assert r.exit_code == 1, r.stdout + r.stderr
    assert "error:" in r.stderr and "Traceback" not in r.stderr


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["ur5e", "baxter"])
def test_whole_test_set(robot) -> None:
    for case in TEST_SET:
        plan = run_handover(case.task, case.tool, robot, xylophone=case.xylophone, use=False)
        s = summary(plan)
        assert s["ours"]["aim_rotation_deg"] <= 15.0, case.label
        if case.level in ("II", "III") and case.task != "cut":
            assert s["baseline"]["aim_rotation_deg"] > 45.0, case.label


# ------------------------------------------------------------------ the receiver


def test_the_person_has_winters_segments_and_aaos_limits() -> None:
    arm = hu.receiver_arm(np.array([0.5, 0.0, 0.35]))
    assert arm.dof == hu.DOF == 12 and arm.name == "receiver"
    T = arm.fk(np.zeros(12))  # upright, the arm hanging: the grip below the right shoulder by the arm's length
    length = 0.186 * 1.75 + 0.146 * 1.75 + 0.4 * 0.108 * 1.75
    assert T[:3, 3] == pytest.approx([0.0, -0.259 * 1.75 / 2, (0.818 - 0.530) * 1.75 - length], abs=1e-6)
    lim = {n: (np.degrees(lo), np.degrees(hi)) for n, lo, hi in zip(arm.joint_names, arm.lower, arm.upper)}
    assert lim["elbow_flexion"] == pytest.approx((0.0, 150.0)) and lim["wrist_flexion"] == pytest.approx((-70.0, 80.0))
    assert lim["trunk_flexion"] == pytest.approx((-25.0, 80.0)) and lim["trunk_rotation"] == pytest.approx((-45.0, 45.0))
    assert lim["girdle_elevation"] == pytest.approx((-10.0, 45.0))
    # bending the trunk forward 30 degrees brings the shoulder forward (+x, the person's front) and down
    q = np.zeros(12)
    q[hu.J["trunk_flexion"]] = np.deg2rad(30.0)
    shoulder = hu._rotation_of(arm, q, 3) @ np.array([0.0, -hu.SEGMENTS["clavicle"], hu.SEGMENTS["trunk"]])
    assert shoulder[0] == pytest.approx(hu.SEGMENTS["trunk"] * 0.5) and shoulder[2] < hu.SEGMENTS["trunk"]
    hanging = arm.fk(q)[:3, 3] - shoulder
    assert np.linalg.norm(hanging) == pytest.approx(length, abs=1e-6)
    # standing across the table from the robot, the shoulder at Winter's height above the table top
    sh = hu.shoulder_position(np.array([0.5, 0.0, 0.35]))
    assert sh[2] == pytest.approx(0.818 * 1.75 - hu.TABLE_HEIGHT_M) and sh[0] > 0.5
    assert (arm.T_world_base @ np.r_[0.0, -hu.SEGMENTS["clavicle"], hu.SEGMENTS["trunk"], 1.0])[:3] == pytest.approx(sh)


def test_rula_scores_follow_the_published_tables() -> None:
    arm = hu.receiver_arm(np.array([0.5, 0.0, 0.35]))

    def q(arm_deg, trunk=(0.0, 0.0, 0.0), girdle=(0.0, 0.0)):
        return np.deg2rad(np.r_[trunk, girdle, arm_deg])

    r = hu.rula(arm, q([0.0, 0.0, 0.0, 80.0, 0.0, 0.0, 0.0]))   # upright, upper arm down, elbow 80, wrist straight
    assert (r.upper_arm, r.lower_arm, r.wrist, r.twist, r.score_a, r.trunk, r.grand) == (1, 1, 1, 1, 1, 1, 1)
    r = hu.rula(arm, q([120.0, 0.0, 0.0, 30.0, 75.0, 40.0, 0.0]))  # arm overhead, elbow nearly straight, bent wrist
    assert (r.upper_arm, r.lower_arm, r.wrist, r.twist) == (4, 2, 3, 2)
    assert r.score_a == hu.TABLE_A[3, 1, 2, 1] == 5 and r.grand == 4
    assert hu.rula(arm, q([30.0, 40.0, 0.0, 80.0, 0.0, 0.0, 0.0])).upper_arm == 3   # flexed and abducted
    assert hu.rula(arm, q([30.0, 40.0, 0.0, 80.0, 0.0, 0.0, 0.0], girdle=(20.0, 0.0))).upper_arm == 4   # raised
    # the trunk: flexed 40 degrees (3), twisted (+1): table B 5; table C row 1, column 5 = 4
    r = hu.rula(arm, q([0.0, 0.0, 0.0, 80.0, 0.0, 0.0, 0.0], trunk=(40.0, 0.0, 20.0)))
    assert (r.trunk, r.score_b, r.score_a, r.grand) == (4, 5, 1, 4)
    # the upper arm is scored against the trunk: bent forward 40 with the arm hanging from it, still 1
    r = hu.rula(arm, q([0.0, 0.0, 0.0, 80.0, 0.0, 0.0, 0.0], trunk=(40.0, 0.0, 0.0)))
    assert (r.upper_arm, r.trunk, r.score_b, r.grand) == (1, 3, 3, 3)
    assert hu.TABLE_C[6, 5] == 7 and hu.TABLE_C[2, 3] == 4 and hu.TABLE_C_B1 == (1, 2, 3, 3, 4, 4, 5, 5)


def test_the_tools_own_symmetry_is_found_from_its_shape() -> None:
    import trimesh

    assert hu.axis_symmetries(tl.load_tool("screwdriver").mesh) == (0.0, 180.0)   # round handle, flat blade
    assert hu.axis_symmetries(tl.load_tool("spoon").mesh) == (0.0,)
    assert 90.0 in hu.axis_symmetries(trimesh.creation.cylinder(0.01, 0.2, sections=24))
    # a half turn of the wrist about a screwdriver's axis is no rotation the receiver must make
    mesh = tl.load_tool("screwdriver").mesh
    T_tool_box, _ = cf.primary_axis(mesh)
    G = hu.symmetric_turns(mesh)[1]
    T_tool_grip = T_tool_box @ se3.transform_from(p=[0.02, 0.0, 0.0])
    T_take = se3.transform_from(se3.so3_exp([0.2, 0.1, 0.3]), [0.5, 0.1, 0.2])
    T_contact = T_take @ se3.inv(T_tool_grip) @ G @ T_tool_grip   # the same placement of the tool, turned
    rot, raw = nt.wrist_rotation_deg(mesh, T_tool_grip, T_take, T_contact)
    assert raw == pytest.approx(180.0, abs=0.1) and rot == pytest.approx(0.0, abs=1e-6)
    rot, raw = nt.wrist_rotation_deg(tl.load_tool("spoon").mesh, T_tool_grip, T_take, T_contact)
    assert rot == pytest.approx(180.0, abs=0.1)   # a spoon turned over is not the same placement


def test_the_handle_is_found_from_the_shape_alone() -> None:
    for name, length in (("spoon", 0.13), ("screwdriver", 0.10)):
        mesh = tl.load_tool(name).mesh
        h = hu.find_handle(mesh)
        T_tool_box, _ = cf.primary_axis(mesh)
        mid_tool = (T_tool_box @ np.array([h.s_mid, 0.0, 0.0, 1.0]))[:3]
        assert h.s_hi - h.s_lo == pytest.approx(length, abs=0.012), name
        assert mid_tool[0] == pytest.approx(length / 2, abs=0.012), name  # the handle starts at the tool's origin
        # the same tool mirrored end to end: the handle is found at the other end (no labels, no contact area)
        mirrored = mesh.copy()
        mirrored.apply_transform(se3.transform_from(se3.so3_exp([0.0, 0.0, np.pi]), [0.2, 0.0, 0.0]))
        h2 = hu.find_handle(mirrored)
        T2, _ = cf.primary_axis(mirrored)
        assert (T2 @ np.array([h2.s_mid, 0.0, 0.0, 1.0]))[0] == pytest.approx(0.2 - length / 2, abs=0.012), name


def test_flipping_turns_the_tool_end_over_end_or_about_its_axis() -> None:
    mesh = tl.spoon_mesh()
    T_tool_box, _ = cf.primary_axis(mesh)
    T = se3.transform_from(se3.so3_exp([0.3, -0.2, 0.5]), [0.5, 0.0, 0.3])
    c = (T @ T_tool_box)[:3, 3]
    for about, axis_dot in (("end", -1.0), ("axis", 1.0)):
        F = nt.flipped(mesh, T, about)
        assert (F @ T_tool_box)[:3, 3] == pytest.approx(c)  # about the box centre
        assert (F @ T_tool_box)[:3, 0] @ (T @ T_tool_box)[:3, 0] == pytest.approx(axis_dot)
    assert (nt.flipped(mesh, T, "axis") @ T_tool_box)[:3, 2] @ (T @ T_tool_box)[:3, 2] == pytest.approx(-1.0)


def test_the_receiver_takes_the_tool_where_the_robot_leaves_room() -> None:
    h = hu.Handle(0.0, 0.12, 0.02, ())
    assert nt.take_position(h, -0.05) == pytest.approx(0.06)   # fingers off the handle: its middle
    s = nt.take_position(h, 0.06)                               # fingers on its middle: beside them
    assert abs(s - 0.06) >= rc.HAND_M / 2 + cf.FINGER_WIDTH_M / 2 + rc.HAND_CLEARANCE_M - 1e-9


def test_a_flipped_screwdriver_leaves_no_comfortable_grip_for_the_task(ur5e) -> None:
    """The check that can fail (issue 15): presented blade-up, the receiver finds no grip from which the
    arm also reaches the task, or a worse posture, than presented for use (no physics here; below, slow)."""
    plan = plan_handover("screw", "screwdriver", ur5e)
    simulate(plan, plan.ours)
    good = nt.receive(plan, plan.ours.T_world_tool_presented, plan.ours.grasp.s_m, run_task=False)
    bad = flipped_condition(plan, plan.ours, use=False)
    bad.receiver = nt.receive(plan, bad.T_world_tool_presented, plan.ours.grasp.s_m, run_task=False)
    assert good.took and good.details["grip_reaches_the_task"]
    assert (not bad.receiver.took or not bad.receiver.details["grip_reaches_the_task"]
            or bad.receiver.rula_take.grand > good.rula_take.grand)


@pytest.mark.slow
@pytest.mark.parametrize("task,tool", [
    pytest.param("stir", "spoon", marks=pytest.mark.xfail(
        reason="open (issue 15): the bowl-up spoon stirs as well, with a better task posture (RULA 3 against 4); only "
               "the wrist rotation (174 against 58 deg) and RULA at taking (4 against 2) get worse", strict=False)),
    ("push", "spoon"), ("screw", "screwdriver"),
    pytest.param("cut", "spoon", marks=pytest.mark.xfail(
        reason="open (issue 15): the shell spoon's bowl rim parts the middle of the line (seed 7: 10.4 %, 5-15 cells "
               "over seeds 7-16) but is curved along it: the line's ends never meet it on the material's straight edge", 
        strict=False)),
])
def test_the_receiver_does_the_task_and_a_flipped_tool_makes_it_worse(task, tool, ur5e) -> None:
    plan = run_handover(task, tool, ur5e)
    ours = plan.ours.receiver
    assert ours.took and ours.success, ours.reason
    bad = flipped_condition(plan, plan.ours).receiver
    worse_posture = bad.rula_task is None or bad.rula_task.grand >= ours.rula_task.grand
    worse_motion = not np.isfinite(bad.rotation_deg) or bad.rotation_deg > ours.rotation_deg
    assert (not bad.success) or (worse_posture and worse_motion), bad.as_dict()


def test_the_hand_is_held_off_the_part_that_meets_the_manipulandum() -> None:
    """Knocking with the screwdriver's handle side (where Star 2 puts the contact), the hand chokes up
    towards the shaft so that the closed hand clears the contact area; stirring, it holds the middle."""
    mesh = tl.load_tool("screwdriver").mesh
    h = hu.find_handle(mesh)
    T_tool_box, _ = cf.primary_axis(mesh)
    near_butt = np.c_[np.linspace(0.0, 0.035, 5), np.full(5, 0.015), np.zeros(5)]   # tool frame: the handle's side
    s = nt.use_position(h, T_tool_box, near_butt)
    c = (se3.inv(T_tool_box) @ np.c_[near_butt, np.ones(5)].T)[0]
    assert min(abs(s - c.max()), abs(s - c.min())) >= hu.FIST_BREADTH_M / 2 - 1e-9 and h.s_lo <= s <= h.s_hi
    assert not (c.min() - hu.FIST_BREADTH_M / 2 < s < c.max() + hu.FIST_BREADTH_M / 2)
    assert abs(s - h.s_mid) > 0.01   # it moved off the middle
    assert nt.use_position(h, T_tool_box, np.array([[0.2, 0.0, 0.0]])) == pytest.approx(h.s_mid)   # the blade's end


def test_the_screwdrivers_blade_is_turned_onto_the_sources() -> None:
    """Star 2 leaves the roll of a nearly round tool about its axis to chance (13 degrees off here);
    a 1 mm blade so far off a 1.2 mm slot cannot enter it. The refined alignment lies the blade's
    width along the source's (its x), within 3 degrees."""
    from tooluse.plugins.tasks.handover.run import tool_alignment
    from tooluse.plugins.tasks.handover.source import source_skill

    ali = tool_alignment(source_skill("screw"), tl.load_tool("screwdriver"))
    width = ali.T_srctool_subtool[:3, :3] @ np.array([0.0, 1.0, 0.0])   # the blade's width (tools.py: along y)
    assert abs(width[0]) >= np.cos(np.deg2rad(3.0)), (width, ali.method)
    assert "roll refined" in ali.method


def test_the_screwdrivers_blade_ends_where_the_sources_tip_does() -> None:
    """Star 2 matches the contact areas and leaves the screwdriver's blade 0.83 mm longer than the
    source driver's, which the receiver's arm then drives into the slot's bottom (its grip slips, the
    blade walks out of the slot: seed 8). Seated, the blade ends at the source's tip along the axis
    (within 0.05 mm); a contact area that is no tip (pushing and knocking with the side, the cut's
    edge) is left where Star 2 put it."""
    from tooluse.plugins.tasks.handover.run import tool_alignment
    from tooluse.plugins.tasks.handover.source import source_skill

    src, tool = source_skill("screw"), tl.load_tool("screwdriver")
    ali = tool_alignment(src, tool)
    A = ali.T_srctool_subtool
    end = lambda T: float(((np.asarray(tool.mesh.vertices) @ T[:3, :3].T + T[:3, 3]) @ [0.0, 0.0, 1.0]).max())  # noqa: E731
    src_end = float(np.asarray(src.tool_mesh.vertices)[:, 2].max())
    assert end(A) == pytest.approx(src_end, abs=5e-5) and "tip seated" in ali.method, (end(A), src_end, ali.method)
    raw = al.lay_flat(al.refine_roll(al.star2_alignment(src.skill, src.tool_mesh, src.man_mesh, tool.mesh), src.tool_mesh,
                                     src.contact_points, tool.mesh), src.tool_mesh, src.contact_points, tool.mesh)
    assert end(raw.T_srctool_subtool) - src_end > 5e-4   # Star 2's own: the blade 0.83 mm too long
    for task, name in (("push", "screwdriver"), ("knock", "screwdriver"), ("cut", "spoon")):
        assert "tip seated" not in tool_alignment(source_skill(task), tl.load_tool(name)).method, task


def test_a_contact_area_over_the_whole_handle_moves_the_hand_to_the_shaft() -> None:
    """Pushing with the screwdriver's handle side, Star 2's contact area spans the handle (box frame
    s = 0.029-0.102 m of a 0.105 m handle): no point of the handle keeps the fist off it, and a fist
    there pushed the block itself (the hand, not the tool, touched it in physics; the block ended
    rotated 32 degrees, 0/10). The hand then holds the shaft, clear of the contact area."""
    mesh = tl.load_tool("screwdriver").mesh
    h = hu.find_handle(mesh)
    T_tool_box, _ = cf.primary_axis(mesh)
    box = np.c_[np.linspace(0.029, 0.102, 8), np.full(8, 0.012), np.zeros(8)]
    contact = (T_tool_box @ np.c_[box, np.ones(8)].T).T[:, :3]
    s = nt.use_position(h, T_tool_box, contact)
    assert s + hu.FIST_BREADTH_M / 2 <= 0.029 + 1e-9, s          # the fist clears the contact area
    seg = next(g for g in h.segments if g[0] - 1e-9 <= s <= g[1] + 1e-9)
    assert hu.HANDLE_WIDTH_M[0] <= seg[2] <= hu.HANDLE_WIDTH_M[1], seg   # on a part a hand closes around
    assert s < h.s_lo   # off the handle (the shaft side)


def test_a_tilted_side_is_laid_flat_on_a_flat_face() -> None:
    """Knocking, Star 2 leaves the screwdriver's axis 8.8 degrees off the hammer face's plane, so the
    butt's edge meets the bell first; laid flat, the axis lies in the face's plane (within 1 degree)
    and the contact area's outermost point on the face's level. A source area that is no flat face
    (the screwdriver's blade for the screw) is left alone."""
    from tooluse.plugins.tasks.handover import alignment as al
    from tooluse.plugins.tasks.handover.source import source_skill

    src, tool = source_skill("knock"), tl.load_tool("screwdriver")
    raw = al.refine_roll(al.star2_alignment(src.skill, src.tool_mesh, src.man_mesh, tool.mesh), src.tool_mesh,
                         src.contact_points, tool.mesh)
    flat = al.lay_flat(raw, src.tool_mesh, src.contact_points, tool.mesh)
    n, level = al._face_normal(src.tool_mesh, src.contact_points)
    axis = lambda a: a.T_srctool_subtool[:3, :3] @ cf.primary_axis(tool.mesh)[0][:3, 0]  # noqa: E731
    tilt = lambda a: np.degrees(np.arcsin(abs(axis(a) @ n)))  # noqa: E731
    assert tilt(raw) > 5.0 and tilt(flat) < 1.0, (tilt(raw), tilt(flat))
    c = flat.contact_points @ flat.T_srctool_subtool[:3, :3].T + flat.T_srctool_subtool[:3, 3]
    assert float((c @ n).max()) == pytest.approx(level, abs=1e-4)
    screw = source_skill("screw")
    assert al._face_normal(screw.tool_mesh, screw.contact_points) is None


def _aligned_parts(task: str, tool: str) -> tuple:
    """The source skill of ``task``, ``tool``'s convex parts and its contact area (K, 3), both in the
    source tool's frame under the handover's alignment (as the receiver's trial has them)."""
    from tooluse.plugins.tasks.handover.run import tool_alignment
    from tooluse.plugins.tasks.handover.source import source_skill

    src, t = source_skill(task), tl.load_tool(tool)
    ali = tool_alignment(src, t)
    A = ali.T_srctool_subtool
    parts = [m.apply_transform(A) for m in t.convex_parts()]
    return src, parts, ali.contact_points @ A[:3, :3].T + A[:3, 3]


def test_the_receivers_knock_is_judged_by_the_screwdrivers_own_face() -> None:
    """As ``tooluse eval --tool`` does, the knock evaluator measures the substitute's own striking face
    (the screwdriver's side across the contact area, about its length) and its mass, not the hammer's
    2.5 cm face; the task's thresholds are the plugin's."""
    from tooluse.plugins.tasks.handover.source import source_skill

    src, parts, c = _aligned_parts("knock", "screwdriver")
    t = nt.measured_as_substitute(src.task, parts, c, 0.2)
    assert t is not src.task and src.task.strike_mass_kg is None   # a copy; the plugin object untouched
    assert t.strike_mass_kg == 0.2 and t.face_half_m[0] > 0.02 > src.task.face_half_m[0], (t.face_half_m, src.task.face_half_m)
    assert nt.measured_as_substitute(source_skill("stir").task, parts, c, 0.2) is source_skill("stir").task


def test_the_receivers_hand_holds_like_a_person_not_a_robot_gripper() -> None:
    """The receiver's hold in physics is a person's power grip (150 N working grip, 2.5 N m), stronger
    in torsion than the Robotiq 2F-85's (0.94 N m) that let the screwdriver turn 12 degrees in the hand."""
    from tooluse.core.sim import ROBOTIQ_2F85

    g = hu.POWER_GRIP
    assert g.force_limit_n == pytest.approx(150.0) and g.torque_limit_nm == pytest.approx(2.5)
    assert g.torque_limit_nm > 2 * ROBOTIQ_2F85.torque_limit_nm
    import inspect
    assert "gripper=POWER_GRIP" in inspect.getsource(nt.receive)


def test_the_receivers_cut_is_judged_by_the_spoons_edge_where_it_meets_the_putty() -> None:
    """The cut's edge for the spoon is its lowest points along the contact area (as the knock's face is
    taken there): over the whole spoon they were 10 cm from where it meets the putty, so no contact was
    ever the edge's (edge force 0 N, measured; along the contact area: 14 cells separated, 32 N)."""
    src, parts, c = _aligned_parts("cut", "spoon")
    t = nt.measured_as_substitute(src.task, parts, c, 0.2)
    d = np.asarray(src.task.edge[1], float) - np.asarray(src.task.edge[0], float)
    d /= np.linalg.norm(d)
    lo, hi = (c @ d).min() - 0.005, (c @ d).max() + 0.005
    assert all(lo - 1e-9 <= float(np.asarray(e) @ d) <= hi + 1e-9 for e in t.edge), (t.edge, lo, hi)
    assert t.edge_thickness_m > 0


def test_the_receiver_keeps_the_tool_out_of_the_table(knock_upright) -> None:
    """Knocking the upright xylophone's bar, some of the skill's candidates strike with the
    screwdriver hanging down through the table (the typical handover's grip chose one 11-15 cm deep,
    and the tool jammed in the table, never touching the bell); the receiver is offered only those
    that keep the tool out of the table's box, and all of them when none does."""
    from tooluse.core.tristar import apply_skill

    plan = knock_upright
    cands = apply_skill(plan.source.skill, plan.config).candidates
    A = plan.alignment.T_srctool_subtool
    pts = np.asarray(plan.tool.mesh.vertices) @ A[:3, :3].T + A[:3, 3]
    box = nt.table_box(plan.source.task, plan.config)
    assert box is not None and box[1][2] == pytest.approx(0.0, abs=1e-6)

    def deepest(c) -> float:   # how far (m) the tool comes below the table's top over its footprint
        T = np.asarray(c.poses)
        w = (np.einsum("nij,pj->npi", T[:, :3, :3], pts) + T[:, None, :3, 3]).reshape(-1, 3)
        over = np.all((w[:, :2] >= box[0][:2]) & (w[:, :2] <= box[1][:2]), axis=1)
        return float(box[1][2] - w[over, 2].min()) if over.any() else -np.inf

    dips = np.array([deepest(c) for c in cands])
    keep = nt.out_of_table(cands, pts, box)
    assert (dips > 0.05).any() and 0 < len(keep) < len(cands), (dips.round(3), keep)
    assert np.all(dips[keep] <= nt.TABLE_DIP_M) and np.all(np.delete(dips, keep) > nt.TABLE_DIP_M)
    through = [c for c, d in zip(cands, dips) if d > nt.TABLE_DIP_M]
    assert nt.out_of_table(through, pts, box) == list(range(len(through)))   # none keeps out: all offered
    assert nt.out_of_table(cands, pts, None) == list(range(len(cands)))


def test_the_xylophones_trials_differ_by_their_seed() -> None:
    """Each trial's seed moves the xylophone (within 2 cm, turned within 15 degrees about the vertical)
    as it moves the other tasks' manipulanda: before, the three trials of a level-III case were one
    configuration run three times. The bar still faces the receiver (+x) standing, and up lying flat."""
    from tooluse.plugins.tasks.handover import cases as cs
    from tooluse.plugins.tasks.handover.source import source_skill

    src, xy = source_skill("knock"), cs.receiver_task_xy(cs.SETUPS["ur5e"])
    for orientation, face in (("upright", [1.0, 0.0, 0.0]), ("flat", [0.0, 0.0, 1.0])):
        T0 = cs.xylophone_config(src, orientation, xy)[1]
        Ts = [cs.xylophone_config(src, orientation, xy, seed)[1] for seed in (7, 8, 9)]
        for T in Ts:
            assert np.all(np.abs(T[:2, 3] - T0[:2, 3]) <= cs.XYLO_SHIFT_M + 1e-9) and T[2, 3] == pytest.approx(T0[2, 3])
            assert np.degrees(np.arccos(np.clip(T[:3, 2] @ face, -1, 1))) <= np.degrees(cs.XYLO_YAW_RAD) + 1e-6
        assert min(np.linalg.norm(a[:3, 3] - b[:3, 3]) for i, a in enumerate(Ts) for b in Ts[i + 1:]) > 1e-3
        assert np.array_equal(cs.xylophone_config(src, orientation, xy, 8)[1], Ts[1])   # seeded: the same again


def test_the_receivers_tool_is_raised_onto_the_table_not_into_it() -> None:
    """Pushing, the skill keeps the source's rake 3.7 mm over the table, but Star 2's alignment leaves
    the screwdriver's handle 6.4 mm below the table's top (the hand slipped 6.3 mm and the tool dragged
    on the table, measured); raised by :func:`table_lift`, its lowest point over the table is the
    rake's. The screw's driver, well above the table, is not moved."""
    from tooluse.core.tristar import apply_skill
    from tooluse.plugins.tasks.handover.cases import SETUPS, receiver_config
    from tooluse.plugins.tasks.handover.run import tool_alignment
    from tooluse.plugins.tasks.handover.source import source_skill

    for task, expect_lift in (("push", True), ("screw", False)):
        src, tool = source_skill(task), tl.load_tool("screwdriver")
        A = tool_alignment(src, tool).T_srctool_subtool
        pts = np.asarray(tool.mesh.vertices) @ A[:3, :3].T + A[:3, 3]
        cfg = receiver_config(src, SETUPS["ur5e"], 9)
        box = nt.table_box(src.task, cfg)
        P = np.asarray(apply_skill(src.skill, cfg).candidates[0].poses)
        low = lambda Q, v: float(min((v @ T[:3, :3].T + T[:3, 3])[:, 2].min() for T in Q))  # noqa: E731
        dz = nt.table_lift(P, pts, np.asarray(src.tool_mesh.vertices), box)
        if not expect_lift:
            assert dz == 0.0 and low(P, pts) > 0.02
            continue
        assert low(P, pts) < -0.004 and dz > 0.008, (low(P, pts), dz)
        P2 = P.copy()
        P2[:, 2, 3] += dz
        assert low(P2, pts) == pytest.approx(low(P, np.asarray(src.tool_mesh.vertices)), abs=2e-4) and low(P2, pts) > 0.003

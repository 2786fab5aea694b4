"""The evaluation package's parts: the retargeted baseline, the gripper's friction hold, the 95 %
interval over seeds, the realism profiles' teaching noise, the trial strips, the package layout."""

import ast
from pathlib import Path

import numpy as np
import pybullet as p
import pytest
from scipy.stats import t as student_t

from tooluse.core import se3
from tooluse.core.documents import Pose
from tooluse.core.evaluation import RunResult, Trial, baseline_tool_path, retarget_keys, strip_moments
from tooluse.core.evaluation import media
from tooluse.core.evaluation.realism import IDEAL, PAPER, realism_profile, teach
from tooluse.core.evaluation.spread import aggregate, mean_ci95
from tooluse.core.errors import DocumentError
from tooluse.core.interfaces import TrialResult
from tooluse.core.sim import ROBOTIQ_2F85, World
from tooluse.plugins.robots import ur5e
from tooluse.plugins.tasks.push import TASK as PUSH

from _benchmarks import load_benchmark


# ----------------------------------------------------------------------------- baselines


def test_the_retargeted_path_is_where_the_trial_object_is():
    demo = PUSH.demonstrate(1, seed=3).demonstrations[0]
    keys = [k.matrix() for k in demo.tool_keyframes]
    T_demo = demo.manipulandum_start.matrix()
    T_trial = se3.transform_from(se3.so3_exp([0, 0, 0.7]), T_demo[:3, 3] + [0.12, -0.2, 0.0])
    moved = retarget_keys(keys, T_demo, T_trial)
    # every keyframe keeps its pose relative to the object, so the path is at the trial's object
    for K, M in zip(keys, moved):
        assert np.allclose(se3.inv(T_demo) @ K, se3.inv(T_trial) @ M, atol=1e-9)
    near = lambda path, T: min(np.linalg.norm(P[:3, 3] - T[:3, 3]) for P in path)
    assert near(moved, T_trial) == pytest.approx(near(keys, T_demo), abs=1e-9)
    assert near(keys, T_trial) > 0.1  # the paper's baseline path is nowhere near it
    # with the training grasp, the baseline's tool path runs through the moved keyframes
    path, _ = baseline_tool_path(PUSH, moved, PUSH.training_grasp())
    assert min(se3.pose_distance(path[-1], moved[-1])) < 1e-9


# ----------------------------------------------------------------------------- gripper


def _pull(force=None, torque=None, steps=240):
    w = World(kinematic=False)
    try:
        arm = w.add_robot(ur5e.create())
        w.client.setJointMotorControlArray(arm.body, arm.joint_indices, p.POSITION_CONTROL,
                                           targetPositions=arm.joints().tolist(), forces=[1e6] * 6)
        G = se3.transform_from(p=[0.0, 0.0, 0.05])
        w.add_box("tool", (0.1, 0.01, 0.01), arm.flange_pose() @ G, mass=0.2)
        arm.attach_tool("tool", G, ROBOTIQ_2F85)
        for _ in range(steps):
            at = w.pose("tool")[:3, 3].tolist()
            if force is not None:
                w.client.applyExternalForce(w.body("tool"), -1, list(force), at, p.WORLD_FRAME)
            if torque is not None:
                w.client.applyExternalTorque(w.body("tool"), -1, list(torque), p.WORLD_FRAME)
            w.client.stepSimulation()
            arm.update_grip()
        return arm.grip_slip()
    finally:
        w.close()


def test_the_gripper_holds_below_its_limits_and_slips_above_them():
    F, T = ROBOTIQ_2F85.force_limit_n, ROBOTIQ_2F85.torque_limit_nm
    assert F == pytest.approx(2 * 0.3 * 235.0) and 0.5 < T < 2.0
    for frac in (0.5, 0.9):
        held = _pull(force=(frac * F, 0, 0))
        assert held["slip_mm"] < 0.5 and held["slip_deg"] < 0.5, (frac, held)
        held = _pull(torque=(0, 0, frac * T))
        assert held["slip_deg"] < 0.5, (frac, held)
    assert _pull(force=(1.3 * F, 0, 0))["slip_mm"] > 20.0
    assert _pull(torque=(0, 0, 1.3 * T))["slip_deg"] > 20.0


def test_a_grip_turned_past_its_torque_limit_does_not_also_let_the_tool_ride_along_it():
    """At the torque limit only the turn is slip: the solver's lag of the centre of mass under a press
    well inside the force limit is taken back by the hold, not kept (before: kept at every re-anchoring,
    which let the knife ride 8 mm up the hand over a cut)."""
    F, T = ROBOTIQ_2F85.force_limit_n, ROBOTIQ_2F85.torque_limit_nm
    turned = _pull(force=(0, -0.9 * F, -0.27 * F), torque=(0, 0, 1.3 * T))
    assert turned["slip_deg"] > 20.0, turned
    assert turned["slip_path_mm"] < 1e-3, turned  # the box's frame is its centre of mass: no shift kept


# ----------------------------------------------------------------------------- spread


def test_the_95_percent_interval_is_students_t_over_the_values():
    m, lo, hi = mean_ci95([1.0, 2.0, 3.0])
    h = student_t.ppf(0.975, 2) * 1.0 / np.sqrt(3)
    assert m == pytest.approx(2.0) and lo == pytest.approx(2.0 - h) and hi == pytest.approx(2.0 + h)
    assert mean_ci95([4.0]) == (4.0, None, None) and mean_ci95([]) == (None, None, None)
    assert mean_ci95([1.0, float("nan"), 3.0])[0] == pytest.approx(2.0)


def _run(seed, values, ok):
    trials = [Trial(i, 0, TrialResult(v, s), 0.1) for i, (v, s) in enumerate(zip(values, ok))]
    return RunResult("push", "ur5e", "method", "error", "cm", False, seed, trials)


def test_seeds_are_the_repeats_of_the_interval():
    runs = [_run(0, [1.0, 1.0], [True, True]), _run(1, [2.0, 2.0], [True, False]), _run(2, [3.0, 3.0], [False, False])]
    a = aggregate(runs)
    assert a["over"] == "seeds" and a["per_seed_mean"] == [1.0, 2.0, 3.0]
    assert a["mean"] == pytest.approx(2.0) and a["ci95"][0] == pytest.approx(mean_ci95([1, 2, 3])[1])
    assert a["success_rate"] == pytest.approx(0.5) and (a["successes"], a["trials"]) == (3, 6)
    one = aggregate(runs[:1])
    assert one["over"] == "trials" and one["ci95"] == [1.0, 1.0]  # one seed: over its trials (equal: no spread)


# ----------------------------------------------------------------------------- realism


def test_paper_realism_teaches_with_the_cameras_noise_and_ideal_does_not():
    demos = PUSH.demonstrate(40, seed=2)
    assert teach(demos, IDEAL, 0) is demos
    noisy = teach(demos, PAPER, 0)
    assert teach(demos, PAPER, 0) == noisy and teach(demos, PAPER, 1) != noisy
    dp, dr, shifts = [], [], []
    for d, n in zip(demos.demonstrations, noisy.demonstrations):
        a, b = d.manipulandum_start.matrix(), n.manipulandum_start.matrix()
        x, r = se3.pose_distance(a, b)
        dp.append(x)
        dr.append(np.degrees(r))
        # one grasp error per demonstration: the same tool-frame offset on every keyframe
        E = [se3.inv(k.matrix()) @ m.matrix() for k, m in zip(d.tool_keyframes, n.tool_keyframes)]
        assert all(np.allclose(E[0], e, atol=1e-6) for e in E)
        shifts.append(np.linalg.norm(E[0][:3, 3]))
    # median norm of a 3-D Gaussian error is about 1.54 SD per axis
    assert np.median(dp) == pytest.approx(1.54 * PAPER.object_sd_m, rel=0.35)
    assert np.median(dr) == pytest.approx(1.54 * PAPER.object_sd_deg, rel=0.35)
    assert np.median(shifts) == pytest.approx(1.54 * PAPER.grasp_sd_m, rel=0.35)
    assert PAPER.perception == "rgbd" and IDEAL.perception is None
    with pytest.raises(DocumentError, match="--realism: expected one of ideal, paper"):
        realism_profile("perfect")


# ----------------------------------------------------------------------------- media


def test_strips_take_approach_contact_middle_and_end():
    labels = ["preparation"] * 4 + ["contact"] * 2 + ["functional"] * 6 + ["finishing"] * 2
    m = strip_moments(labels)
    assert m == {2: "approach", 4: "contact", 9: "middle"}
    assert strip_moments(["functional"] * 3) == {0: "approach", 1: "middle"}  # no contact label: the first functional one is the contact, taken by approach at 0


def test_the_goal_is_projected_where_the_camera_looks():
    w = World(kinematic=True)
    try:
        cam = {"eye": (1.0, -0.5, 0.6), "target": (0.5, 0.1, 0.0), "width": 320, "height": 240}
        view, proj, wd, ht = media.camera_matrices(w.client, cam)
        px = media.project(np.array([[0.5, 0.1, 0.0], [0.5, 0.1, 0.3]]), view, proj, wd, ht)
        assert np.allclose(px[0], [160, 120], atol=1.0)
        assert px[1, 1] < px[0, 1] - 5  # a point above the target is drawn higher up
        cfg = PUSH.sample_config(np.random.default_rng(0))
        lines = media.goal_polylines(PUSH, cfg)
        assert lines and np.allclose(lines[0][0].mean(axis=0)[:2], cfg.manipulandum_goal.matrix()[:2, 3], atol=0.02)
        still = cfg.model_copy(update={"manipulandum_goal": Pose.from_matrix(cfg.manipulandum_start.matrix())})
        assert media.goal_polylines(PUSH, still) == []
    finally:
        w.close()


# ----------------------------------------------------------------------------- layout


def test_no_file_of_the_evaluation_package_imports_its_caller():
    pkg = Path(__import__("tooluse.core.evaluation", fromlist=["x"]).__file__).parent
    graph = {}
    for f in pkg.glob("*.py"):
        deps = set()
        for node in ast.walk(ast.parse(f.read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                deps |= {node.module} if node.module else {a.name for a in node.names}
        graph[f.stem] = deps
    assert all("__init__" not in d for d in graph.values())
    seen, done = set(), set()

    def visit(n, path):
        assert n not in path, f"import cycle: {' -> '.join(path + [n])}"
        if n in done:
            return
        for d in graph.get(n, ()):
            visit(d, path + [n])
        done.add(n)

    for n in graph:
        visit(n, [])
    assert {"trials", "baselines", "realism", "media", "physics", "records", "perception", "spread"} <= set(graph)


# ----------------------------------------------------------------------------- mutation check


def _bench():
    return load_benchmark("bench_mutations")


def test_mutations_move_and_turn_every_pose_and_skip_a_symmetric_turn():
    import trimesh

    B = _bench()
    poses = np.array([se3.transform_from(se3.so3_exp([0, 0, 0.1 * k]), [0.5, 0.01 * k, 0.1]) for k in range(5)])
    rng = np.random.default_rng(0)
    moved = B.broken_poses("+5 cm", poses, rng, None)
    d = moved[:, :3, 3] - poses[:, :3, 3]
    assert np.allclose(np.linalg.norm(d, axis=1), 0.05) and np.allclose(d, d[0]) and np.allclose(d[:, 2], 0)
    stick = trimesh.creation.box((0.2, 0.02, 0.01))  # long axis x, not square across: 90 changes it, 180 does not
    assert B.long_axis_turn(stick, 180.0) is None
    T90 = B.long_axis_turn(stick, 90.0)
    assert T90 is not None and np.allclose(T90[:3, :3] @ [1, 0, 0], [1, 0, 0])
    turned = B.broken_poses("turned 90", poses, rng, stick)
    assert np.allclose(turned[:, :3, 3], poses[:, :3, 3]) and not np.allclose(turned, poses)
    intact = {"rate": 1.0, "mean": 0.1}
    assert B.clearly_worse(intact, {"rate": 0.0, "mean": 0.1}, False)
    assert B.clearly_worse(intact, {"rate": 1.0, "mean": 0.4}, False)
    assert not B.clearly_worse(intact, {"rate": 1.0, "mean": 0.12}, False)


def test_a_shift_past_a_tasks_tolerance_is_its_tolerance_plus_1_cm():
    B = _bench()
    assert B.shift_m("+5 mm") == pytest.approx(0.005) and B.shift_m("+5 cm") == pytest.approx(0.05)
    assert all(t > 0.005 for t in B.TOLERANCE_M.values())  # only tasks that tolerate more than +5 mm are listed
    # a task without a stated tolerance gets no 'past tolerance' trial (the cell reads '-')
    assert B.run_trial(PUSH, None, None, 0, 0, "past tolerance", None) is None
    assert ("stir", "turned 90") in B.INDIFFERENT and "mixing index" in B.INDIFFERENT[("stir", "turned 90")]


@pytest.mark.slow
def test_a_frozen_arm_and_a_5_cm_shift_fail_push():  # covered by benchmarks/bench_mutations.py
    from tooluse.core.tristar import learn_skill

    B = _bench()
    robot, skill = ur5e.create(), learn_skill(PUSH.demonstrate(20, 0))
    for m in ("intact", "+5 cm", "frozen"):
        res = [B.run_trial(PUSH, robot, skill, i, 0, m, PUSH.tool_mesh()) for i in range(2)]
        assert all(r.success for r in res) == (m == "intact"), (m, res)

"""Generated manipulanda in a random frame (issue 14): the method estimates their convention frame from
the mesh and the way they rest; physics places and judges them through the true frame."""

from __future__ import annotations

import numpy as np
import pytest

from tooluse.core import se3
from tooluse.core.documents import Pose, TaskConfig
from tooluse.core.substitution.evaluate import evaluate_substitute, plan_config
from tooluse.core.substitution.frame import estimate_frame, rotation_to_up, up_as_seen
from tooluse.core.substitution.skill import substitute_skill
from tooluse.core.tristar import learn_skill
from tooluse.plugins.tasks.substitutes import held_points, make_task, source_meshes
from tooluse.plugins.tasks.substitutes.generate import FAMILIES, build, generate, make

Z = np.array([0.0, 0.0, 1.0])
MANIPULANDA = [(t, f) for t in FAMILIES for f in FAMILIES[t]["manipulandum"]]


def _true_up(man) -> np.ndarray:
    return man.T_conv_obj[:3, :3].T @ Z  # a perfect look at it resting upright


def test_rotation_to_up_takes_up_to_z():
    rng = np.random.default_rng(3)
    for up in list(rng.normal(size=(5, 3))) + [Z, -Z]:
        R = rotation_to_up(up)
        assert np.allclose(R @ (up / np.linalg.norm(up)), Z, atol=1e-9) and np.isclose(np.linalg.det(R), 1.0)
    with pytest.raises(ValueError, match="nonzero finite"):
        rotation_to_up([0.0, 0.0, 0.0])


@pytest.mark.parametrize("task,family", MANIPULANDA)
def test_the_estimated_frame_is_the_convention_frame_up_to_what_the_shape_cannot_tell(task, family):
    """In two random frames each: up exact, the bottom on the convention's, the footprint's centre on the
    convention origin (the mug's handle pulls its footprint's centre 9-11 mm off its cup's axis); the yaw
    is free where the source's footprint cannot tell it (a round bell, a cube)."""
    _, src = source_meshes(task)
    for seed in (0, 1):
        man = make(task, "manipulandum", family, seed, random_frame=True)
        T_est, rec = estimate_frame(src, man.mesh(), _true_up(man))
        D = T_est @ se3.inv(man.T_conv_obj)  # the estimate's error (identity when exact)
        assert np.degrees(np.arccos(np.clip(D[2, 2], -1, 1))) < 0.1, (family, seed)
        assert abs(D[2, 3]) < 1e-3, (family, seed, rec)
        assert np.linalg.norm(D[:2, 3]) < (0.015 if family == "mug" else 1e-3), (family, seed, rec)
        if rec["elongation_src"] > 1.3 and rec["elongation_sub"] > 1.3:  # both footprints elongated: the yaw too
            yaw = np.degrees(np.arctan2(D[1, 0], D[0, 0]))
            assert min(abs(yaw), 180 - abs(yaw)) < 2.0, (family, seed, rec)


def test_generated_manipulanda_are_written_in_random_frames_and_rebuilt_in_them(tmp_path):
    from tooluse.plugins.tasks.substitutes.generate import load_set, write_set

    pairs = generate("push", 4, 5)
    frames = [m.T_conv_obj for _, m in pairs]
    assert not any(np.allclose(T, np.eye(4)) for T in frames)
    assert all(np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-9) for T in frames)
    assert all(np.allclose(m.T_conv_obj, np.eye(4)) for _, m in generate("push", 4, 5, random_manipulanda=False))
    write_set("push", 4, 5, tmp_path)
    again = load_set(tmp_path / "manifest.json")
    for (_, a), (_, b) in zip(pairs, again):
        assert np.allclose(a.T_conv_obj, b.T_conv_obj) and np.allclose(a.mesh().vertices, b.mesh().vertices)


def test_the_plan_is_the_configuration_when_the_frame_is_estimated_right_and_off_when_taken_raw():
    man = generate("push", 1, 5)[0][1]
    T = man.T_conv_obj
    S = se3.transform_from(se3.so3_exp([0, 0, 0.7]), [0.5, 0.1, 0.02])
    G = se3.transform_from(S[:3, :3], [0.6, 0.2, 0.02])
    cfg = TaskConfig(manipulandum_start=Pose.from_matrix(S), manipulandum_goal=Pose.from_matrix(G))
    right = plan_config(cfg, S @ T, T)
    assert np.allclose(right.manipulandum_start.matrix(), S, atol=1e-9) and np.allclose(right.manipulandum_goal.matrix(), G, atol=1e-9)
    # a turn about the vertical the shape cannot tell: the goal keeps the start's turn, its position is the task's
    Y = se3.transform_from(se3.so3_exp([0, 0, 0.4]))
    turned = plan_config(cfg, S @ T, Y @ T)
    Ps, Pg = turned.manipulandum_start.matrix(), turned.manipulandum_goal.matrix()
    assert np.allclose(Ps[:3, :3], Pg[:3, :3], atol=1e-9) and np.allclose(Pg[:3, 3], G[:3, 3])
    raw = plan_config(cfg, S @ T, np.eye(4))  # the mesh's frame taken for the convention's
    assert np.linalg.norm(raw.manipulandum_start.matrix()[:3, 3] - S[:3, 3]) > 0.005
    still = TaskConfig(manipulandum_start=Pose.from_matrix(S), manipulandum_goal=Pose.from_matrix(S))
    assert np.allclose(plan_config(still, S @ T, T).manipulandum_goal.matrix(), S, atol=1e-9)


def test_the_scene_places_the_body_through_its_frame_and_up_is_seen_in_its_frame():
    tool, man = generate("knock", 1, 5)[0]
    st = make_task("knock", tool, man)
    S = se3.transform_from(se3.so3_exp([0, 0, 1.1]), [0.5, 0.0, 0.0])
    cfg = TaskConfig(manipulandum_start=Pose.from_matrix(S))
    assert np.allclose(st.body_pose(cfg), S @ man.T_conv_obj)
    up = up_as_seen(st, cfg)
    assert np.allclose(up, _true_up(man), atol=1e-6)
    assert np.degrees(np.arccos(np.clip(up @ Z, -1, 1))) > 5  # the random frame's z is not up


@pytest.fixture(scope="module")
def push_case():
    from tooluse.plugins.robots import ur5e

    tool, man = generate("push", 1, 10_000)[0]  # the rake and the block of bench_star2 --generated
    skill = learn_skill(make_task("push", tool, man).task.demonstrate(20, 0))
    return tool, man, skill, ur5e.create()


def _push_trial(case, man, frame: str):
    tool, _, skill, robot = case
    st_mesh, sm_mesh = source_meshes("push")
    st = make_task("push", tool, man)
    cfg0 = st.sample_config(np.random.default_rng(0), robot.workspace)
    T_est = estimate_frame(sm_mesh, man.mesh(), up_as_seen(st, cfg0))[0] if frame == "estimated" else np.eye(4)
    sub = man.mesh().copy().apply_transform(T_est)
    res = substitute_skill(skill, st_mesh, tool.mesh(), sm_mesh, sub, tool.name, man.name, held=held_points("push", tool))
    return evaluate_substitute(st, robot, res.skill, 1, 0, "method", T_conv_man_est=T_est).trials[0].result


def test_the_same_block_in_two_random_frames_is_pushed_alike_and_its_raw_frame_misses(push_case):
    """The block in two random frames (the tool's fixed): the same outcome within 3 mm, both within the
    task's 1 cm; its mesh's own frame taken for the convention's (the bug) misses the goal."""
    _, man, _, _ = push_case
    other = build("push", "manipulandum", man.family, man.params, man.name, 12345, True)
    assert np.linalg.norm(other.T_conv_obj[:3, 3] - man.T_conv_obj[:3, 3]) > 0.01
    a, b = _push_trial(push_case, man, "estimated"), _push_trial(push_case, other, "estimated")
    assert a.success and b.success, (a, b)
    assert abs(a.value - b.value) < 0.3, (a.value, b.value)
    raw = _push_trial(push_case, man, "raw")
    assert not raw.success and raw.value > 1.0, raw


def test_the_cut_material_and_line_are_the_same_whatever_frame_the_putty_is_stored_in():
    from tooluse.plugins.tasks.substitutes import adapters

    for family in ("putty block", "putty roll", "putty hex"):
        conv = make("cut", "manipulandum", family, 3)
        rand = make("cut", "manipulandum", family, 3, random_frame=True)
        assert not np.allclose(rand.T_conv_obj, np.eye(4))
        (la, _, cba, sa), (lb, _, cbb, sb) = adapters._putty_of(conv), adapters._putty_of(rand)
        assert np.allclose(cba, cbb, atol=1e-6) and np.allclose(sa, sb, atol=1e-6)
        assert np.allclose(la.centres, lb.centres, atol=1e-6)
        adapters._LINES.clear()
        ua, ta = adapters.cut_line(conv)
        adapters._LINES.clear()
        ub, tb = adapters.cut_line(rand)
        assert len(ua) == len(ub) and np.allclose(ta, tb, atol=2e-4), family

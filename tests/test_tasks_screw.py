"""The screw task plugin: demonstrations, what TRI-STAR learns from them, the evaluator, one run."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tooluse.core import evaluation as ev
from tooluse.core import se3
from tooluse.core.documents import Demonstrations, loads_document
from tooluse.core.interfaces import Task
from tooluse.core.plugins import get_plugin_manager
from tooluse.core.evaluation.guarded import seat_offsets
from tooluse.core.robot import execute_trajectory
from tooluse.core.tristar import apply_skill, learn_skill
from tooluse.plugins.tasks import screw as S


@pytest.fixture(scope="module")
def demos() -> Demonstrations:
    return S.TASK.demonstrate(20, seed=0)


@pytest.fixture(scope="module")
def skill(demos):
    return learn_skill(demos)


@pytest.fixture(scope="module")
def ur5e():
    return get_plugin_manager().get("robots", "ur5e").create()


def test_plugin_found_and_satisfies_protocol():
    task = get_plugin_manager().get("tasks", "screw")
    assert isinstance(task, Task)
    assert len(task.grasps()) >= 3
    assert np.allclose(task.training_grasp(), task.grasps()[0])


def test_demonstrations_validate_against_the_schema(demos):
    doc = loads_document(json.dumps(demos.model_dump(mode="json")), Demonstrations)
    assert doc.format == "tooluse.demonstrations/1" and doc.task == "screw"
    assert len(doc.demonstrations) == 20
    assert S.TASK.demonstrate(20, seed=0) == demos  # seeded


def test_learned_as_finite_effects_with_two_contact_poses(skill):
    assert skill.task_type == "finite_effects"
    assert skill.contact.kind == "discrete" and len(skill.contact.angles) == 2
    gap = abs(skill.contact.angles[1] - skill.contact.angles[0])
    assert abs(gap - np.pi) < np.deg2rad(2.0)
    # the learned effect is the thread: about the screw axis with the screw's pitch
    Seff = np.array(skill.effect.screw)
    assert abs(abs(Seff[2]) - 1.0) < 0.01 and abs(abs(Seff[5]) - S.PITCH_M / (2 * np.pi)) < 1e-4


def test_sampled_configs_lie_in_the_workspace(ur5e):
    rng = np.random.default_rng(3)
    for _ in range(20):
        cfg = S.TASK.sample_config(rng, ur5e.workspace)
        p = np.array(cfg.manipulandum_start.position)
        assert ur5e.workspace.contains(p)
        assert S.TRIAL_TURNS[0] <= cfg.params.turns <= S.TRIAL_TURNS[1]


def _run(task, robot, cfg, poses, comps, grasp):
    rep = execute_trajectory(robot, list(poses), comps, grasp)
    assert not rep.aborted, rep.reason
    mask = rep.executed
    labels = [c for c, e in zip(comps, mask) if e]
    return ev.run_trajectory(task, robot, cfg, grasp, rep.joints, labels, np.asarray(poses)[mask], rep)


class _Unsearched(type(S.TASK)):
    """The screw task without the seating search: the driver goes exactly where it is planned."""

    sim_params = {**S.TASK.sim_params, "seat_search": None}


def _misaligned(skill, ur5e, moved, task=S.TASK):
    """The method's plan for configuration 1, and that plan moved by ``moved`` (4, 4, screw frame) run by ``task``."""
    cfg = S.TASK.sample_config(np.random.default_rng(1), ur5e.workspace)
    T0 = cfg.manipulandum_start.matrix()
    cand = apply_skill(skill, cfg).candidates[0]
    grasp = S.TASK.training_grasp()
    bad = _run(task, ur5e, cfg, T0 @ moved @ se3.inv(T0) @ cand.poses, cand.components, grasp)
    return cfg, cand, grasp, bad


def test_evaluator_fails_a_misaligned_tip(skill, ur5e):
    """The right trajectory drives the screw within 10 %; turned 90 degrees about the screw axis (the
    blade across the slot rests on the head) it does not turn it at all (under 5 % of the asked turn),
    and the seating search, which probes across the blade, finds no seat for it."""
    cfg, cand, grasp, bad = _misaligned(skill, ur5e, S.Rz(np.pi / 2))
    good = _run(S.TASK, ur5e, cfg, cand.poses, cand.components, grasp)
    assert good.success and good.value < S.SUCCESS_MM and good.details["in_slot_share"] > 0.9, good
    assert good.details["seated"] and good.details["seat_probes"] <= 3, good
    assert not bad.success and bad.details["angle_error_deg"] > 80 and abs(bad.details["advance_ratio"]) < 0.05, bad
    assert not bad.details["seated"] and bad.details["seat_probes"] == len(
        seat_offsets(S.SEAT_SEARCH["step_m"], S.SEAT_SEARCH["reach_m"])), bad


def test_the_seating_search_finds_the_slot_under_a_plan_0_45_mm_across(skill, ur5e):
    """The plan 0.45 mm across the slot (seed 2's learned contact is 0.46-0.62 mm off): without the
    search the blade lands on the rim and the screw does not turn (the slot's 0.1 mm play is the
    physics'); with it the blade is seated a few probes out (at -0.45 mm) and drives the screw."""
    _, _, _, plain = _misaligned(skill, ur5e, S.Tr(0.0, 0.00045, 0.0), _Unsearched())
    assert not plain.success and abs(plain.details["advance_ratio"]) < 0.05 and "seated" not in plain.details, plain
    _, _, _, r = _misaligned(skill, ur5e, S.Tr(0.0, 0.00045, 0.0))
    assert r.success and r.details["seated"] and abs(r.details["seat_offset_mm"]) == pytest.approx(0.45), r
    assert r.details["in_slot_share"] > 0.9 and r.value < S.SUCCESS_MM, r


@pytest.mark.slow
@pytest.mark.parametrize("off_m", [0.001, 0.0003])
def test_evaluator_fails_an_off_centre_tip(skill, ur5e, off_m):
    """The right trajectory 1 mm or 0.3 mm off the slot's centre, across it (more than the slot's 0.1 mm
    play: the tip sits on the rim), run as planned (no seating search): the screw does not turn (under 5 %
    of the asked turn)."""
    _, _, _, off = _misaligned(skill, ur5e, S.Tr(0.0, off_m, 0.0), _Unsearched())
    assert not off.success and abs(off.details["advance_ratio"]) < 0.05 and off.details["in_slot_share"] < 0.2, off


@pytest.mark.slow
def test_a_tip_beyond_the_searchs_reach_fails(skill, ur5e):
    """The plan 1.5 mm across the slot, past the search's 1.05 mm reach: every probe meets the rim, the
    blade is not seated and the screw does not turn."""
    _, _, _, off = _misaligned(skill, ur5e, S.Tr(0.0, 0.0015, 0.0))
    assert not off.details["seated"] and not off.success and abs(off.details["advance_ratio"]) < 0.05, off


def test_seat_offsets_nearest_first():
    """The search's offsets: the plan, then out on alternate sides, one step at a time, to the reach."""
    o = seat_offsets(0.00015, 0.00105)
    assert len(o) == 15 and o[0] == 0.0 and np.allclose(o[1:5], [0.00015, -0.00015, 0.0003, -0.0003])
    assert np.max(np.abs(o)) == pytest.approx(0.00105) and np.all(np.diff(np.abs(o)) >= -1e-12)


@pytest.mark.slow
def test_driving_too_far_fails(skill, ur5e):
    """Two-sided: the plan for 1.5 times the asked turns drives the screw past +10 % and fails."""
    from tooluse.core.documents import Pose, TaskParams

    cfg = S.TASK.sample_config(np.random.default_rng(1), ur5e.workspace)
    T0 = cfg.manipulandum_start.matrix()
    turns = 1.5 * cfg.params.turns
    far = cfg.model_copy(update={"params": TaskParams(turns=turns),
                                 "manipulandum_goal": Pose.from_matrix(T0 @ se3.se3_exp(S.S_SCREW, 2 * np.pi * turns))})
    cand = apply_skill(skill, far).candidates[0]
    r = _run(S.TASK, ur5e, cfg, cand.poses, cand.components, S.TASK.training_grasp())
    assert not r.success and r.details["advance_ratio"] > 1.2, r


def test_end_to_end_ur5e_method_beats_baseline(skill, demos, ur5e):
    """Two trials per condition on the UR5e (two different grasps)."""
    m = ev.evaluate_task(S.TASK, ur5e, skill, trials=2, seed=0, condition="method")
    assert all(t.result.success for t in m.trials), [t.result for t in m.trials]
    assert all(t.result.details["axis_tilt_max_deg"] < S.SUCCESS_DEG for t in m.trials)
    b = ev.evaluate_task(S.TASK, ur5e, skill, trials=2, seed=0, condition="baseline", demos=demos)
    assert not any(t.result.success for t in b.trials)


def _taught(keys, fs_index):
    """Dense poses and labels of noise-free taught keyframes whose functional part starts at
    keyframe ``fs_index``: preparation up to the keyframe before it, contact into it."""
    poses, labels = [keys[0]], ["preparation"]
    for i, (a, b) in enumerate(zip(keys[:-1], keys[1:])):
        seg = se3.interpolate_poses(a, b, 0.009, np.deg2rad(4.5), include_start=False)
        if i + 1 < fs_index:
            lab = "preparation"
        elif i + 1 == fs_index:
            lab = "contact" if fs_index > 1 else "preparation"
        else:
            lab = "finishing" if i + 1 == len(keys) - 1 else "functional"
        poses += seg
        labels += [lab] * (len(seg) - 1) + ["functional" if i + 1 == fs_index else lab]
    return np.array(poses), labels


@pytest.mark.slow
def test_taught_motion_drives_the_screw(ur5e):
    """The demonstrator's noise-free motion, run by the UR5e with the training grasp, does the task."""
    cfg = S.TASK.sample_config(np.random.default_rng(7), ur5e.workspace)
    keys = S.TASK.keyframes(cfg.manipulandum_start.matrix(), cfg.params.turns, 0)
    poses, labels = _taught(keys, 2)
    r = _run(S.TASK, ur5e, cfg, poses, labels, S.TASK.training_grasp())
    assert r.success and r.value < 0.5, r


@pytest.mark.slow
def test_ten_trials_ur5e_meet_the_target(skill):
    """The issue's figure: 10/10 UR5e trials driven within 10 % with the axis within 2 degrees (seed 0)."""
    m = ev.evaluate_task(S.TASK, get_plugin_manager().get("robots", "ur5e").create(), skill, trials=10, seed=0)
    assert m.summary()["successes"] == 10


def test_the_head_carries_the_intended_friction_and_inertia():
    """The screw's head (link 1) has the tip friction and the moment of inertia add_screw asks for
    (given together in one changeDynamics call, pybullet put them on the base and left the head at
    friction 0.5 and 4.8e-6 kg m^2, light enough for contact residuals to drag it round)."""
    from tooluse.core.sim import World

    w = World(kinematic=False)
    b = S.add_screw(w, S.screw_pose(np.array([0.5, 0.0]), 0.0, 0.01), "screw")
    info = w.client.getDynamicsInfo(b, 1)
    assert info[1] == pytest.approx(S.TIP_FRICTION) and np.allclose(info[2], S.SCREW_INERTIA), info


def test_a_substitute_driver_gets_the_slots_collision_margin():
    """A substitute tool driving the screw (``eval --tool``, a handover's receiver) gets what the slot's
    fit needs of the task's own driver (:meth:`Screw.tool_dynamics`): with pybullet's default margin a
    1 mm blade never entered the 1.2 mm slot (the handover's screwdriver: advance 0 in every trial)."""
    import trimesh

    from tooluse.core.sim import World
    from tooluse.core.substitution.evaluate import SubstituteTask

    blade = trimesh.creation.box((0.0055, 0.001, 0.02))
    margin = {}
    for name, task in (("own", S.TASK), ("substitute", SubstituteTask(S.TASK, [blade], [np.eye(4)]))):
        with World(kinematic=True) as world:
            task.add_tool(world, np.eye(4), "tool")
            margin[name] = world.client.getDynamicsInfo(world.body("tool"), -1)[11]
    assert margin["own"] == pytest.approx(S.COLLISION_MARGIN_M)
    assert margin["substitute"] == pytest.approx(S.COLLISION_MARGIN_M)


def test_the_turn_asked_is_the_goals_own():
    """The functional part turns the driver by the goal's turn (within 0.5 %) on seeds 0-9: the angle comes
    from the goal's rotation, the learned pitch picks only the whole turns. Read as advance / learned pitch
    it was 0.94-1.08 of the goal's turn (seed 4: 0.943, and the screw, 3 % behind the driver, stopped at
    0.89-0.90 of the request in half its trials)."""
    from tooluse.core.evaluation import trial_rng

    ws = get_plugin_manager().get("robots", "ur5e").create().workspace
    for seed in range(10):
        skill = learn_skill(S.TASK.demonstrate(20, seed=seed))
        cfg = S.TASK.sample_config(trial_rng(seed, "screw", 0), ws)
        cand = apply_skill(skill, cfg).candidates[0]
        f = [k for k, c in enumerate(cand.components) if c == "functional"]
        T0 = cfg.manipulandum_start.matrix()
        a, b = (se3.inv(T0) @ np.asarray(cand.poses)[k] for k in (f[0], f[-1]))
        turned = (np.arctan2(a[1, 0], a[0, 0]) - np.arctan2(b[1, 0], b[0, 0])) % (2 * np.pi)
        assert turned / (2 * np.pi * cfg.params.turns) == pytest.approx(1.0, abs=0.005), seed

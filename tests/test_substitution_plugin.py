"""The substitute objects and their evaluators; substitute trials in physics (UR5e)."""

from __future__ import annotations

import numpy as np
import pytest

from tooluse.core.documents import TaskConfig, TaskParams, Pose
from tooluse.core.substitution.evaluate import baseline_skill, evaluate_substitute
from tooluse.core.substitution.skill import substitute_skill
from tooluse.core.tristar import learn_skill
from tooluse.plugins.tasks.substitutes import all_substitutes, make_task, source_meshes, substitutes
from tooluse.plugins.tasks.substitutes import adapters

TASKS = ("knock", "stir", "push", "scoop", "cut")


def test_three_tool_and_three_manipulandum_substitutes_per_task():
    cat = all_substitutes()
    assert set(cat) == set(TASKS)
    real = set()
    for task, pairs in cat.items():
        assert len(pairs) == 3
        tools, mans = [p[0] for p in pairs], [p[1] for p in pairs]
        assert len({t.name for t in tools}) == 3 and len({m.name for m in mans}) == 3
        assert any(o.similar for o in tools + mans) and any(not o.similar for o in tools + mans)
        for t in tools:
            assert t.role == "tool" and len(t.grasps) >= 3
            assert all(np.allclose(g[:3, :3].T @ g[:3, :3], np.eye(3), atol=1e-9) for g in t.grasps)
            assert not np.allclose(t.T_conv_obj, np.eye(4))  # stored in a frame of its own
        for o in tools + mans:
            assert all(p.is_convex for p in o.parts) and o.mesh().extents.max() < 0.25
            if o.source.startswith("pybullet_data"):
                real.add(o.source)
    assert len(real) >= 4


class _Beads:
    """A world that knows only where the beads are (all the stir's evaluator reads of it)."""

    def __init__(self, P):
        self.P = {f"tracer{k}": p for k, p in enumerate(P)}

    def pose(self, name):
        T = np.eye(4)
        T[:3, 3] = self.P[name]
        return T


def _stir_log(tips, P, labels):
    return {"tips": tips, "scene": {"tracers": [f"tracer{k}" for k in range(len(P))], "tracer_starts": P,
                                    "tracer_labels": np.asarray(labels)}}


@pytest.mark.parametrize("pair", [0, 2])
def test_the_substitute_stir_is_judged_by_the_source_criterion_mixing_included(pair):
    """The substitutes' stir is the source task's judge (one criterion, the source's thresholds) on the
    substitute bowl's own inside: a stir whose tip stays inside for the circles asked but leaves the beads
    sorted fails (the old adapter rule, 100 % inside and the circles only, passed it)."""
    from tooluse.plugins.tasks import stir

    tool, man = substitutes("stir")[pair]
    st = make_task("stir", tool, man)
    assert isinstance(st.task, stir.Stir) and st.task.bowl is not None  # the source's evaluator, the substitute's bowl
    inner = man.truth["inner"]
    assert st.task.container().radii.min() == pytest.approx(inner, abs=0.003)  # its own wall, not the source's 5.5 cm
    cfg = TaskConfig(manipulandum_start=Pose.from_matrix(np.eye(4)), params=TaskParams(circles=2))
    a = np.linspace(0, 4 * np.pi, 200)
    r = 0.6 * inner
    inside = np.c_[r * np.cos(a), r * np.sin(a), np.full(200, man.truth["floor"] + 0.005)]
    P, labels = st.task.bead_layout()
    assert len(P) >= 20
    world = _Beads(P)
    shuffled = np.random.default_rng(0).permutation(labels)  # the same places, the colours mixed
    ok = st.evaluate(world, cfg, _stir_log(inside, P, shuffled))
    assert ok.success and ok.value == 100.0 and abs(ok.details["circles"] - 2) < 0.01
    sorted_ = st.evaluate(world, cfg, _stir_log(inside, P, labels))  # inside, the circles made, nothing mixed
    assert sorted_.value == 100.0 and abs(sorted_.details["circles"] - 2) < 0.01
    assert not sorted_.success
    assert sorted_.details["mixing_index"] < stir.MIX_SUCCESS <= ok.details["mixing_index"]
    wide = inside * [1.0 / 0.6 * 1.2, 1.0 / 0.6 * 1.2, 1.0]  # 1.2 times the bowl's inner radius: outside its wall
    bad = st.evaluate(world, cfg, _stir_log(wide, P, shuffled))
    assert not bad.success and bad.value == 0.0
    short = st.evaluate(world, cfg, _stir_log(inside[:60], P, shuffled))
    assert not short.success  # inside and mixed, but not the circles asked
    out = P.copy()
    out[0] += [0.0, 0.0, 0.2]  # one bead thrown out over the rim
    spilled = st.evaluate(_Beads(out), cfg, _stir_log(inside, out, shuffled))
    assert not spilled.success and spilled.details["beads_in_bowl"] == len(P) - 1


def test_cut_line_and_its_axes_follow_the_substitute():
    pairs = substitutes("cut")
    big, roll, cube = (p[1] for p in pairs)
    ys, tops = adapters.cut_line(big)
    assert abs(ys.max() - ys.min() - 0.049) < 0.002 and np.allclose(tops, 0.0225, atol=1e-4)
    ys, tops = adapters.cut_line(roll)
    assert tops.max() > tops[0] + 0.01  # a curved top
    assert adapters.cut_axes(big) == (1,) and adapters.cut_axes(cube) == (1, 0)


@pytest.fixture(scope="module")
def knock_skill():
    return learn_skill(make_task("knock", *substitutes("knock")[0]).task.demonstrate(20, 0))


def test_a_substitute_hammer_knocks_and_the_random_contact_baseline_does_worse(knock_skill):
    from tooluse.plugins.robots import ur5e

    tool, man = substitutes("knock")[0]
    st_mesh, sm_mesh = source_meshes("knock")
    res = substitute_skill(knock_skill, st_mesh, tool.mesh(), sm_mesh, man.mesh(), tool.name, man.name)
    task = make_task("knock", tool, man)
    robot = ur5e.create()
    method = evaluate_substitute(task, robot, res.skill, 2, 0, "method")
    base = evaluate_substitute(task, robot, res.skill, 2, 0, "baseline", lambda rng: baseline_skill(res, rng))
    assert method.summary()["successes"] == 2
    assert base.summary()["successes"] < 2


@pytest.mark.slow
@pytest.mark.parametrize("task", TASKS)
def test_every_substitute_pair_runs_one_trial(task):
    from tooluse.plugins.robots import ur5e

    st_mesh, sm_mesh = source_meshes(task)
    pairs = substitutes(task)
    skill = learn_skill(make_task(task, *pairs[0]).task.demonstrate(20, 0))
    for tool, man in pairs:
        res = substitute_skill(skill, st_mesh, tool.mesh(), sm_mesh, man.mesh(), tool.name, man.name)
        run = evaluate_substitute(make_task(task, tool, man), ur5e.create(), res.skill, 1, 0, "method")
        assert run.trials[0].result.reachable, (task, tool.name, run.trials[0].reason)


def test_the_mug_is_laid_with_its_opening_to_the_scoops_front():
    """The opening cue and the surface and rim shifts place the mug as a hand-set pose that scoops
    (lying, opening forwards, its lower wall on the scoop's floor): only the roll about the mug's
    axis, which moves just the handle, is left free."""
    from tooluse.core import se3
    from tooluse.plugins.tasks.scoop import Tr

    st_mesh, sm_mesh = source_meshes("scoop")
    pairs = substitutes("scoop")
    skill = learn_skill(make_task("scoop", *pairs[0]).task.demonstrate(20, 0))
    mug, can = pairs[2]
    res = substitute_skill(skill, st_mesh, mug.mesh(), sm_mesh, can.mesh(), mug.name, can.name)
    A = res.T_srctool_subtool
    H = Tr(0.10, 0, -0.066) @ mug.T_conv_obj  # hand-set: scoops 6/6 in physics
    axis_A = A[:3, :3] @ mug.T_conv_obj[:3, :3].T @ [1.0, 0, 0]  # the mug's axis (opening) in the scoop frame
    assert np.degrees(np.arccos(np.clip(axis_A @ [1.0, 0, 0], -1, 1))) < 10
    P = mug.mesh().vertices
    lo_A, hi_A = (P @ A[:3, :3].T + A[:3, 3]).min(0), (P @ A[:3, :3].T + A[:3, 3]).max(0)
    lo_H, hi_H = (P @ H[:3, :3].T + H[:3, 3]).min(0), (P @ H[:3, :3].T + H[:3, 3]).max(0)
    assert abs(hi_A[0] - hi_H[0]) < 0.012  # the rim near the scoop's front
    assert abs(hi_A[2] - hi_H[2]) < 0.006  # the lower wall at the floor (tool z is down)


class _ShiftedPerception:
    """Sees the manipulandum ``dx`` off along world x and the grasp exactly; ``fail``: sees nothing."""

    name = "shifted"

    def __init__(self, dx: float = 0.0, fail: bool = False) -> None:
        self.dx, self.fail, self.models = dx, fail, []

    def estimate_object_pose(self, world, name, model_mesh=None):
        from tooluse.core.errors import TaskFailed
        from tooluse.core.interfaces import PoseEstimate

        if self.fail:
            raise TaskFailed("nothing in view")
        self.models.append(model_mesh)
        return PoseEstimate(se3_shift(self.dx) @ world.pose(name), 0.9, "shifted")

    def estimate_tool_in_gripper(self, world, robot, tool_name, tool_mesh=None):
        from tooluse.core import se3
        from tooluse.core.interfaces import GraspEstimate

        self.models.append(tool_mesh)
        F, T = robot.flange_pose(), world.pose(tool_name)
        return GraspEstimate(se3.inv(F) @ T, T, F, 0.95, "shifted")


def se3_shift(dx: float) -> np.ndarray:
    from tooluse.core import se3

    return se3.transform_from(p=[dx, 0.0, 0.0])


def test_substitute_trials_plan_with_what_perception_sees_of_the_substitutes():
    """With a perception back-end (``--realism paper``'s rgbd on the benchmark) the substitute trials plan
    with the perceived poses, its models the substitutes' own meshes: exact, the rake pushes the big block
    to its goal; seen 5 cm off, the same trial misses by about that; seeing nothing, it is "not perceived"."""
    from tooluse.plugins.robots import ur5e

    tool, man = substitutes("push")[0]
    st_mesh, sm_mesh = source_meshes("push")
    skill = learn_skill(make_task("push", tool, man).task.demonstrate(20, 0))
    res = substitute_skill(skill, st_mesh, tool.mesh(), sm_mesh, man.mesh(), tool.name, man.name)
    task, robot = make_task("push", tool, man), ur5e.create()
    exact = _ShiftedPerception()
    ok = evaluate_substitute(task, robot, res.skill, 1, 0, "method", perception=exact).trials[0]
    assert ok.result.success and ok.perception["manipulandum_error_mm"] < 0.01, ok
    assert exact.models[0].extents == pytest.approx(man.mesh().extents, abs=1e-6)  # the substitute's model
    assert exact.models[1].extents == pytest.approx(tool.mesh().extents, abs=1e-6)
    off = evaluate_substitute(task, robot, res.skill, 1, 0, "method", perception=_ShiftedPerception(0.05)).trials[0]
    assert not off.result.success and off.result.value > 3.0 and off.perception["manipulandum_error_mm"] == pytest.approx(50, abs=0.1)
    blind = evaluate_substitute(task, robot, res.skill, 1, 0, "method", perception=_ShiftedPerception(fail=True))
    assert blind.trials[0].reason.startswith("not perceived: ") and blind.summary()["not_perceived"] == 1

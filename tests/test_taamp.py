"""TAAMP / TAMP planners: affordance planning, the search, replay in simulation, the CLI."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tooluse.plugins.planners.affordance import clip_to_region, plan_affordances, possible_axes
from tooluse.plugins.planners.replay import replay
from tooluse.plugins.planners.scenes import SCENES, make_scene
from tooluse.plugins.planners.search import run
from tooluse.plugins.planners.skills import learn
from tooluse.plugins.planners.world import SceneWorld


def test_skills_learn_the_affordances_of_table_4_1():
    pick, place, push = learn("pick"), learn("place"), learn("push")
    assert pick.task_type == "finite_effects" and pick.affordances.frame in ("world", "manipulandum")
    assert np.allclose(pick.affordances.axes[0].screw, [0, 0, 0, 0, 0, 1], atol=0.05)
    assert np.allclose(place.affordances.axes[0].screw, [0, 0, 0, 0, 0, -1], atol=0.05)
    assert push.task_type == "infinite_effects" and push.affordances.frame == "any"
    assert len(push.affordances.span) == 2  # translations in the table plane


CASES = [("constrained1", "place", "celery", "sink"), ("constrained1-tool", "push", "celery", "table"),
         ("infeasible", "pick", "celery", None), ("constrained2", "place", "celery", "sink")]


@pytest.mark.parametrize("scene,action,thing,target", CASES)
def test_advancement_gives_the_sweeps_answers(scene, action, thing, target):
    s = make_scene(scene)
    sw = SceneWorld(s, with_robot=False)
    try:
        t = s.things[thing]
        axes = possible_axes(action, learn(action), s, thing, t.T_world, target, t.T_thing_grasp)
        env = sw.env_names({thing})
        a = plan_affordances(sw, thing, axes, env, np.random.default_rng(1), "advance")
        b = plan_affordances(sw, thing, axes, env, np.random.default_rng(1), "sweep")
        assert a.constrained and b.constrained
        assert a.feasible == b.feasible
        assert a.intervals == b.intervals
        assert a.queries < b.queries
    finally:
        sw.close()


def test_feasible_pushes_in_the_tunnel_run_along_it():
    s = make_scene("constrained1-tool")
    sw = SceneWorld(s, with_robot=False)
    try:
        t = s.things["celery"]
        axes = possible_axes("push", learn("push"), s, "celery", t.T_world, "table")
        res = plan_affordances(sw, "celery", axes, sw.env_names({"celery"}), np.random.default_rng(0))
        res = clip_to_region(res, s, "table", lambda T: T[..., :3, 3], 0.002)  # the goal: out on the table
        dirs = [np.degrees(np.arctan2(ax.S[4], ax.S[3])) for ax, iv in zip(res.axes, res.intervals) if iv]
        assert dirs and all(min(abs(d - 90), abs(d + 90)) <= 10 for d in dirs)
    finally:
        sw.close()


def _tool_case(scene, action, tool):
    from tooluse.plugins.planners.affordance import per_axis, restrict_to_region
    from tooluse.plugins.planners.streams import Streams

    s = make_scene(scene)
    sw = SceneWorld(s, with_robot=False)
    st = Streams(sw, np.random.default_rng(0))
    T0 = s.things["celery"].T_world
    axes = restrict_to_region(possible_axes(action, learn(action), s, "celery", T0, "table"), s, "table",
                              lambda T: T[..., :3, 3], 0.002)
    env = sw.env_names({"celery", tool}, movables=False)

    carried = per_axis(lambda ax: st.carried(action, tool, "celery", T0, ax.goal(max(ax.hi, 0.01))))
    return s, sw, st, T0, axes, env, carried


def _deg(ax):
    """The direction of a planar translation axis, whole degrees."""
    return round(float(np.degrees(np.arctan2(ax.S[4], ax.S[3]))))


def _dirs(res):
    return {_deg(ax) for ax, iv in zip(res.axes, res.intervals) if iv}


def test_the_tools_swept_path_narrows_the_pulls_beside_the_tunnel():
    """constrained2-tool: of the pulls that bring the celery to the table, those whose L-tool would
    sweep through the tunnel are not afforded; what is left passes the robot stage's tool test."""
    from tooluse.plugins.planners.streams import Failure

    s, sw, st, T0, axes, env, carried = _tool_case("constrained2-tool", "pull", "ltool")
    try:
        thing_only = clip_to_region(plan_affordances(sw, "celery", axes, env, np.random.default_rng(1)), s, "table",
                                    lambda T: T[..., :3, 3], 0.002)
        with_tool = clip_to_region(plan_affordances(sw, "celery", axes, env, np.random.default_rng(1), carried=carried),
                                   s, "table", lambda T: T[..., :3, 3], 0.002)
        assert with_tool.feasible and with_tool.constrained
        swept = plan_affordances(sw, "celery", axes, env, np.random.default_rng(1), "sweep", carried=carried)
        assert clip_to_region(swept, s, "table", lambda T: T[..., :3, 3], 0.002).intervals == with_tool.intervals
        assert _dirs(with_tool) < _dirs(thing_only)  # a strict subset
        rng = np.random.default_rng(3)
        for _ in range(12):
            ax, t = with_tool.sample(rng)
            poses, comps = st._trajectory("pull", T0, ax.goal(t))
            st._test_tool_sweep("ltool", "celery", poses, comps)  # raises Failure if the tool hits
        blocked = [ax for ax, iv in zip(thing_only.axes, thing_only.intervals) if iv
                   and _deg(ax) not in _dirs(with_tool)]
        ax = blocked[0]
        poses, comps = st._trajectory("pull", T0, ax.goal(ax.hi))
        with pytest.raises(Failure):
            st._test_tool_sweep("ltool", "celery", poses, comps)
    finally:
        sw.close()


def test_advancement_gives_the_sweeps_answers_with_the_tool_carried():
    s, sw, st, T0, axes, env, carried = _tool_case("constrained1-tool", "push", "ttool")
    try:
        a = plan_affordances(sw, "celery", axes, env, np.random.default_rng(1), "advance", carried=carried)
        b = plan_affordances(sw, "celery", axes, env, np.random.default_rng(1), "sweep", carried=carried)
        alone = plan_affordances(sw, "celery", axes, env, np.random.default_rng(1), "advance")
        assert a.constrained and a.feasible and a.intervals == b.intervals and a.queries < b.queries
        assert _dirs(a) <= _dirs(alone)
    finally:
        sw.close()


@pytest.mark.parametrize("robot", ["iiwa", "youbot"])
@pytest.mark.parametrize("scene", ["infeasible", "infeasible-tool"])
def test_taamp_decides_infeasible_scenes_without_the_robot(scene, robot):
    r = run(make_scene(scene, robot), "taamp", timeout_s=30, seed=0)
    assert r.status == "infeasible"
    assert r.reason.startswith("the environment affords no pick") and r.reason.endswith("of celery")
    if scene == "infeasible-tool":
        assert "push" in r.reason
    assert r.stats["samples"] == 0  # no robot parameter was ever sampled


def test_region_test_of_many_points_names_the_first_region_like_region_of():
    from tooluse.plugins.planners.affordance import Axis, _in_region, _intervals

    s = make_scene("constrained1-tool")
    rng = np.random.default_rng(5)
    P = np.column_stack([rng.uniform(0.3, 1.0, 400), rng.uniform(-0.45, 0.45, 400), np.zeros(400)])
    for r in [x.name for x in s.regions] + ["nowhere"]:
        assert (s.in_region(P, r) == np.array([s.region_of(p) == r for p in P])).all()
    T0 = s.things["celery"].T_world
    for S in (np.array([0, 0, 0, 0.6, 0.8, 0]), np.array([0, 0, 1.0, 0.1, -0.2, 0])):
        ax = Axis(S, "world", T0, 0.0, 0.5)
        ts = np.append(np.arange(0.0, 0.5, 0.002), 0.5)
        slow = np.array([s.region_of(ax.goal(t)[:3, 3]) == "table" for t in ts])  # one pose at a time
        assert slow.any() and not slow.all()
        assert _in_region(ax, 0.0, 0.5, s, "table", lambda T: T[..., :3, 3], 0.002) == _intervals(ts, slow)


def test_closed_form_screw_exp_and_quaternion_match_the_core():
    from tooluse.core import se3
    from tooluse.plugins.planners.affordance import screw_exp, screw_exp_many
    from tooluse.plugins.planners.world import quat_xyzw

    rng = np.random.default_rng(3)
    for k in range(100):
        w = rng.normal(size=3) if k % 2 else np.zeros(3)
        v = rng.normal(size=3)
        S = np.concatenate([w / np.linalg.norm(w), v]) if k % 2 else np.concatenate([w, v / np.linalg.norm(v)])
        t = float(rng.uniform(-3, 3))
        T = screw_exp(S, t)
        assert np.allclose(T, se3.se3_exp(S, t), atol=1e-9)
        ts = rng.uniform(-3, 3, 5)
        assert np.allclose(screw_exp_many(S, ts), [screw_exp(S, x) for x in ts], atol=1e-12)
        q = np.array(quat_xyzw(T[:3, :3]))
        q_core = se3.pq_from_transform(T)[1]
        assert min(np.abs(q - q_core).max(), np.abs(q + q_core).max()) < 1e-9


def test_youbot_scenes_lie_in_its_workspace():
    from tooluse.plugins.planners.world import make_robot

    ws = make_robot("youbot").workspace
    for name in ("unconstrained", "constrained1", "constrained2"):
        s = make_scene(name, "youbot")
        for r in s.regions:
            if r.name in ("sink", "stove", "table"):
                c = np.array([(r.lo[0] + r.hi[0]) / 2, (r.lo[1] + r.hi[1]) / 2, 0.05])
                assert ws.contains(c), (name, r.name, c)


def test_tamp_cannot_decide_infeasibility():
    r = run(make_scene("infeasible"), "tamp", timeout_s=4, seed=0)
    assert r.status == "timeout"


@pytest.mark.parametrize("scene", ["unconstrained", "constrained1", "constrained2"])
def test_taamp_plans_replay_to_the_goal(scene):
    s = make_scene(scene)
    r = run(s, "taamp", timeout_s=90, seed=0)
    assert r.status == "solved", r.reason
    names = [st.action[0] for st in r.steps]
    assert names[-1] == "cook" and "wash" in names
    if scene == "constrained2":
        assert r.steps[0].action[:2] == ("pick", "radish")  # backtracking: the radish goes first
        assert r.steps[1].action[0] == "place" and r.steps[1].action[2] != "sink"
    rep = replay(s, r.steps)
    assert rep.ok, rep.reason
    broken = [st for st in r.steps if st.action[0] != "wash"]  # replay must notice a missing wash
    assert not replay(s, broken).ok


SOLVABLE = [sc for sc in SCENES if not sc.startswith("infeasible")]


@pytest.mark.slow
@pytest.mark.parametrize("scene", SOLVABLE)
@pytest.mark.parametrize("robot", ["iiwa", "youbot"])
def test_every_scene_solved_and_replayed(scene, robot):
    s = make_scene(scene, robot)
    r = run(s, "taamp", timeout_s=300, seed=0)
    assert r.status == "solved", r.reason
    rep = replay(s, r.steps)
    assert rep.ok, rep.reason
    if scene.endswith("-tool"):
        assert any(st.action[0] in ("push", "pull") for st in r.steps)


def test_portfolio_answers_with_the_first_planner():
    from tooluse.plugins.planners._planner import PortfolioPlanner

    out = PortfolioPlanner().plan("infeasible", timeout_s=20, seed=0)
    assert out["status"] == "infeasible" and out["winner"] == "taamp"
    assert out["reason"] == "the environment affords no pick of celery"


def test_cli_json():
    from typer.testing import CliRunner

    from tooluse.plugins.planners.cli import plan_app

    res = CliRunner().invoke(plan_app, ["infeasible", "--json", "--timeout", "20"])
    assert res.exit_code == 0
    out = json.loads(res.output.strip().splitlines()[-1])
    assert out["status"] == "infeasible" and out["plan"] == []
    assert out["reason"] == "the environment affords no pick of celery"
    bad = CliRunner().invoke(plan_app, ["kitchen", "--json"])
    assert bad.exit_code == 2


def test_plugins_are_registered():
    from tooluse.core.plugins import PluginManager

    pm = PluginManager()
    names = set(pm.objects("planners"))
    assert {"taamp", "tamp", "portfolio"} <= names

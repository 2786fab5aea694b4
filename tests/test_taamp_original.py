"""TAAMP on the original's layout (``--layout original``): the geometry read from the published
scene files, sampled placements, the return-home goal, and that the geometry changes outcomes."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tooluse.plugins.planners.affordance import plan_affordances, possible_axes
from tooluse.plugins.planners.original import ORIGINAL_SCENES, make_original_scene
from tooluse.plugins.planners.replay import replay
from tooluse.plugins.planners.scenes import make_scene, thing_region
from tooluse.plugins.planners.search import run
from tooluse.plugins.planners.skills import learn
from tooluse.plugins.planners.streams import Streams
from tooluse.plugins.planners.world import IIWA_HOME, SceneWorld


def _size(thing) -> np.ndarray:
    """Full extents (x, y, z) of a thing's bounding box of parts."""
    lo = np.min([np.array(c) - h for h, c in thing.parts], axis=0)
    hi = np.max([np.array(c) + h for h, c in thing.parts], axis=0)
    return hi - lo


# (scene, sink xy, stove xy, celery xy, radish xy) as the run.py files of scenes 1, 2, 3, 5, 7, 8 place them
FACTS = [("unconstrained", (-0.5, 0.0), (0.5, 0.0), (0.0, 0.5), (0.0, -0.5)),
         ("unconstrained-tool", (-0.5, -0.3), (0.5, -0.3), (-0.66, 0.66), (0.0, -0.5)),
         ("constrained1", (-0.5, 0.0), (0.5, 0.0), (0.0, 0.5), None),
         ("constrained2", (-0.5, 0.0), (0.5, 0.0), (0.0, 0.5), (-0.5, 0.0)),
         ("infeasible", (-0.5, 0.0), (0.5, 0.0), (0.0, 0.5), (0.0, -0.5)),
         ("infeasible-tool", (-0.5, -0.3), (0.5, -0.3), (-0.66, 0.66), (0.0, -0.5))]


@pytest.mark.parametrize("name,sink,stove,celery,radish", FACTS)
def test_geometry_is_the_scene_files(name, sink, stove, celery, radish):
    s = make_scene(name, "iiwa", "original")
    assert s.layout.centre == (0.0, 0.0) and s.floor == ((1.0, 1.0), (0.0, 0.0))  # the 2 x 2 m floor, base at the origin
    for body, xy in (("sink_body", sink), ("stove_body", stove)):  # collision bodies, 0.25 x 0.25 x 0.05 m on the floor
        t = s.things[body]
        assert not t.movable and np.allclose(t.T_world[:2, 3], xy)
        assert np.allclose(_size(t), [0.25, 0.25, 0.05]) and np.isclose(t.T_world[2, 3] + t.parts[0][1][2] - 0.025, 0.0)
    for region, xy in (("sink", sink), ("stove", stove)):
        r = s.region(region)
        assert np.allclose([(r.lo[0] + r.hi[0]) / 2, (r.lo[1] + r.hi[1]) / 2], xy) and r.z == pytest.approx(0.05)
    c = s.things["celery"]
    assert np.allclose(c.T_world[:2, 3], celery)
    if name.endswith("-tool"):  # the tool target: a cylinder 0.079 m across, 0.199 m tall
        assert c.shape == "cylinder" and np.allclose(_size(c), [0.079, 0.079, 0.199])
        assert np.hypot(*celery) > 0.9  # out of the arm's reach
        # the original's pull tool (meiying_L_pull_tool.obj) with its mesh origin at (0, 0.3), on the floor:
        # hook bar x -0.0895..-0.0405, arm to x 0.3095 at y 0.0755..0.1245; grasped at (0.1, 0.1) from the origin
        L = s.things["ltool"]
        lo, hi = _world_box(L)
        assert np.allclose(lo, [-0.0895, 0.3 - 0.1245, 0.002], atol=1e-6) and np.allclose(hi, [0.3095, 0.3 + 0.1245, 0.051], atol=1e-6)
        assert np.allclose((L.T_world @ L.T_thing_grasp)[:3, 3], [0.1, 0.4, 0.0265], atol=1e-6)
        assert L.grasp_shifts == (0.0, -0.18)  # or 3 cm from its arm's free end
        assert s.tool_block_h == pytest.approx(0.0995) and s.contacts["pull"][0] == pytest.approx(0.308)
    else:  # block_for_pick_and_place_mid_size
        assert np.allclose(_size(c), [0.06, 0.075, 0.2])
    assert c.T_world[2, 3] == pytest.approx(0.1, abs=0.003)  # on the floor
    if radish is not None:
        t = s.things["radish"]
        assert np.allclose(t.T_world[:2, 3], radish)
        if name == "constrained2":  # the cyan mid-size block in the sink's middle, on the sink
            assert np.allclose(_size(t), [0.06, 0.075, 0.2]) and t.T_world[2, 3] == pytest.approx(0.15, abs=0.003)
        else:
            assert np.allclose(_size(t), [0.06, 0.06, 0.2])
    dishes = [t for n, t in s.things.items() if n.startswith("dish")]
    if name.startswith("constrained"):  # eight 0.06 x 0.06 x 0.1 blocks, 0.08 (0.1 on y) from the sink's middle
        assert len(dishes) == 8
        offs = sorted(tuple(np.round(t.T_world[:2, 3] - sink, 3)) for t in dishes)
        assert offs == sorted([(0.08, 0.0), (-0.08, 0.0), (0.0, 0.1), (0.08, 0.08), (-0.08, 0.08), (0.0, -0.1),
                               (0.08, -0.08), (-0.08, -0.08)])
        assert all(np.allclose(_size(t), [0.06, 0.06, 0.1]) and t.T_world[2, 3] == pytest.approx(0.1, abs=0.003) for t in dishes)
    else:
        assert not dishes
    if name.startswith("infeasible"):  # the occluder: a 0.26 x 0.26 x 0.255 cover over the celery
        o = s.things["container"]
        assert np.allclose(o.T_world[:2, 3], celery) and np.allclose(_size(o), [0.26, 0.26, 0.255])
        assert o.parts[-1][1][2] + o.parts[-1][0][2] == pytest.approx(0.255)
    # around the base, not only in front of it: things on both sides of the robot
    xs = [t.T_world[0, 3] for t in s.things.values()]
    assert min(xs) < -0.3 and max(xs) > 0.3
    assert s.return_home and s.placements == "sampled"


def test_all_eight_scenes_are_built_for_the_iiwa_only():
    assert set(ORIGINAL_SCENES) == {"unconstrained", "unconstrained-tool", "constrained1", "constrained1-tool",
                                    "constrained2", "constrained2-tool", "infeasible", "infeasible-tool"}
    with pytest.raises(ValueError, match="iiwa only"):
        make_scene("unconstrained", "youbot", "original")
    assert make_scene("unconstrained").layout_kind == "compact"  # the default stays the compact layout


def test_placements_are_sampled_off_the_grid_and_seeded():
    s = make_scene("unconstrained", "iiwa", "original")
    t = s.things["celery"]

    def anchors(seed):
        axes = possible_axes("place", learn("place"), s, "celery", t.T_world, "sink", t.T_thing_grasp,
                             np.random.default_rng(seed))
        return np.array([[a.T_anchor[0, 3], a.T_anchor[1, 3], np.arctan2(a.T_anchor[1, 0], a.T_anchor[0, 0])] for a in axes])

    A, B = anchors(0), anchors(0)
    assert len(A) >= 100 and np.array_equal(A, B)  # the same seed, the same placements
    assert not np.allclose(A[:20], anchors(1)[:20])
    sink = s.region("sink")
    assert np.all((A[:, 0] > sink.lo[0]) & (A[:, 0] < sink.hi[0]) & (A[:, 1] > sink.lo[1]) & (A[:, 1] < sink.hi[1]))
    # off the compact layout's 2 cm x 30 degree grid: positions and yaws take many distinct values
    on_grid = np.isclose(np.mod(A[:, 0] - (sink.lo[0] + 0.0375) + 1e-9, 0.02), 0.0, atol=1e-6)
    assert on_grid.mean() < 0.05
    assert len(np.unique(np.round(np.mod(A[:, 2], np.pi / 6), 4))) > 50
    # the block rests on the sink's top: 0.05 + half its height
    assert np.allclose([a.T_anchor[2, 3] for a in possible_axes("place", learn("place"), s, "celery", t.T_world, "sink",
                                                                t.T_thing_grasp, np.random.default_rng(0))],
                       0.05 + t.rest_h)


def test_the_plan_ends_with_the_arm_home_and_replays():
    s = make_scene("unconstrained", "iiwa", "original")
    r = run(s, "taamp", timeout_s=60, seed=0)
    assert r.status == "solved", r.reason
    assert r.steps[-1].action == ("home", "arm")
    assert np.allclose(r.steps[-1].waypoints[-1].q, IIWA_HOME)
    assert not np.allclose(r.steps[-2].state.q, IIWA_HOME)  # the last action does not leave it home by itself
    rep = replay(s, r.steps)
    assert rep.ok, rep.reason
    no_home = replay(s, r.steps[:-1])  # replay checks the goal's return home
    assert not no_home.ok and no_home.reason == "the arm is not home at the end"
    assert [st.action[0] for st in r.steps][:6] == ["pick", "place", "wash", "pick", "place", "cook"]


def test_the_sink_body_changes_what_the_environment_affords():
    """Placements on the floor beside the sink overlap its body: blocked with the body, free without."""
    rng = np.random.default_rng(3)
    out = {}
    for body in (True, False):
        s = make_original_scene("unconstrained", sink_body=body)
        sw = SceneWorld(s, with_robot=False)
        try:
            t = s.things["radish"]
            sink = s.region("sink")
            # radish placements whose centre is 3 cm outside the sink's edge (the block is 6 cm wide)
            T = t.T_world.copy()
            T[:3, 3] = [sink.hi[0] + 0.02, 0.0, t.rest_h]
            env = sw.env_names({"radish"})
            out[body] = (sw.probe_collides("radish", T, env),
                         plan_affordances(sw, "radish", possible_axes("pick", learn("pick"), s, "radish", T, None), env, rng).feasible)
        finally:
            sw.close()
    assert out[True][0] and not out[False][0]  # the block overlaps the sink body only when it has one
    assert not out[True][1] and out[False][1]  # and so it affords no pick there with the body, and a pick without
    assert "sink_body" not in make_original_scene("unconstrained", sink_body=False).things


@pytest.mark.parametrize("scene", ["infeasible", "infeasible-tool"])
def test_infeasible_scenes_are_answered_before_any_robot_work(scene):
    r = run(make_scene(scene, "iiwa", "original"), "taamp", timeout_s=30, seed=0)
    assert r.status == "infeasible"
    assert r.reason == ("the environment affords no pick of celery" if scene == "infeasible"
                        else "the environment affords no pull of celery")
    assert r.stats["samples"] == 0  # no robot parameter sampled: no IK, no motion


def test_infeasible_without_the_occluder_is_solved():
    """The occluder is what makes scene 7 infeasible: without it the same scene is solved."""
    s = make_scene("infeasible", "iiwa", "original")
    del s.things["container"]
    s.regions = [r for r in s.regions if r.name != "container"]
    r = run(s, "taamp", timeout_s=60, seed=0)
    assert r.status == "solved", r.reason


@pytest.mark.parametrize("scene", ["unconstrained-tool"])
def test_tool_scene_solved_with_a_pull_and_replayed(scene):
    s = make_scene(scene, "iiwa", "original")
    r = run(s, "taamp", timeout_s=90, seed=0)
    assert r.status == "solved", r.reason
    names = [st.action[0] for st in r.steps]
    assert "pull" in names and names.index("pull") < names.index("wash")
    rep = replay(s, r.steps)
    assert rep.ok, rep.reason


@pytest.mark.slow  # covered by benchmarks/taamp.py --layout original
@pytest.mark.parametrize("scene", ["constrained1", "constrained2", "constrained1-tool", "constrained2-tool"])
def test_constrained_scenes_solved_and_replayed(scene):
    s = make_scene(scene, "iiwa", "original")
    r = run(s, "taamp", timeout_s=150, seed=0)
    assert r.status == "solved", r.reason
    acts = [st.action for st in r.steps]
    if scene == "constrained2":  # the radish in the sink's one free spot goes first
        assert acts[0][:2] == ("pick", "radish")
    if scene.endswith("-tool"):  # out of the tunnel first: the target (scene 4) or the L-tool (scene 6)
        k = next(i for i, a in enumerate(acts) if a[0] == "push")
        assert acts[k][1:4] == ("ttool", "celery" if scene == "constrained1-tool" else "ltool", "tunnel")
        if scene == "constrained2-tool":
            assert any(a[:3] == ("pull", "ltool", "celery") for a in acts[k:])
    assert acts[-1] == ("home", "arm")
    rep = replay(s, r.steps)
    assert rep.ok, rep.reason


def test_cli_layout_option():
    from typer.testing import CliRunner

    from tooluse.plugins.planners.cli import plan_app

    res = CliRunner().invoke(plan_app, ["infeasible", "--layout", "original", "--json", "--timeout", "20"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.output.strip().splitlines()[-1])
    assert out["status"] == "infeasible" and out["reason"] == "the environment affords no pick of celery"
    assert CliRunner().invoke(plan_app, ["constrained1-tool", "--layout", "original", "--robot", "youbot"]).exit_code == 2
    assert CliRunner().invoke(plan_app, ["infeasible", "--layout", "sideways"]).exit_code == 2


# ----------------------------------------------------------------------------- the tunnel scenes (4 and 6)

# (scene, tunnel xy, tunnel height, celery xy, T-tool mesh origin xy, L-tool mesh origin xy) as the run.py
# files of scenes 4 and 6 place them; tunnel and tool sizes from the meshes' vertices
TUNNEL_FACTS = [("constrained1-tool", (0.1, 0.5), 0.255, (0.1, 0.5), (-0.1, 0.4), None),
                ("constrained2-tool", (0.09, 0.4), 0.105, (-0.66, 0.66), (-0.25, 0.0), (-0.05, 0.4))]


def _world_box(thing) -> tuple[np.ndarray, np.ndarray]:
    """World axis-aligned box (lo, hi) of a thing's parts (its yaw a multiple of 90 degrees)."""
    R, p = thing.T_world[:3, :3], thing.T_world[:3, 3]
    lo = np.min([p + R @ c - np.abs(R) @ h for h, c in thing.parts], axis=0)
    hi = np.max([p + R @ c + np.abs(R) @ h for h, c in thing.parts], axis=0)
    return lo, hi


@pytest.mark.parametrize("name,tunnel,height,celery,ttool,ltool", TUNNEL_FACTS)
def test_tunnel_scene_geometry_is_the_scene_files(name, tunnel, height, celery, ttool, ltool):
    s = make_scene(name, "iiwa", "original")
    for body, xy in (("sink_body", (-0.5, -0.3)), ("stove_body", (0.5, -0.3))):
        assert np.allclose(s.things[body].T_world[:2, 3], xy)
    assert np.allclose(s.things["radish"].T_world[:2, 3], (0.0, -0.5))
    c = s.things["celery"]  # the tool target, on the floor
    assert c.shape == "cylinder" and np.allclose(_size(c), [0.079, 0.079, 0.199])
    assert np.allclose(c.T_world[:3, 3], [*celery, 0.0995], atol=0.003)
    tu = s.things["tunnel"]  # 0.2 long (x), 0.31 wide, walls 1 cm, a 1 cm roof
    assert not tu.movable and np.allclose(tu.T_world[:2, 3], tunnel)
    lo, hi = _world_box(tu)
    assert np.allclose(lo, [tunnel[0] - 0.1, tunnel[1] - 0.155, 0.0]) and np.allclose(hi, [tunnel[0] + 0.1, tunnel[1] + 0.155, height])
    roof = max(tu.parts, key=lambda p: p[1][2])
    assert np.isclose(roof[1][2] - roof[0][2], height - 0.01)
    walls = [p for p in tu.parts if p is not roof]
    assert sorted(round(cc[1], 3) for _, cc in walls) == [-0.15, 0.15] and all(np.isclose(h[1], 0.005) for h, _ in walls)
    T = s.things["ttool"]  # T push tool: head 0.049 x 0.249, handle to 0.3745 behind the head's front, 0.049 thick
    lo, hi = _world_box(T)
    assert np.allclose(lo, [ttool[0] - 0.3745, ttool[1] - 0.1245, 0.002], atol=1e-6)
    assert np.allclose(hi, [ttool[0] - 0.0005, ttool[1] + 0.1245, 0.051], atol=1e-6)
    g = (T.T_world @ T.T_thing_grasp)[:3, 3]  # tool_grasp_pose (-0.19, 0, 0): on the handle, at its mid-height
    assert np.allclose(g, [ttool[0] - 0.19, ttool[1], 0.0265], atol=1e-6)
    if ltool is None:
        assert "ltool" not in s.things
        assert thing_region(s, "celery", c.T_world) == "tunnel"
    else:  # L pull tool: arm x -0.1495..0.1995 at y 0.0755..0.1245, hook bar x -0.1995..-0.1505, y +-0.1245
        L = s.things["ltool"]
        lo, hi = _world_box(L)
        assert np.allclose(lo, [ltool[0] - 0.1995, ltool[1] - 0.1245, 0.002], atol=1e-6)
        assert np.allclose(hi, [ltool[0] + 0.1995, ltool[1] + 0.1245, 0.051], atol=1e-6)
        g = (L.T_world @ L.T_thing_grasp)[:3, 3]  # tool_grasp_pose (0.1, 0.1, 0)
        assert np.allclose(g, [ltool[0] + 0.1, ltool[1] + 0.1, 0.0265], atol=1e-6)
        assert thing_region(s, "ltool", L.T_world) == "tunnel" and thing_region(s, "celery", c.T_world) == "far"
    assert s.return_home and s.placements == "sampled"


def _pick_afforded(scene, thing: str) -> bool:
    sw = SceneWorld(scene, with_robot=False)
    try:
        t = scene.things[thing]
        env = sw.env_names({thing})
        return plan_affordances(sw, thing, possible_axes("pick", learn("pick"), scene, thing, t.T_world, None),
                                env, np.random.default_rng(0)).feasible
    finally:
        sw.close()


@pytest.mark.parametrize("name,thing", [("constrained1-tool", "celery"), ("constrained2-tool", "ltool")])
def test_the_tunnel_body_is_what_forbids_the_pick(name, thing):
    """Under the roof the thing cannot be lifted; without the tunnel's collision body it can: the
    tunnel is a body, and the plan must push first."""
    assert not _pick_afforded(make_original_scene(name), thing)
    free = make_original_scene(name, tunnel_body=False)
    assert "tunnel" not in free.things and _pick_afforded(free, thing)


@pytest.mark.parametrize("name", ["constrained1-tool", "constrained2-tool"])
def test_tools_touch_the_target_resting_on_the_floor(name):
    """The push and pull contacts learned for these tools: at the start of a push or pull along +x the
    tool is 0-1 cm from the target without touching it, resting on the floor (bottom at z 0-5 mm)."""
    s = make_original_scene(name)
    s.things["celery"].T_world[:2, 3] = (0.0, 0.6)  # on the open floor
    sw = SceneWorld(s, with_robot=False)
    try:
        st = Streams(sw, np.random.default_rng(0))
        T0 = s.things["celery"].T_world
        T1 = T0.copy()
        T1[0, 3] += 0.1
        for action, tool in (("push", "ttool"), ("pull", "ltool")):
            if tool not in s.things:
                continue
            car = st.carried(action, tool, "celery", T0, T1)
            P = T0 @ car.T_thing_body
            d = sw.probe_clearance(tool, P, ["celery"])
            assert 0.0 < d < 0.01, (action, d)
            lo = min(P[2, 3] + c[2] - h[2] for h, c in s.things[tool].parts)
            assert 0.0 <= lo < 0.005, (action, lo)
    finally:
        sw.close()


def test_the_original_grasp_alone_cannot_push_the_target_out(monkeypatch):
    """Scene 4: with the T grasped only where the original grasps it (0.19 m behind the head), the
    iiwa's forearm meets the tunnel's roof before the target is out, at either grasp turn; grasped 3 cm
    from the handle's end, the same push (the shortest that gets it out, along the tunnel) goes through
    (at one turn at least: the other's IK may fail from where the grasp left the joints). The
    roof is met at every fourth pose of the push already, so the coarse test before tracking
    (``Streams._test_arm_coarse``, when switched on) rejects those pushes untracked and passes the
    one that goes through."""
    from tooluse.core import se3
    from tooluse.plugins.planners import streams
    from tooluse.plugins.planners.search import Planner
    from tooluse.plugins.planners.skills import T_GRASP_GRIPPER
    from tooluse.plugins.planners.streams import Failure, GeoState

    s = make_original_scene("constrained1-tool")
    assert s.things["ttool"].grasp_shifts == (0.0, -0.1545)  # the grasps the scene's grasp stream offers
    assert make_original_scene("constrained1-tool", grasp_shifts=False).things["ttool"].grasp_shifts == ()
    p = Planner(s, True, 0)
    p.streams.coarse_test = True  # off by default (see Streams.coarse_test)
    tracked = [0]
    real_track = streams.execute_trajectory

    def track(*a, **k):
        tracked[0] += 1
        return real_track(*a, **k)

    monkeypatch.setattr(streams, "execute_trajectory", track)
    try:
        T_tool = s.things["ttool"].T_world
        push = ("push", "ttool", "celery", "tunnel", "table")
        out = {}
        for shift in (0.0, -0.1545):
            for turn in (0.0, np.pi):  # the tool held as the pick stream holds it, at the grasp's joints
                G = se3.transform_from(p=[shift, 0.0, 0.0]) @ s.things["ttool"].T_thing_grasp @ se3.transform_from(se3.so3_exp([0, 0, turn]))
                held = p.streams.F_g @ se3.inv(T_GRASP_GRIPPER) @ se3.inv(G)
                ik = p.sw.robot.ik_world(T_tool @ se3.inv(held), p.sw.robot.home)
                assert ik.success
                gs = GeoState({n: t.T_world.copy() for n, t in s.things.items() if t.movable}, ("ttool", held), ik.q)
                ares, _ = p.affordance_test(push, gs)
                ax, iv = next((a, i) for a, i in zip(ares.axes, ares.intervals) if i and a.S[3] > 0.999)
                p.streams._restore(gs)
                try:
                    p.streams.sample(push, gs, lambda: (ax, iv[0][0]))
                    out[shift, turn] = "ok"
                except Failure as f:
                    out[shift, turn] = (f.kind, tuple(sorted(f.hits)), tracked[0])
                tracked[0] = 0
        # the arm against the roof is found by the coarse test, before the push is tracked in full
        assert out[0.0, 0.0] == out[0.0, np.pi] == ("collision", ("tunnel",), 0), out
        assert "ok" in (out[-0.1545, 0.0], out[-0.1545, np.pi]), out
    finally:
        p.close()


def test_the_push_tool_fits_the_tunnel_touching_the_l_off_its_axis():
    """Scene 6: the T's 0.249 m head touches the L-tool's arm end inside the 0.29 m tunnel only off the
    arm's axis (at the middle of the hook's span, ``push_y``); on the axis it overlaps a wall."""
    hits = {}
    for push_y in (0.1, 0.0):
        s = make_original_scene("constrained2-tool")
        s.things["ltool"].push_y = push_y
        sw = SceneWorld(s, with_robot=False)
        try:
            T0 = s.things["ltool"].T_world
            T1 = T0.copy()
            T1[0, 3] -= 0.12  # out of the tunnel's -x end
            car = Streams(sw, np.random.default_rng(0)).carried("push", "ttool", "ltool", T0, T1)
            P = T0 @ car.T_thing_body
            hits[push_y] = sw.colliders("ttool", P, ["tunnel"])
            assert 0.0 < sw.probe_clearance("ttool", P, ["ltool"]) < 0.01  # touching the arm's end
        finally:
            sw.close()
    assert hits == {0.1: set(), 0.0: {"tunnel"}}


def test_task_plans_are_kept_per_problem_and_planner(monkeypatch):
    """The search asks pyperplan the same problem again after restoring its uncertain facts: the
    answer is kept, equal to a fresh one, the caller's copy is its own, and another planner (another
    run, in the same process) plans anew."""
    from tooluse.plugins.planners import search, task
    from tooluse.plugins.planners.search import Planner

    calls = []
    monkeypatch.setattr(search, "solve", lambda *a: calls.append(1) or task.solve(*a))
    s = make_scene("constrained2-tool", "iiwa", "original")
    p = Planner(s, True, 0)
    try:
        things, regions, init, certified = p.problem
        facts, goal = init | certified, {("cooked", "celery")}
        a = p.task_plan(things, regions, facts, goal)
        a.append(("mutated",))
        b = p.task_plan(things, regions, set(facts), goal)
        assert len(calls) == 1 and ("mutated",) not in b
        assert b == task.solve(things, regions, facts, goal) and b[0] == ("pick", "ltool", "tunnel")  # optimistic
        # a different problem is planned anew: the L-tool cannot be picked under the roof, so push it out first
        c = p.task_plan(things, regions, facts - {("can-pick", "ltool", "tunnel")}, goal)
        assert len(calls) == 2 and c[:2] == [("pick", "ttool", "table"), ("push", "ttool", "ltool", "tunnel", "table")]
    finally:
        p.close()
    q = Planner(s, False, 0)
    try:
        q.task_plan(things, regions, facts, goal)
        assert len(calls) == 3  # nothing kept from the other planner
    finally:
        q.close()


def test_a_tool_action_failing_on_the_robot_draws_the_tools_grasp_anew():
    """The grasp of a tool decides where the arm is while it pushes or pulls: a push that the robot
    cannot do after the tool's pick gets at most ``GRASP_BUDGET`` samples with that grasp and then
    drops the pick, so the next plan draws a grasp anew (instead of keeping it for ``REUSE`` more
    failures at a doubling budget)."""
    import time

    from tooluse.plugins.planners.search import GRASP_BUDGET, Planner
    from tooluse.plugins.planners.streams import Failure, GeoState

    s = make_original_scene("constrained1-tool")
    p = Planner(s, True, 0)
    try:
        plan = [("pick", "ttool", "table"), ("push", "ttool", "celery", "tunnel", "table")]
        real = p.streams.sample

        pushes = []

        def sample(action, gs, draw):
            if action[0] == "push":  # as the roof does to the arm
                pushes.append(1)
                raise Failure("collision", {"tunnel"})
            return real(action, gs, draw)

        p.streams.sample = sample
        gs0 = GeoState({n: t.T_world.copy() for n, t in s.things.items() if t.movable}, None, p.sw.robot.home.copy())
        out = p.instantiate(plan, gs0, budget=64, deadline=time.monotonic() + 60)
        assert out[0] is None and out[1] == plan[1]
        assert tuple(plan[:1]) not in p.prefixes  # the pick is sampled anew
        assert len(pushes) == GRASP_BUDGET == 8  # after 8 pushes with that grasp, not the budget's 64
        # a place after a pick is not a tool action: its failure keeps the pick for REUSE failures
        plan2 = [("pick", "radish", "table"), ("place", "radish", "sink")]
        p.streams.sample = lambda a, gs, d: (_ for _ in ()).throw(Failure("ik")) if a[0] == "place" else real(a, gs, d)
        p.instantiate(plan2, gs0, budget=2, deadline=time.monotonic() + 60)
        assert tuple(plan2[:1]) in p.prefixes
    finally:
        p.close()


def test_the_grasp_budget_counts_only_samples_past_the_tests_before_ik():
    """Both planners give a grasp ``GRASP_BUDGET`` attempts on the robot: samples that a test before
    IK rejects (TAMP draws pushes in every direction; here 9 of 10 fail its region or tool-sweep
    test, about what scene 4 does: 60 of 64 in a probe) do not use the grasp's budget; they have
    their own bound, ``CHEAP`` per sample of the search's budget, so a step whose every sample is
    rejected before IK still ends. The rule is the same code for TAAMP (its samples, drawn from
    the certified affordances, rarely fail those tests); shown here on TAMP, which they hurt."""
    import time

    from tooluse.plugins.planners.search import CHEAP, GRASP_BUDGET, Planner
    from tooluse.plugins.planners.streams import Failure, GeoState

    s = make_original_scene("constrained1-tool")
    p = Planner(s, False, 0)  # TAMP
    try:
        plan = [("pick", "ttool", "table"), ("push", "ttool", "celery", "tunnel", "table")]
        real = p.streams.sample
        seen = {"cheap": 0, "tracked": 0}
        every = [10]

        def sample(action, gs, draw):
            if action[0] != "push":
                return real(action, gs, draw)
            if (seen["cheap"] + seen["tracked"] + 1) % every[0]:
                seen["cheap"] += 1
                raise Failure("region", cheap=True)
            seen["tracked"] += 1
            raise Failure("collision", {"tunnel"})  # as the roof does to the arm

        p.streams.sample = sample
        gs0 = GeoState({n: t.T_world.copy() for n, t in s.things.items() if t.movable}, None, p.sw.robot.home.copy())
        out = p.instantiate(plan, gs0, budget=12, deadline=time.monotonic() + 60)
        assert out[0] is None and out[1] == plan[1]
        assert tuple(plan[:1]) not in p.prefixes  # the grasp is drawn anew after them
        assert seen["tracked"] == GRASP_BUDGET == 8  # with the old rule (64 samples in all) 6
        assert seen["cheap"] == 9 * GRASP_BUDGET
        # every sample rejected before IK: the step ends after CHEAP x budget of them
        seen.update(cheap=0, tracked=0)
        every[0] = 10**9
        out = p.instantiate(plan, gs0, budget=12, deadline=time.monotonic() + 60)
        assert out[0] is None and seen == {"cheap": CHEAP * 12, "tracked": 0}
    finally:
        p.close()


def test_a_thing_left_where_the_statics_forbid_its_next_action_is_moved_anew():
    """Scene 6: a push that leaves the L-tool still under the roof (its pick is not afforded there)
    drops that push, so the next plan pushes anew, instead of resampling the steps after it first."""
    import time

    from tooluse.plugins.planners.search import Planner
    from tooluse.plugins.planners.streams import GeoState, StepResult

    s = make_original_scene("constrained2-tool")
    p = Planner(s, True, 0)
    try:
        plan = [("pick", "ttool", "table"), ("push", "ttool", "ltool", "tunnel", "table"),
                ("place", "ttool", "table"), ("pick", "ltool", "table")]
        gs0 = GeoState({n: t.T_world.copy() for n, t in s.things.items() if t.movable}, None, p.sw.robot.home.copy())
        pushed = gs0.copy()
        pushed.poses["ltool"][0, 3] -= 0.02  # 2 cm: its arm's end still under the roof
        for k in range(3):  # instantiated steps, as an earlier plan left them
            p.prefixes[tuple(plan[:k + 1])] = StepResult(plan[k], {}, [], gs0 if k == 0 else pushed)
        out = p.instantiate(plan, gs0, budget=2, deadline=time.monotonic() + 30)
        assert out[0] is None and out[1] == plan[3] and out[4] == {"affordance": 1}
        assert tuple(plan[:2]) not in p.prefixes and tuple(plan[:3]) not in p.prefixes  # the push is drawn anew
        assert tuple(plan[:1]) in p.prefixes  # the pick before it is kept
    finally:
        p.close()


def test_the_search_can_count_its_cpu_seconds():
    """``clock="cpu"``: the timeout counts the process's CPU seconds, so a loaded machine (here: a
    sleep in every sample, wall time the process does not spend) does not decide the outcome;
    the wall clock (the default) counts the sleeps."""
    import time

    from tooluse.plugins.planners.search import Planner

    with pytest.raises(ValueError, match="clock: expected one of wall, cpu"):
        Planner(make_scene("infeasible", "iiwa", "compact"), False, 0, clock="gpu")
    for clock in ("cpu", "wall"):
        p = Planner(make_scene("infeasible", "iiwa", "compact"), False, 0, clock=clock)  # TAMP: runs to its timeout
        slept = []
        try:
            real = p.streams.sample

            def slow(action, gs, draw):
                time.sleep(0.2)
                slept.append(0.2)
                return real(action, gs, draw)

            p.streams.sample = slow
            w0 = time.monotonic()
            r = p.solve(0.3)
            wall = time.monotonic() - w0
        finally:
            p.close()
        assert r.status == "timeout" and r.time_s >= 0.3 and slept
        if clock == "cpu":  # the sleeps are not in its time
            assert r.time_s == pytest.approx(r.stats["cpu_s"], abs=0.05) and wall >= r.time_s + 0.9 * sum(slept)
        else:  # they are
            assert wall == pytest.approx(r.time_s, abs=0.05) and r.stats["cpu_s"] <= r.time_s - 0.9 * sum(slept)


def _pull_states():
    """The pull's state after the pick of the L-tool (held by the first sample), and the same with the
    tool grasped 3 cm further along (moved with the flange), and with the celery 3 cm aside."""
    from tooluse.core import se3
    from tooluse.plugins.planners.search import Planner
    from tooluse.plugins.planners.streams import GeoState

    s = make_scene("unconstrained-tool", "iiwa", "original")
    p = Planner(s, True, seed=0)
    gs = GeoState({n: t.T_world.copy() for n, t in s.things.items() if t.movable}, None, p.sw.robot.home.copy())
    pick = ("pick", "ltool", "table")
    res, _ = p.affordance_test(pick, gs)
    for _ in range(50):
        p.streams._restore(gs)
        try:
            held = p.streams.sample(pick, gs, lambda: res.sample(p.rng)).state
            break
        except Exception:
            continue
    p.close()
    regrasped = held.copy()
    shift = se3.transform_from(p=[0.03, 0.0, 0.0])
    regrasped.held = (held.held[0], held.held[1] @ shift)
    regrasped.poses["ltool"] = held.poses["ltool"] @ shift
    aside = held.copy()
    aside.poses["celery"] = se3.transform_from(p=[0.0, 0.03, 0.0]) @ held.poses["celery"]
    return s, held, regrasped, aside


def test_a_new_grasp_of_the_pulls_tool_asks_the_affordance_layer_nothing_new():
    """The pull's affordance answer does not depend on where the tool stands (it is not among the
    bodies asked about; the tool carried is placed from the thing and the skill): a regrasp is
    served from the cache, the answer equals a fresh planner's there, and moving the thing pulled
    asks again."""
    from tooluse.plugins.planners.search import Planner

    s, held, regrasped, aside = _pull_states()
    pull = ("pull", "ltool", "celery", "far", "table")
    p = Planner(s, True, seed=3)
    first, _ = p.affordance_test(pull, held)
    n = p.stats["affordance_queries"]
    assert n > 0
    again, _ = p.affordance_test(pull, regrasped)
    assert p.stats["affordance_queries"] == n and again is first
    p.affordance_test(pull, aside)
    assert p.stats["affordance_queries"] > n
    p.close()
    fresh = Planner(s, True, seed=3)
    try:  # the same rng draws from the regrasped state: the same answer, asked anew
        own, _ = fresh.affordance_test(pull, regrasped)
        assert fresh.stats["affordance_queries"] == n
        assert own.feasible == first.feasible and own.intervals == first.intervals
    finally:
        fresh.close()

"""The planner: PDDL task planning, stream sampling over action parameters, motion planning.

Loop (in the manner of PDDLStream's incremental/adaptive algorithms):

1. plan on the symbolic state with every stream-certified fact (``can-pick``, ``can-place``,
   ``can-push``, ``can-pull``, ``free``) assumed true unless learned false;
2. instantiate the plan action by action in the geometric state, up to ``budget`` samples each;
3. a failed action removes its fact: for TAAMP's affordance test this is *certain* (the environment
   alone decides it); when movable things are what blocks, ``free`` of the region is removed
   instead, so the task planner moves them first (picking from a region gives ``free`` back);
   sampling that ran out of budget is *uncertain*: when no plan is left, uncertain facts are
   restored and the budget doubled. No plan with only certain failures: infeasible, with a reason.

``affordances=False`` is TAMP (goal parameters from the possible affordances, everything tested on
robot trajectories); ``True`` is TAAMP (the affordance test stream and sampling stream in front).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from .affordance import clip_to_region, per_axis, plan_affordances, restrict_to_region
from .scenes import Scene, thing_region
from .streams import Failure, GeoState, StepResult, Streams
from .task import solve
from .world import SceneWorld

log = logging.getLogger(__name__)
PLACE_TARGETS = ("table", "sink", "stove")
CHEAP = 8  # samples failing a test before IK allowed per sample of the budget
REUSE = 2  # failures after an instantiated prefix before its last step is resampled
CLOCKS = {"wall": time.monotonic, "cpu": time.process_time}
GRASP_BUDGET = 8  # tracked samples (past the tests before IK) of a push or pull per grasp of its tool


@dataclass
class PlanResult:
    """``status`` solved, infeasible or timeout; the plan steps; the reason; counters."""

    status: str
    time_s: float
    steps: list[StepResult] = field(default_factory=list)
    reason: str | None = None
    stats: dict = field(default_factory=dict)

    def plan_json(self) -> list[dict]:
        """The plan as JSON-able dicts (action, arguments, goal position)."""
        out = []
        for s in self.steps:
            d = {"action": s.action[0], "args": list(s.action[1:])}
            if "goal" in s.params:
                d["goal_position"] = [round(float(x), 4) for x in s.params["goal"][:3, 3]]
            out.append(d)
        return out


def _facts(scene: Scene, sw: SceneWorld, st: Streams):
    things = [n for n, t in scene.things.items() if t.movable]
    regions = [r.name for r in scene.regions]
    init = {("handempty",), ("sink", "sink"), ("stove", "stove")}
    for n in things:
        init |= {("movable", n), ("at", n, thing_region(scene, n, scene.things[n].T_world))}
        kind = scene.things[n].kind
        if kind in ("ltool", "ttool"):
            init.add(("tool", n))
        if kind == "ltool":
            init.add(("hook", n))
    certified = set()
    for r in regions:
        init.add(("free", r))
        if _reachable(scene, sw, st, r):
            init.add(("reachable", r))
    for o in things:
        for r in regions:
            certified.add(("can-pick", o, r))
            if r in PLACE_TARGETS:
                certified.add(("can-place", o, r))
            for t in things:
                if t != o and scene.things[t].kind == "ttool":
                    certified.add(("can-push", t, o, r, "table"))
                if t != o and scene.things[t].kind == "ltool" and scene.things[o].kind == "block":
                    certified.add(("can-pull", t, o, r, "table"))
    return things, regions, init, certified


def _reachable(scene: Scene, sw: SceneWorld, st: Streams, region: str) -> bool:
    """Robot test: IK reaches a top-down grasp at the region's centre at one of four yaws (a 5-DoF
    arm reaches a top-down pose only at some yaws)."""
    from tooluse.core.robot import top_down

    r = scene.region(region)
    c = [*r.probe_xy, r.z + 0.02 * scene.s + scene.layout.grip_m]
    return any(sw.robot.ik_world(top_down(c, yaw)).success for yaw in (0.0, np.pi / 2, np.pi, -np.pi / 2))


class Planner:
    """TAMP (``affordances=False``) or TAAMP (``True``) on a scene (see the module docstring)."""

    def __init__(self, scene: Scene, affordances: bool, seed: int = 0, method: str = "advance",
                 clock: str = "wall") -> None:
        self.scene, self.affordances, self.method = scene, affordances, method
        if clock not in CLOCKS:
            raise ValueError(f"clock: expected one of {', '.join(CLOCKS)}, got {clock!r}")
        #: what the timeout counts: wall-clock seconds, or the process's CPU seconds (on a loaded
        #: machine the same search gets less CPU per wall second)
        self.now = CLOCKS[clock]
        self.rng = np.random.default_rng(seed)
        self.sw = SceneWorld(scene)
        self.streams = Streams(self.sw, self.rng)
        self.cache: dict = {}
        self.prefixes: dict[tuple, StepResult] = {}  # instantiated plan prefixes, by their actions
        self.prefix_failures: dict[tuple, int] = {}
        self.initial = {n: t.T_world.copy() for n, t in scene.things.items() if t.movable}
        self.stats = {"samples": 0, "affordance_queries": 0, "task_plans": 0}
        #: task plans by their problem (the search asks the same one again each time it restores its
        #: uncertain facts; grounding and A* cost up to a second on the tunnel scenes). Per planner,
        #: so that no run is served by an earlier one's answers
        self.task_plans: dict[frozenset, tuple | None] = {}
        # posing the problem, before the clock of solve() starts: skills are learned from their
        # demonstrations beforehand (as in the paper), and the initial facts (with which regions the
        # robot reaches, a static fact of the layout) are built once
        t0 = time.monotonic()
        for a in ("pick", "place", "push", "pull"):
            self.streams.skill(a)
        self.problem = _facts(scene, self.sw, self.streams)
        self.stats["setup_s"] = round(time.monotonic() - t0, 3)

    def close(self) -> None:
        """Release the pybullet world."""
        self.sw.close()

    # ------------------------------------------------------------------ affordance layer
    def affordance_test(self, action: tuple[str, ...], gs: GeoState):
        """Test and sampling stream of TAAMP: feasible affordances of ``action`` here (cached per context)."""
        thing, target, axes = self.streams.axes(action, gs)
        ignore = {thing} | ({action[1]} if action[0] in ("push", "pull") else set())
        # the context: where the things are, but not the tool of a push or pull. The layer never
        # asks about that body where it stands (it is left out of the environment, and the tool it
        # carries along each axis is placed from the thing's pose and the skill), so a new grasp of
        # the tool, which moves it, asks the same question again
        ctx = tuple(sorted((n, tuple(np.round(T[:3, 3], 4))) for n, T in gs.poses.items() if n in {thing} or n not in ignore))
        key = (action[0], thing, target, ctx)
        if key not in self.cache:
            self.streams._restore(gs)
            region = target is not None and action[0] != "place"
            point, res_m = self.streams.grasp_point(thing), 0.002 * self.scene.s
            if region:  # only the actions that reach the target region
                axes = restrict_to_region(axes, self.scene, target, point, res_m)
            carried = self._carried(action, thing, gs.poses[thing])

            def afford(env):
                res = plan_affordances(self.sw, thing, axes, env, self.rng, self.method, carried=carried)
                if region:
                    res = clip_to_region(res, self.scene, target, point, res_m)
                self.stats["affordance_queries"] += res.queries
                return res

            # statics first: when they alone forbid the action the answer is certain, and one scan
            # decides it; otherwise the movable things are added (blocked_by_movables when they forbid it)
            res = afford(self.sw.env_names(ignore, movables=False))
            blocked_by_movables = False
            if res.feasible and any(n not in ignore for n in self.sw.env_names(ignore) if n not in self.sw.static):
                full = afford(self.sw.env_names(ignore))
                blocked_by_movables = not full.feasible
                res = full
            if res.feasible or not self._sampled(action):
                self.cache[key] = (res, blocked_by_movables)
            else:  # none of this draw of placements is free: the next query draws anew
                return res, blocked_by_movables
        return self.cache[key]

    def _sampled(self, action) -> bool:
        """A place among placements drawn at random: finding none of them free proves nothing."""
        return action[0] == "place" and self.scene.placements == "sampled"

    def _carried(self, action, thing: str, T_start: np.ndarray):
        """For a push or pull of ``thing`` from ``T_start``: the tool carried along each axis (see
        :mod:`.affordance`), worked out once per axis for both scans of a context."""
        if action[0] not in ("push", "pull"):
            return None
        step = 0.01 * self.scene.s
        return per_axis(lambda ax: self.streams.carried(action[0], action[1], thing, T_start, ax.goal(max(ax.hi, step))))

    # ------------------------------------------------------------------ instantiation
    def instantiate(self, plan, gs: GeoState, budget: int, deadline: float):
        """Steps of ``plan`` from ``gs``, or ``(None, failed action, certain, blocked_by_movables, kinds)``."""
        steps = []
        if self.affordances:  # the affordance test stream first, on every action the plan has not yet disturbed
            touched: set[str] = set()
            for action in plan:
                if action[0] in ("wash", "cook"):
                    continue
                thing = self._thing(action)
                if thing not in touched and not (touched - {action[1]}):
                    res, movables = self.affordance_test(action, gs)
                    if not res.feasible:
                        return (None, action, not movables and not self._sampled(action),
                                movables and self._occupied(action, gs), {"affordance": 1})
                touched |= {thing, action[1]}
        for i, action in enumerate(plan):
            prefix = tuple(plan[: i + 1])
            if prefix in self.prefixes:  # an instantiated prefix of an earlier plan, reused
                steps.append(self.prefixes[prefix])
                gs = steps[-1].state
                continue
            if action[0] in ("wash", "cook"):
                steps.append(StepResult(action, {}, [], gs.copy()))
                continue
            if self.affordances:
                res, movables = self.affordance_test(action, gs)
                if not res.feasible:  # certain when statics alone forbid it and the thing is where it began
                    self._blame(tuple(plan[:i]))
                    thing = self._thing(action)
                    moved = [j for j in range(i) if plan[j][0] in ("push", "pull") and plan[j][2] == thing]
                    if moved and not movables:  # the statics forbid it where a tool left the thing: move it anew
                        self._forget(tuple(plan[:moved[-1] + 1]))
                    same = action[0] == "place" or np.allclose(gs.poses[thing], self.initial[thing])
                    same = same and not self._sampled(action)
                    return None, action, same and not movables, movables and self._occupied(action, gs), {"affordance": 1}
                draw = lambda res=res: res.sample(self.rng)  # noqa: E731
            else:
                draw = self.streams.draw_possible(self.streams.axes(action, gs)[2])
            kinds: dict[str, int] = {}
            hits: dict[str, int] = {}
            done = None
            cap = self._tracked_cap(plan, i, budget)
            tracked = cheap = 0
            # tracked samples (those that pass the planner's tests before IK) against the cap; the ones
            # those tests reject cost little and have their own bound, CHEAP per sample of the budget
            while tracked < cap and cheap < CHEAP * budget:
                if self.now() > deadline:
                    return None, action, False, False, {"timeout": 1}
                self.stats["samples"] += 1
                self.streams._restore(gs)
                try:
                    done = self.streams.sample(action, gs, draw)
                    break
                except Failure as f:
                    cheap += f.cheap
                    tracked += not f.cheap
                    kinds[f.kind] = kinds.get(f.kind, 0) + 1
                    for h in f.hits:
                        hits[h] = hits.get(h, 0) + 1
            if done is None:
                self._blame(tuple(plan[:i]))
                if self._after_pick(plan, i):
                    self._forget(tuple(plan[:i]))  # the tool's grasp decides the arm's reach: draw it anew first
                movable_hits = sum(v for k, v in hits.items() if k in self.scene.things and self.scene.things[k].movable)
                return None, action, False, movable_hits > 0.5 * max(1, kinds.get("collision", 0)), kinds
            steps.append(done)
            self.prefixes[prefix] = done
            gs = done.state
        return steps, None, False, False, {}

    @staticmethod
    def _after_pick(plan, i: int) -> bool:
        """Whether step ``i`` is a push or pull right after the pick of its tool."""
        return plan[i][0] in ("push", "pull") and i > 0 and plan[i - 1][:2] == ("pick", plan[i][1])

    def _tracked_cap(self, plan, i: int, budget: int) -> int:
        """Tracked samples allowed to step ``i`` of ``plan``: ``budget``; a push or pull right after
        its tool's pick at most ``GRASP_BUDGET`` with that grasp (when they fail, the grasp is drawn
        anew, not the budget doubled on it). Tracked means past every test the planner makes before
        IK (TAAMP draws from the affordance layer's certified intervals, TAMP from every possible
        one; both then test the goal's region and the held tool's path against the statics), so
        both planners give a grasp the same number of attempts on the robot."""
        return min(budget, GRASP_BUDGET) if self._after_pick(plan, i) else budget

    def _occupied(self, action, gs: GeoState) -> bool:
        """Whether another movable thing is in the action's target region (then moving it out helps;
        a thing merely reaching into the region from elsewhere makes the failure uncertain instead)."""
        if action[0] not in ("place", "push", "pull"):
            return True
        target = action[2] if action[0] == "place" else action[4]
        mine = {self._thing(action), action[1], gs.held[0] if gs.held else None}
        return any(thing_region(self.scene, n, T) == target for n, T in gs.poses.items() if n not in mine)

    def _forget(self, prefix: tuple) -> None:
        """Drop the instantiated ``prefix`` and everything built on it (it is sampled anew)."""
        for k in [k for k in self.prefixes if k[:len(prefix)] == prefix]:
            del self.prefixes[k]
        for k in [k for k in self.prefix_failures if k[:len(prefix)] == prefix]:
            del self.prefix_failures[k]

    def _blame(self, prefix: tuple) -> None:
        """An action failed after the instantiated ``prefix``. Every step of it is charged; the step
        ``k`` places before the failure is sampled anew (with everything built on it) after
        ``REUSE * k`` charges, so the nearest steps are resampled first: where they left things
        may be what blocks."""
        for j in range(len(prefix), 0, -1):
            key = prefix[:j]
            self.prefix_failures[key] = self.prefix_failures.get(key, 0) + 1
            if self.prefix_failures[key] >= REUSE * (len(prefix) - j + 1):
                for k in [k for k in self.prefixes if k[:j] == key]:
                    del self.prefixes[k]
                for k in [k for k in self.prefix_failures if k[:j] == key]:
                    del self.prefix_failures[k]
                return

    def solve(self, timeout_s: float) -> PlanResult:
        """Plan until solved, decided infeasible, or ``timeout_s`` seconds pass; ``stats["cpu_s"]``
        is the process CPU time the search took (on a loaded machine its wall time is longer)."""
        c0 = time.process_time()
        r = self._solve(timeout_s)
        r.stats["cpu_s"] = round(time.process_time() - c0, 3)
        return r

    def _solve(self, timeout_s: float) -> PlanResult:
        t0 = self.now()
        deadline = t0 + timeout_s
        things, regions, init, certified = self.problem
        goal = {("cooked", self.scene.goal_object)}
        certain, uncertain, unfree = set(), set(), set()
        budget = 8 if self.affordances else 12
        gs0 = GeoState({n: t.T_world.copy() for n, t in self.scene.things.items() if t.movable}, None,
                       self.sw.robot.home.copy())
        robot_reason = None
        while self.now() < deadline:
            facts = (init | certified) - certain - uncertain - {("free", r) for r in unfree}
            self.stats["task_plans"] += 1
            plan = self.task_plan(things, regions, facts, goal)
            if plan is None:
                if not uncertain and not unfree:
                    return PlanResult("infeasible", self.now() - t0, reason=self._reason(certain), stats=self.stats)
                uncertain.clear()
                unfree.clear()
                budget = min(2 * budget, 256)
                continue
            steps, action, sure, movables, kinds = self.instantiate(plan, gs0, budget, deadline)
            if steps is not None and self.scene.return_home:
                home = self._go_home(steps[-1].state)
                if home is None:  # the arm cannot get home from where the plan leaves it: sample the plan anew
                    self.stats["home_failures"] = self.stats.get("home_failures", 0) + 1
                    self._blame(tuple(plan))
                    continue
                steps = steps + [home]
            if steps is not None:
                return PlanResult("solved", self.now() - t0, steps, stats=self.stats)
            fact = self._fact(action)
            log.debug("failed %s (step %d) certain=%s movables=%s %s budget=%d", action, plan.index(action), sure,
                      movables, kinds, budget)
            if movables and action[0] != "pick":
                region = action[2] if action[0] == "place" else action[4]
                unfree.add(region)
                # a thing this plan put there is in the way: put it somewhere else next time
                uncertain |= {self._fact(a) for a in plan[: plan.index(action)] if a[0] == "place" and a[2] == region}
            elif sure:
                certain.add(fact)
            else:
                uncertain.add(fact)
                if kinds and self.affordances:
                    robot_reason = (f"the environment affords {action[0]} of {self._thing(action)}, but the robot "
                                    f"found no way to do it ({', '.join(f'{k} x{v}' for k, v in kinds.items())})")
        return PlanResult("timeout", self.now() - t0, reason=robot_reason or "timeout", stats=self.stats)

    def task_plan(self, things: list[str], regions: list[str], facts: set, goal: set) -> list | None:
        """:func:`.task.solve`, once per problem of this planner (a copy of the kept answer)."""
        key = frozenset(facts) | {("goal",) + g for g in goal}
        if key not in self.task_plans:
            plan = solve(things, regions, facts, goal)
            self.task_plans[key] = None if plan is None else tuple(plan)
        plan = self.task_plans[key]
        return None if plan is None else list(plan)

    def _go_home(self, st: GeoState) -> StepResult | None:
        """The goal's last part on a layout whose goal returns the arm home: a motion from the
        state the plan ends in to the home configuration (the step ``("home", "arm")``), or None."""
        from .motion import plan_motion
        from .streams import Waypoint

        home = self.sw.robot.home.copy()
        self.streams._restore(st)
        path = plan_motion(self.sw.arm, st.q, home, self.streams.motion_timeout_s, int(self.rng.integers(1 << 30)))
        self.streams._restore(st)
        if path is None:
            return None
        after = st.copy()
        after.q = home
        return StepResult(("home", "arm"), {}, [Waypoint(q, st.held) for q in path], after)

    @staticmethod
    def _thing(action):
        return action[2] if action[0] in ("push", "pull") else action[1]

    @staticmethod
    def _fact(action):
        name = action[0]
        if name in ("pick", "place"):
            return (f"can-{name}", action[1], action[2])
        return (f"can-{name}",) + tuple(action[1:])

    def _reason(self, certain) -> str:
        by_obj: dict[str, list[str]] = {}
        for f in sorted(certain):
            obj = f[2] if f[0] in ("can-push", "can-pull") else f[1]
            act = f[0][4:]
            if act not in by_obj.setdefault(obj, []):
                by_obj[obj].append(act)
        if not by_obj:
            return "no task plan reaches the goal"
        goal = self.scene.goal_object
        obj = goal if goal in by_obj else next(iter(by_obj))
        acts = by_obj[obj]
        words = acts[0] if len(acts) == 1 else ", ".join(acts[:-1]) + " or " + acts[-1]
        return f"the environment affords no {words} of {obj}"


def run(scene: Scene, planner: str, timeout_s: float, seed: int = 0, method: str = "advance",
        clock: str = "wall") -> PlanResult:
    """Plan ``scene`` with ``planner`` (``taamp`` or ``tamp``) within ``timeout_s`` seconds of
    ``clock`` (``wall`` or ``cpu``: the process's CPU time)."""
    p = Planner(scene, planner == "taamp", seed, method, clock)
    try:
        return p.solve(timeout_s)
    finally:
        p.close()

"""``tooluse plan --record FILE``: a plan, replayed, and the affordances the planner tested, as a
recording (``tooluse.core.recording``) for ``tooluse view``."""

from __future__ import annotations

from typing import Any

import numpy as np

from tooluse.core.interfaces import GoalShape
from tooluse.core.recording import Recorder

from .replay import replay
from .scenes import Scene
from .search import PlanResult, Planner

#: at most this many affordance axes are drawn (place offers hundreds of anchor poses)
MAX_AXES = 300


def region_shapes(scene: Scene) -> list[GoalShape]:
    """The sink (where the goal object is washed) and the stove (where it must end) as goal regions."""
    out = []
    for r in scene.regions:
        if r.name in ("sink", "stove"):
            z = 0.002
            pts = np.array([[r.lo[0], r.lo[1], z], [r.hi[0], r.lo[1], z], [r.hi[0], r.hi[1], z], [r.lo[0], r.hi[1], z]])
            out.append(GoalShape("region", r.name, points=pts))
    return out


def record_affordances(rec: Recorder, planner: Planner) -> int:
    """Draw each tested axis of the planner's affordance cache: the thing's path along it, feasible
    stretches as ``sampled`` (green), the rest as ``rejected`` (red); a place axis (a goal pose of its
    own) as a short upright tick. Returns the number of axes drawn."""
    n = 0
    scale = planner.scene.s
    tested = [(key, res, i, ax) for key, (res, _blocked) in planner.cache.items() for i, ax in enumerate(res.axes)]
    tested.sort(key=lambda x: x[3].goal_at_anchor)  # the paths (push, pull, pick) before place's many anchors
    for (action, thing, target, _ctx), res, i, ax in tested:
        if n >= MAX_AXES:
            return n
        feasible = res.intervals[i] if i < len(res.intervals) else []
        name = f"affordance/{action} {thing}" + (f" to {target}" if target else "") + f"/{i}"
        if ax.goal_at_anchor:
            p0 = ax.T_anchor[:3, 3]
            rec.line(name, "sampled" if feasible else "rejected", [p0, p0 + [0.0, 0.0, 0.03 * scale]])
        else:
            g = ax.grid(scale)
            pts = np.array([ax.pose(t)[:3, 3] for t in g]) + [0.0, 0.0, 0.003]
            ok = np.array([any(a - 1e-9 <= t <= b + 1e-9 for a, b in feasible) for t in g])
            k = 0
            while k < len(g):  # runs of equal feasibility, each its own polyline
                j = k
                while j + 1 < len(g) and ok[j + 1] == ok[k]:
                    j += 1
                rec.line(name, "sampled" if ok[k] else "rejected", pts[k:j + 2] if j + 1 < len(g) else pts[k:j + 1])
                k = j + 1
        n += 1
    return n


def plan_and_record(scene: Scene, planner: str, timeout_s: float, seed: int, path: str) -> PlanResult:
    """Plan ``scene`` with ``planner`` (``taamp``/``tamp``), replay a solved plan into a recording with the
    goal regions and the tested affordances and its figures, and write it to ``path``."""
    p = Planner(scene, planner == "taamp", seed)
    try:
        result = p.solve(timeout_s)
        record_result(p, planner, seed, result, path)
    finally:
        p.close()
    return result


def record_result(p: Planner, planner: str, seed: int, result: PlanResult, path: str) -> None:
    """Write the recording of ``result`` (what planner ``p``, still open, answered) to ``path``: the
    affordances in ``p``'s cache, a solved plan replayed in a fresh world (the replay that judges it)
    and the figures. The portfolio's racing processes call this each for their own answer."""
    scene = p.scene
    rec = Recorder("plan", f"{planner} plan of {scene.name}, seed {seed}", rate_hz=None, contacts=False)
    drawn = record_affordances(rec, p)
    rep: Any = None
    if result.status == "solved":
        rep = replay(scene, result.steps, recorder=rec)
    else:
        from .world import SceneWorld

        sw = SceneWorld(scene)
        try:
            rec.sample(sw.world, 0.0, "no plan", force=True)
        finally:
            sw.close()
    rec.goal(region_shapes(scene))
    rec.figures.update({"planner": planner, "scene": scene.name, "status": result.status,
                        "time_s": round(result.time_s, 3), "steps": len(result.steps),
                        "plan": "; ".join(f"{a['action']}({', '.join(a['args'])})" for a in result.plan_json()),
                        "reason": result.reason or "", "affordance_axes_drawn": drawn,
                        **{k: v for k, v in result.stats.items() if isinstance(v, (int, float))}})
    if rep is not None:
        rec.figures.update({"replay_ok": rep.ok, "replay_reason": rep.reason or "", "waypoints": rep.waypoints})
    rec.save(path)

"""Mutation check: every task run with its skill broken on purpose, each broken skill must score clearly worse.

For each trial (the same configurations and grasps as ``tooluse eval``, method condition) the method
plans as usual; then its tool trajectory is broken and executed instead (the robot's IK follows the
broken poses; a broken path the robot cannot reach counts as unreachable, i.e. failed):

* ``+5 mm`` / ``+5 cm``: every pose moved by 5 mm / 5 cm along one horizontal direction drawn per trial;
* ``turned 90`` / ``turned 180``: every pose turned about the tool's long axis (the longest side of its
  model's bounding box, through the box's centre), so another side of the tool meets the object
  (a flat knife, a spine-first knife, a hammer's side or back); skipped (``sym``) when that turn maps
  the tool's model onto itself (:func:`tooluse.core.evaluation.symmetries`);
* ``frozen``: the arm stays at the trajectory's first joints for the whole run;
* ``past tolerance``: every pose moved by the task's tolerance (:data:`TOLERANCE_M`, from its geometry)
  plus 1 cm, for the tasks whose tolerance exceeds 5 mm (knock, scoop, stir): there ``+5 mm`` is no wrong
  method (marked ``~``, not counted) and this shift must score clearly worse instead. A mutation a task
  is indifferent to (:data:`INDIFFERENT`, with the measurement) is shown ``n/a``.

A broken skill is *clearly worse* when its success rate is at least 50 points below the intact
skill's, or its mean value is worse than the intact one's by more than 50 % of it (a 5 mm shift a
task's criterion tolerates can still score clearly worse). Prints a
Markdown table (mean (successes/trials) per task and mutation, ``!`` marking a mutation that is not
clearly worse). Usage::

    python benchmarks/bench_mutations.py [--task T|a,b|all] [--robot ur5e] [--trials 5] [--seed 0] [--realism ideal]

Exit 1 when some applicable mutation is not clearly worse (the table says which).
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Any

import numpy as np

from tooluse.core import se3
from tooluse.core.errors import TaskFailed
from tooluse.core.evaluation import plan_method, run_trajectory, symmetries, trial_rng
from tooluse.core.evaluation.realism import realism_profile, teach
from tooluse.core.interfaces import TrialResult
from tooluse.core.plugins import get_plugin_manager
from tooluse.core.robot import execute_trajectory
from tooluse.core.tristar import learn_skill

MUTATIONS = ("intact", "+5 mm", "+5 cm", "turned 90", "turned 180", "frozen", "past tolerance")

#: how far (m) every pose of a task may move and the task still be done, from its geometry; a shift
#: within it is no wrong method (``~`` in the table), one past it (``past tolerance``: the tolerance
#: + 1 cm) must score clearly worse. Measured (UR5e, seed 0, 3 trials each, 2F-85): knock strikes at
#: +2 and +3 cm (3/3), not at +4 cm (0/3); scoop 2/3 at +2 cm, 0/3 at +3 cm; stir 0/3 from +1 cm
#: (mixing index 0.55-0.57; intact 0.68-0.90). Tasks not listed tolerate less than 5 mm.
TOLERANCE_M = {
    "knock": 0.0325,  # the 2.5 cm face still lands on the 2 cm-radius top until its centre is 2 + 1.25 cm off
    "scoop": 0.02,  # the 4 x 3 cm toy stays on the 9 x 7 cm floor until 2 cm across (2.5 cm along)
    "stir": 0.01,  # the 3 cm blade, radial on the 3 cm circle, ends 1 cm from the 5.5 cm bowl's wall
}
#: mutations a task is indifferent to (not a wrong method for it), with the measurement that says so
INDIFFERENT = {
    ("stir", "turned 90"): "the spatula stirs edge-first as well as face-first (a 4 mm blade through 1 cm beads): "
                           "mixing index 0.80-0.87 turned, 0.68-0.90 intact (seed 0, 3 trials); a stirrer's "
                           "facing is no part of stirring, unlike a knife's, hammer's or scoop's",
}


def long_axis_turn(tool_mesh: Any, deg: float) -> np.ndarray | None:
    """``T_tool_tool`` (4, 4): a turn by ``deg`` about the long axis of ``tool_mesh``'s bounding box
    through its centre; None when the model is unknown or the turn is one of its symmetries."""
    if tool_mesh is None:
        return None
    lo, hi = np.asarray(tool_mesh.bounds, dtype=float)
    axis = np.eye(3)[int(np.argmax(hi - lo))]
    c = (lo + hi) / 2
    R = se3.so3_exp(axis * np.deg2rad(deg))
    T = se3.transform_from(R, c - R @ c)
    for S in symmetries(tool_mesh)[1:]:
        if np.allclose(S, T, atol=1e-6):
            return None
    return T


def shift_m(mutation: str) -> float:
    """The shift (m) of a ``+N mm`` / ``+N cm`` mutation."""
    num, unit = mutation[1:].split()
    return float(num) * {"mm": 0.001, "cm": 0.01}[unit]


def broken_poses(mutation: str, poses: np.ndarray, rng: np.random.Generator, tool_mesh: Any) -> np.ndarray | None:
    """The method's tool poses (N, 4, 4) broken by ``mutation``; None when it does not apply."""
    if mutation.startswith("+"):
        d = shift_m(mutation)
        a = rng.uniform(0, 2 * np.pi)
        shift = se3.transform_from(p=[d * np.cos(a), d * np.sin(a), 0.0])
        return np.array([shift @ T for T in poses])
    if mutation.startswith("turned"):
        T_turn = long_axis_turn(tool_mesh, float(mutation.split()[1]))
        return None if T_turn is None else np.array([T @ T_turn for T in poses])
    return poses


def run_trial(task: Any, robot: Any, skill: Any, i: int, seed: int, mutation: str, tool_mesh: Any) -> TrialResult | None:
    """Trial ``i`` with the skill broken by ``mutation`` (None: the mutation does not apply)."""
    if mutation == "past tolerance":
        if task.name not in TOLERANCE_M:
            return None
        mutation = f"+{(TOLERANCE_M[task.name] + 0.01) * 1000:.0f} mm"
    rng = trial_rng(seed, task.name, i)
    cfg = task.sample_config(rng, robot.workspace)
    grasps = task.grasps()
    grasp = grasps[i % len(grasps)]
    mrng = np.random.default_rng([seed, i, 4242])
    try:
        joints, labels, commanded, rep, _ = plan_method(skill, robot, cfg, grasp)
        if mutation == "frozen":
            joints = [joints[0]] * len(joints)
        elif mutation != "intact":
            poses = broken_poses(mutation, np.asarray(commanded), mrng, tool_mesh)
            if poses is None:
                return None
            rep = execute_trajectory(robot, list(poses), list(labels), grasp)
            if rep.aborted:
                raise TaskFailed(rep.reason or "broken path not executable")
            joints = rep.joints
            labels = [lb for lb, e in zip(labels, rep.executed) if e]
            commanded = poses[rep.executed]
        return run_trajectory(task, robot, cfg, grasp, joints, labels, commanded, rep, "method")
    except TaskFailed:
        return TrialResult(float("nan"), False, False)


def summarise(results: list[TrialResult]) -> dict[str, Any]:
    """Mean over reachable trials, successes, trials."""
    vals = [r.value for r in results if r.reachable and np.isfinite(r.value)]
    return {"mean": float(np.mean(vals)) if vals else None, "successes": sum(r.success for r in results),
            "trials": len(results), "rate": sum(r.success for r in results) / max(1, len(results))}


def clearly_worse(intact: dict[str, Any], broken: dict[str, Any], higher_is_better: bool) -> bool:
    """The module docstring's criterion."""
    if broken["rate"] <= intact["rate"] - 0.5:
        return True
    if intact["mean"] is None:
        return False
    if broken["mean"] is None:
        return True
    worse = intact["mean"] - broken["mean"] if higher_is_better else broken["mean"] - intact["mean"]
    return worse > 0.5 * abs(intact["mean"])


def main() -> int:
    """Run the mutations, print the table, return the exit code."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--task", default="all")
    ap.add_argument("--robot", default="ur5e")
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--mutations", default=",".join(MUTATIONS), help="comma-separated; shifts as '+N mm' or '+N cm'")
    ap.add_argument("--realism", default="ideal", help="ideal or paper (paper: the teaching noise only; trials use true poses)")
    a = ap.parse_args()
    pm = get_plugin_manager()
    tasks = pm.objects("tasks")
    names = sorted(tasks) if a.task == "all" else a.task.split(",")
    robot = pm.objects("robots")[a.robot].create()
    prof = realism_profile(a.realism)
    t0 = time.perf_counter()
    muts = ["intact"] + [x for x in a.mutations.split(",") if x != "intact"]
    lines = [f"| task | metric | {' | '.join(muts)} |", "|---|---|" + "---|" * len(muts)]
    bad, notes = [], []
    for name in names:
        task = tasks[name]
        skill = learn_skill(teach(task.demonstrate(20, a.seed), prof, a.seed))
        tm = getattr(task, "tool_mesh", None)
        tool_mesh = tm() if callable(tm) else None
        cells, intact = [], None
        for m in muts:
            if (name, m) in INDIFFERENT:
                cells.append("n/a (indifferent)")
                notes.append(f"{name} {m}: {INDIFFERENT[(name, m)]}")
                continue
            res = [run_trial(task, robot, skill, i, a.seed, m, tool_mesh) for i in range(a.trials)]
            if any(r is None for r in res):
                cells.append("-" if m == "past tolerance" else "sym")
                continue
            s = summarise(res)
            mean = f"{s['mean']:.3g}" if s["mean"] is not None else "unreachable"
            mark = ""
            if m == "intact":
                intact = s
            elif not clearly_worse(intact, s, task.higher_is_better):
                if m.startswith("+") and shift_m(m) < TOLERANCE_M.get(name, 0.0):
                    mark = " ~"  # within the task's tolerance: judged by "past tolerance" instead
                else:
                    mark = " !"
                    bad.append(f"{name} {m}")
            cells.append(f"{mean} ({s['successes']}/{s['trials']}){mark}")
            print(f"{name} {m}: {cells[-1]} ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
        better = "higher" if task.higher_is_better else "lower"
        lines.append(f"| {name} | {task.metric} ({task.unit}, {better} is better) | {' | '.join(cells)} |")
    print("\n".join(lines))
    print(f"\n{a.trials} trials per cell, seed {a.seed}, robot {a.robot}, realism {a.realism}; "
          f"{time.perf_counter() - t0:.0f} s. '!' = not clearly worse than intact; 'sym' = the turn is a symmetry of the tool.")
    print("'~' = a shift within the task's tolerance (TOLERANCE_M), which the 'past tolerance' column (tolerance + 1 cm) "
          "must fall on instead; '-' = no tolerance stated (the task tolerates less than 5 mm).")
    for n in notes:
        print(f"n/a: {n}")
    if bad:
        print("not clearly worse: " + ", ".join(bad))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())

"""Failures that say why: what the command line adds to a trial runner's results.

* :func:`check_skill_matches` refuses a skill whose task, tool or manipulandum differs from the
  task plugin's, naming the difference (``--force`` runs it anyway, with a warning);
* :func:`failure_reason` gives every failed trial a reason: the runner's own (an unreachable
  trial: what the planner said) or, for a trial that ran but did not succeed, what was measured
  against what the task counts as a success;
* :func:`cell` is a run's table cell: ``mean ± SD (2/3 succeeded)``, or ``0/3 reached: <reason>``
  when no trial was reachable, so a row of failures never reads like a row of successes.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

from ..errors import DocumentError

__all__ = ["cell", "check_skill_matches", "failure_reason", "not_run", "with_reasons"]

#: a reason in a table cell is cut to this many characters (results.json keeps it whole)
CELL_REASON = 38


def _names(task: Any) -> tuple[str | None, str | None]:
    """The task plugin's tool and manipulandum names (its ``tool``/``manipulandum`` references,
    else those of one demonstration)."""
    tool, man = getattr(task, "tool", None), getattr(task, "manipulandum", None)
    if tool is None or man is None:
        try:
            demos = task.demonstrate(1, 0)
            tool, man = tool or demos.tool, man or demos.manipulandum
        except Exception:  # a plugin without demonstrations: nothing to compare
            return None, None
    return getattr(tool, "name", None), getattr(man, "name", None)


def check_skill_matches(skill: Any, task: Any, force: bool = False, warn: Any = None) -> list[str]:
    """The differences between what ``skill`` was learned on and what the task plugin ``task``
    runs (task name, tool, manipulandum). Raises :class:`DocumentError` naming them unless
    ``force``; with ``force`` each is passed to ``warn`` (a callable taking one line) and returned."""
    tool, man = _names(task)
    diffs = []
    if skill.task != task.name:
        diffs.append(f"task {skill.task!r}, not {task.name!r}")
    if tool and skill.tool.name != tool:
        diffs.append(f"tool {skill.tool.name!r}, not {tool!r}")
    if man and skill.manipulandum.name != man:
        diffs.append(f"manipulandum {skill.manipulandum.name!r}, not {man!r}")
    if diffs and not force:
        raise DocumentError(f"--skill was learned with {', '.join(diffs)} of the {task.name!r} task plugin; "
                            "learn it from that plugin's demonstrations, or give --force to run it anyway")
    for d in diffs:
        if warn is not None:
            warn(f"warning: --skill was learned with {d} (--force)")
    return diffs


def failure_reason(trial: dict[str, Any], metric: str, unit: str, higher_is_better: bool) -> str | None:
    """Why trial ``trial`` (one entry of results.json's ``trials``) failed; None for a success."""
    if trial.get("success"):
        return None
    if trial.get("reason"):
        return str(trial["reason"])
    if not trial.get("reachable", True):
        return "unreachable (no reason given by the runner)"
    value = trial.get("value")
    if value is None:
        return f"ran, but no {metric} was measured"
    return f"ran, {metric} {value:.3g} {unit}: not a success by the task's criterion"


def with_reasons(results: dict[str, Any]) -> dict[str, Any]:
    """results.json (``RunResult.to_json()``) with a ``reason`` on every failed trial and the
    count of each reason in ``summary.reasons``."""
    counts: Counter[str] = Counter()
    for t in results.get("trials", []):
        why = failure_reason(t, results.get("metric", "value"), results.get("unit", ""),
                             bool(results.get("higher_is_better")))
        if why is not None:
            t.setdefault("reason", why)
            counts[t["reason"]] += 1
    if counts and isinstance(results.get("summary"), dict):
        results["summary"]["reasons"] = dict(counts.most_common())
    return results


def _short(text: str) -> str:
    text = " ".join(text.split())
    return text if len(text) <= CELL_REASON else text[: CELL_REASON - 1].rstrip() + "…"


def not_run(s: dict[str, Any]) -> str:
    """``, u unreachable, p not perceived`` of a summary (the parts that are not zero)."""
    parts = [f"{s['unreachable']} unreachable"] if s.get("unreachable") else []
    parts += [f"{s['not_perceived']} not perceived"] if s.get("not_perceived") else []
    return "".join(f", {x}" for x in parts)


def cell(run: Any) -> str:
    """The table cell of a run (a ``RunResult``): ``mean ± SD (k/n succeeded[, u unreachable][, p not
    perceived])``, ``0/n perceived: <why>`` when perception failed on every trial, ``0/n reached:
    <the commonest reason>`` when no trial was reachable, and the commonest reason of failure when
    none succeeded."""
    s = run.summary()
    n = s["trials"]
    doc = with_reasons(run.to_json())
    reasons = Counter(t["reason"] for t in doc.get("trials", []) if t.get("reason"))
    top = _short(reasons.most_common(1)[0][0]) if reasons else ""
    if s["mean"] is None:
        if s.get("not_perceived") == n:
            perc = [t["reason"] for t in doc.get("trials", []) if t.get("reason")]
            why = _short(Counter(perc).most_common(1)[0][0].removeprefix("not perceived: ")) if perc else ""
            return f"0/{n} perceived" + (f": {why}" if why else "")
        return f"0/{n} reached" + (f": {top}" if top else "")
    un = not_run(s)
    text = f"{s['mean']:.3g} ± {s['sd']:.2g} ({s['successes']}/{n} succeeded{un})"
    if s["successes"] == 0 and top:
        text += f"; {top}"
    return text


#: a home is usable when its flange points down within this angle (the tasks' tool poses are top-down) ...
HOME_DOWN_DEG = 30.0
#: ... and sits above the table (world z, m)
HOME_MIN_Z_M = 0.02


def ensure_home(robot: Any) -> str | None:
    """Give ``robot`` a usable home when it was given none (its home is the mid-range joints, the
    URDF robot's default) and that one does not point the flange down: IK starts from the home, and
    from such a home the solver picks postures that fail in physics (a UR5e URDF without a home:
    0/3 pushes; with this: 3/3). The new home puts the flange pointing down 0.25 m above the
    centre of the robot's workspace (or, without one, half its reach in front of its base). Returns
    a line saying what was done, None when the home was usable; a line with
    the reason when no such home is found (the home is then kept: trials may still succeed)."""
    import numpy as np

    from ..robot import top_down

    lo_q, hi_q = np.asarray(robot.lower, dtype=float), np.asarray(robot.upper, dtype=float)
    mid = np.where(np.isfinite(lo_q + hi_q), (lo_q + hi_q) / 2, 0.0)
    if not np.allclose(robot.home, np.clip(mid, lo_q, hi_q)):
        return None  # a home was given: the robot's author chose it
    T = robot.fk_world(robot.home)
    if T[2, 2] <= -np.cos(np.deg2rad(HOME_DOWN_DEG)) and T[2, 3] >= HOME_MIN_Z_M:
        return None
    ws = getattr(robot, "workspace", None)
    if ws is not None:
        lo, hi = np.asarray(ws.lower, dtype=float), np.asarray(ws.upper, dtype=float)
        target = np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2] + 0.25])
        where = "its workspace centre"
    else:
        reach = robot.reach()
        base = robot.T_world_base[:3, 3]
        radius = reach[1] if reach is not None else 0.8
        target = base + np.array([0.5 * radius, 0.0, 0.0])
        target[2] = 0.25
        where = "half its reach in front of its base"
    # the solution nearest the joints' mid-range among several seeds: a natural posture, not a contortion
    span = np.where(np.isfinite(hi_q - lo_q), np.minimum(hi_q - lo_q, 2 * np.pi), 2 * np.pi)
    rng = np.random.default_rng(0)
    best = None
    seeds = [robot.home] + [np.clip(mid + rng.uniform(-0.5, 0.5, robot.dof) * span, lo_q, hi_q) for _ in range(12)]
    for yaw in (0.0, np.pi / 2, np.pi, -np.pi / 2):  # any turn about the vertical will do
        for seed in seeds:
            cand = robot.ik_world(top_down(target, yaw), seed)
            if cand.success and (best is None or np.sum((cand.q - mid) ** 2) < np.sum((best.q - mid) ** 2)):
                best = cand
    res = best
    if res is None:
        return (f"warning: {robot.name}'s home does not point the flange down and no such home was found 0.25 m "
                f"above {where}; keeping it (if trials fail, give the robot a home)")
    old = np.round(T[:3, 3], 3).tolist()
    robot.home = np.asarray(res.q, dtype=float)
    return (f"note: {robot.name}'s home put the flange at {old} not pointing down; using a home with the flange "
            f"pointing down 0.25 m above {where} (give the robot a home to choose another)")

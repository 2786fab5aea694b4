"""Task-oriented handovers judged by the receiver: for every tool-task pair of section 6.3 and both
xylophone orientations, on several robots, ours against the typical handover (figure 6.5) and,
with ``--flipped``, ours presented flipped on purpose (no assertions).

    python benchmarks/bench_handover.py [--robots ur5e baxter youbot] [--trials 1] [--flipped]
                                        [--cases stir,screw] [--out DIR]

Per row: the receiver's wrist rotation (deg; turns about the tool's own symmetry axis, found from
its shape, removed; the raw angle in brackets) and translation (cm) from taking the tool to the task's
contact pose, RULA at taking and the worst during the task, and how many trials the task plugin's
own evaluator judged a success; ``-`` where the receiver could not take the tool or reach the task
(the task then fails). ``*`` marks a presentation whose orientation the robot could not reach
exactly. Trials differ by the task configuration's seed (7, 8, ...). A summary per level follows,
then the task evaluator's measurements per case (mean and range over the trials).

The cut's tool alignment is the handover's (``run.CUT_EDGE``, since stop 21 ``thinnest``: of Star 2's kept
hypotheses the one with the sharpest edge along the contact line, ``cut_edge.cut_alignment``, for the shell
spoon its bowl's side rim, placed on its first contact); ``--cut-edge star2`` runs Star 2's own choice (the
best box score: the handover's before stop 21; for the shell spoon its flat handle face) as a figure.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np


def _quiet(fn, *a, **kw):
    saved = os.dup(1)  # pybullet's "argv[0]=" on every connection
    with open(os.devnull, "w") as null:
        sys.stdout.flush()
        os.dup2(null.fileno(), 1)
    try:
        return fn(*a, **kw)
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", nargs="+", default=["ur5e", "baxter", "youbot"])
    ap.add_argument("--trials", type=int, default=1)
    ap.add_argument("--flipped", action="store_true", help="also present ours flipped (bowl-up, blade-up, edge turned)")
    ap.add_argument("--cases", default="", help="comma-separated tasks to keep (default: all)")
    ap.add_argument("--alignment", default="star2", choices=["star2", "stand-in"])
    ap.add_argument("--out", type=Path, default=None, help="folder for the receiver's-view pictures")
    ap.add_argument("--cut-edge", default="thinnest", choices=["thinnest", "star2"],
                    help="the cut's tool alignment: the handover's (the sharpest kept edge), or Star 2's own choice")
    ap.add_argument("--stir-face", default=None, choices=["star2", "face-on", "edge-on"],
                    help="the stir's tool alignment: Star 2's own choice, or of its kept hypotheses the one facing "
                         "most (face-on) or least (edge-on) as the spatula's blade (default: run.STIR_FACE)")
    args = ap.parse_args(argv)
    from tooluse.plugins.tasks.handover import run as handover_run

    handover_run.CUT_EDGE = args.cut_edge
    if args.stir_face is not None:
        handover_run.STIR_FACE = args.stir_face

    from tooluse.plugins.tasks.handover.cases import CONFIG_SEED, TEST_SET
    from tooluse.plugins.tasks.handover.run import flipped_condition, run_handover, summary

    keep = {c for c in args.cases.split(",") if c}
    conds = ["ours", "baseline"] + (["ours-flipped"] if args.flipped else [])
    rows = ["| robot | level | tool / task | condition | wrist rot. (deg) | wrist transl. (cm) | RULA take | RULA task "
            "| task success | s | why it failed (first trial) |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    agg: dict[tuple[str, str, str], list[dict]] = {}
    per_case: dict[tuple[str, str, str], list[dict]] = {}
    t_all = time.perf_counter()
    for robot in args.robots:
        for case in TEST_SET:
            if keep and case.task not in keep:
                continue
            per: dict[str, list[dict]] = {c: [] for c in conds}
            exact: dict[str, bool] = {}
            t0 = time.perf_counter()
            for k in range(args.trials):
                try:
                    plan = _quiet(run_handover, case.task, case.tool, robot, xylophone=case.xylophone,
                                  out_dir=args.out if k == 0 else None, method=args.alignment, seed=CONFIG_SEED + k)
                    extra = (_quiet(flipped_condition, plan, plan.ours),) if args.flipped else ()
                except Exception as exc:  # report, go on
                    rows.append(f"| {robot} | {case.level} | {case.label} | all | failed: {exc} | | | | | | |")
                    break
                s = summary(plan, extra)
                for c, cond in zip(["ours", "baseline"] + (["ours-flipped"] if args.flipped else []),
                                   (plan.ours, plan.baseline) + extra):
                    if cond.receiver is not None:
                        s[c]["details"] = {k_: v_ for k_, v_ in cond.receiver.details.items() if isinstance(v_, float)}
                exact = {"ours": plan.ours.presentation.exact, "baseline": plan.baseline.presentation.exact,
                         "ours-flipped": plan.ours.presentation.exact}
                for c in conds:
                    per[c].append(s[c])
            dt = time.perf_counter() - t0
            for c in conds:
                v = per[c]
                if not v:
                    continue
                agg.setdefault((robot, case.level, c), []).extend(v)
                per_case[(robot, case.label, c)] = v

                def mean(key: str, scale: float = 1.0, fmt: str = ".1f") -> str:
                    xs = [d[key] for d in v if d.get(key) is not None]
                    return "-" if not xs else format(scale * float(np.mean(xs)), fmt)

                star = "" if exact.get(c, True) else "*"
                ok = sum(bool(d["task_success"]) for d in v)
                why = next((d["reason"] for d in v if not d["task_success"]), "")
                if not why and ok < len(v):
                    why = "the task plugin's evaluator: " + ", ".join(
                        f"{key} {val:.2f}" for key, val in [kv for kv in next(d for d in v if not d["task_success"]).get(
                            "details", {}).items() if kv[0] != "wrist_rotation_raw_deg"][:3])
                why = why.replace("|", "/")[:140]
                rows.append(f"| {robot} | {case.level} | {case.label} | {c}{star} | {mean('wrist_rotation_deg')} "
                            f"({mean('wrist_rotation_raw_deg')}) | "
                            f"{mean('wrist_translation_m', 100.0)} | {mean('rula_take')} | {mean('rula_task')} | "
                            f"{ok}/{len(v)} | {dt:.0f} | {why} |")
                print(rows[-1], file=sys.stderr, flush=True)
    print(f"Tool alignment: {args.alignment} (cut: {args.cut_edge}; stir: {handover_run.STIR_FACE}); {args.trials} "
          f"trial(s) per case (configuration seeds {CONFIG_SEED}..{CONFIG_SEED + args.trials - 1})\n")
    print("\n".join(rows))
    print("\nSummary per robot and level (means over cases and trials; success over all trials):\n")
    print("| robot | level | condition | wrist rot. (deg) | wrist transl. (cm) | RULA take | RULA task | task success |")
    print("|---|---|---|---|---|---|---|---|")
    for (robot, level, c), v in sorted(agg.items()):
        def m(key: str, scale: float = 1.0) -> str:
            xs = [d[key] for d in v if d.get(key) is not None]
            return "-" if not xs else f"{scale * np.mean(xs):.1f}"
        ok = sum(bool(d["task_success"]) for d in v)
        print(f"| {robot} | {level} | {c} | {m('wrist_rotation_deg')} ({m('wrist_rotation_raw_deg')}) | "
              f"{m('wrist_translation_m', 100.0)} | "
              f"{m('rula_take')} | {m('rula_task')} | {ok}/{len(v)} ({100.0 * ok / len(v):.0f} %) |")
    print("\nThe task evaluator's measurements per case (mean [min, max] over the trials that ran the task):\n")
    for (robot, label, c), v in per_case.items():
        keys = sorted({k_ for d in v for k_ in d.get("details", {}) if k_ != "wrist_rotation_raw_deg"})
        parts = []
        for k_ in keys:
            xs = np.array([d["details"][k_] for d in v if k_ in d.get("details", {})])
            parts.append(f"{k_} {xs.mean():.2f} [{xs.min():.2f}, {xs.max():.2f}]")
        print(f"- {robot} {label} {c}: " + ("; ".join(parts) or "none"))
    print(f"\ntotal {time.perf_counter() - t_all:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

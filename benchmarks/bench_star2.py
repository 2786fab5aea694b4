"""Star 2 figures: alignment time per pair, partial-view vs full-model alignment, substitute trials.

Run: ``python benchmarks/bench_star2.py [--tasks knock,stir,push,scoop,cut] [--trials 10] [--seed 0]
[--skip-eval] [--out star2-bench]``. Prints the figures (and writes results.json and one alignment
picture per pair under ``--out``); no assertions.

* **time**: median over the 15 pairs of :func:`~tooluse.core.substitution.align.align` (steps
  1-3, the tool's and the manipulandum's), and separately of preparing a cloud (sampling and
  the SDF segmentation sweep, once per object) and of the whole ``substitute_skill``.
* **partial**: each substitute tool seen by one simulated depth camera (``depth_view``), aligned
  from that cloud alone, compared with the full-model alignment: the angle between the two
  rotations and how far apart they put the source's contact centre on the substitute (mm).
* **eval**: per pair, ``--trials`` trials on UR5e of the method (the substitute skill) and of
  the baseline (a random contact area and contact pose on the substitutes), seed fixed.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np
from figures import record

from tooluse.core import se3
from tooluse.core.substitution.align import Cloud, align
from tooluse.core.substitution.evaluate import baseline_skill, evaluate_substitute
from tooluse.core.substitution.partial import depth_view
from tooluse.core.substitution.plot import plot_alignment
from tooluse.core.substitution.skill import substitute_skill
from tooluse.core.tristar import learn_skill
from tooluse.plugins.tasks.substitutes import make_task, source_meshes, substitutes


def _fmt(run) -> str:
    s = run.summary()
    if s["mean"] is None:
        return f"unreachable ({s['unreachable']}/{s['trials']})"
    return f"{s['mean']:7.3g} ± {s['sd']:<6.2g} ({s['successes']}/{s['trials']})"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", default="knock,stir,push,scoop,cut")
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip-eval", action="store_true")
    ap.add_argument("--out", type=Path, default=Path("star2-bench"))
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    from tooluse.plugins.robots import ur5e

    robot = ur5e.create()
    align_ms, prep_ms, total_s, partial_rows, eval_rows, results = [], [], [], [], [], []
    for task in args.tasks.split(","):
        st_mesh, sm_mesh = source_meshes(task)
        pairs = substitutes(task)
        demo_task = make_task(task, *pairs[0]).task
        skill = learn_skill(demo_task.demonstrate(20, args.seed))
        for k, (tool, man) in enumerate(pairs):
            t0 = time.perf_counter()
            res = substitute_skill(skill, st_mesh, tool.mesh(), sm_mesh, man.mesh(), tool.name, man.name, seed=args.seed)
            total_s.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            Cloud.from_mesh(tool.mesh(), seed=args.seed)
            prep_ms.append((time.perf_counter() - t0) * 1000)
            t0 = time.perf_counter()
            align(res.clouds["src_tool"], res.clouds["sub_tool"], res.src_tool_contact, seed=args.seed)
            align_ms.append((time.perf_counter() - t0) * 1000)
            if res.manipulandum is not None:
                align_ms[-1] += res.manipulandum.time_s * 1000
            plot_alignment(res, args.out / f"align_{task}_{k}.png", f"{task}: {tool.name} + {man.name}")
            # one depth view of the substitute tool, aligned from that partial cloud alone
            pts, eye = depth_view(tool.mesh(), seed=args.seed)
            part = substitute_skill(skill, st_mesh, Cloud.from_points(pts, viewpoint=eye), sm_mesh, man.mesh(),
                                    tool.name, man.name, seed=args.seed)
            A, B = res.T_srctool_subtool, part.T_srctool_subtool
            c_src = res.clouds["src_tool"].points[res.src_tool_contact].mean(axis=0)
            d_mm = float(np.linalg.norm((se3.inv(A) @ np.append(c_src, 1))[:3] - (se3.inv(B) @ np.append(c_src, 1))[:3]) * 1000)
            rot_deg = float(np.degrees(se3.rotation_angle(A[:3, :3].T @ B[:3, :3])))
            partial_rows.append((task, tool.name, len(pts), rot_deg, d_mm))
            row = {"task": task, "tool": tool.name, "manipulandum": man.name, "tool_step": res.tool.step,
                   "functional_scale": res.functional_scale, "partial_points": len(pts),
                   "partial_rotation_deg": rot_deg, "partial_contact_mm": d_mm}
            if not args.skip_eval:
                wt = make_task(task, tool, man)
                for cond in ("method", "baseline"):
                    run = evaluate_substitute(wt, robot, res.skill, args.trials, args.seed, cond,
                                              baseline=lambda rng, r=res: baseline_skill(r, rng))
                    row[cond] = run.to_json()["summary"]
                    row[cond + "_values"] = [t.result.value if t.result.reachable else None for t in run.trials]
                    eval_rows.append((task, f"{tool.name} + {man.name}", cond, run.metric, run.unit, _fmt(run)))
                    print(f"  {task:6s} {tool.name + ' + ' + man.name:34s} {cond:8s} {_fmt(run)}", flush=True)
            results.append(row)
    print(f"\nalignment (steps 1-3, tool + manipulandum), median of {len(align_ms)} pairs: "
          f"{statistics.median(align_ms):.0f} ms (max {max(align_ms):.0f} ms)")
    print(f"cloud preparation (sampling + SDF segmentation sweep, per object), median: {statistics.median(prep_ms):.0f} ms")
    print(f"whole substitute_skill (4 clouds, contacts, 2 alignments), median: {statistics.median(total_s):.2f} s")
    print("\npartial view (one simulated depth camera) vs full model, substitute tools:")
    print(f"{'task':6s} {'tool':20s} {'points':>6s} {'rotation deg':>12s} {'contact mm':>10s}")
    for t, n, pts, r, d in partial_rows:
        print(f"{t:6s} {n:20s} {pts:6d} {r:12.1f} {d:10.1f}")
    rots, ds = [r[3] for r in partial_rows], [r[4] for r in partial_rows]
    print(f"median: rotation {statistics.median(rots):.1f} deg, contact {statistics.median(ds):.1f} mm")
    if eval_rows:
        print(f"\nsubstitute trials on UR5e, {args.trials} per pair and condition, seed {args.seed}: mean ± SD (successes/trials)")
        for r in eval_rows:
            print(f"{r[0]:6s} {r[1]:34s} {r[2]:8s} {r[3]} ({r[4]}): {r[5]}")
    record("bench_star2", "alignment per pair (tool + manipulandum), median", statistics.median(align_ms), "ms",
           "whole substitute_skill (its anchor: the call it is part of)", 1000 * statistics.median(total_s))
    record("bench_star2", "partial-view alignment: contact centre off the full model's, median", statistics.median(ds),
           "mm", "full-model alignment (0 by definition)", None, f"rotation {statistics.median(rots):.1f} deg")
    for cond in ("method",) if eval_rows else ():
        ok = {c: [r for r in results if c in r] for c in ("method", "baseline")}
        succ = {c: sum(r[c]["successes"] for r in v) for c, v in ok.items()}
        n = sum(r["method"]["trials"] for r in ok["method"])
        record("bench_star2", f"substitute trials succeeded ({n} per condition)", succ["method"], "trials",
               "section 3.3.2's random-contact baseline", succ["baseline"])
    (args.out / "results.json").write_text(json.dumps(results, indent=1, default=float) + "\n")
    print(f"\nresults and pictures -> {args.out}")


if __name__ == "__main__":
    main()

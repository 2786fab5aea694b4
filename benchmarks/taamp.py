"""Benchmark of TAAMP against TAMP (and the portfolio) on the eight kitchen scenes: Table 4.2.

``python benchmarks/taamp.py [--trials 30] [--timeout 600] [--robot iiwa] [--scenes a,b]
[--planners taamp,tamp,portfolio] [--layout compact|original] [--clock wall|cpu] [--json] [--ray ADDRESS]`` prints mean +- SD planning time and success rate per
scene and planner (success on an infeasible scene is deciding it is infeasible; a timeout counts
as the timeout), then the ratios set beside the paper's: TAMP / TAAMP, and the portfolio over the
faster of the two. Times are from the start of the search (world loaded, skills learned) to the
answer, as the paper's are; each trial's seed is its number. ``--ray ADDRESS``: every trial is a
one-CPU task on that Ray cluster (the same seeds, so the same statuses; each time is still the
planner's own clock in its own process). ``--layout original``: the published TAAMP's scenes
(:mod:`tooluse.plugins.planners.original`; by default the eight built there). ``--clock cpu``: the
timeout and the times are the search's own CPU seconds, not wall-clock ones (on a loaded machine a
wall-clock limit decides outcomes by the load; not for the portfolio, which runs two processes).
No assertions.
"""

from __future__ import annotations

import argparse
import json
import statistics as stats

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from figures import record  # noqa: E402

from tooluse.plugins.planners._planner import PortfolioPlanner
from tooluse.plugins.planners.original import ORIGINAL_SCENES
from tooluse.plugins.planners.scenes import SCENES, make_scene
from tooluse.plugins.planners.search import run

#: Table 4.2 of the paper: (TAAMP s, TAMP s, TAMP success %); 600 s is its timeout
PAPER = {"unconstrained": (4.15, 1.66, 100), "unconstrained-tool": (7.02, 14.91, 100),
         "constrained1": (30.82, 493.60, 30), "constrained1-tool": (16.83, 444.65, 43),
         "constrained2": (68.42, 600.0, 0), "constrained2-tool": (67.26, 600.0, 0),
         "infeasible": (0.28, 600.0, 0), "infeasible-tool": (0.28, 600.0, 0)}


#: the published TAAMP on PDDLStream run on this machine beside ``tooluse plan`` (issue 19's text: median s
#: over solved runs, planners' own clocks); constrained1-tool and constrained2-tool: no plan in 600 s
ORIGINAL = {"unconstrained": 2.91, "unconstrained-tool": 7.12, "constrained1": 5.29, "constrained2": 10.8,
            "infeasible": 0.13, "infeasible-tool": 2.85, "constrained1-tool": None, "constrained2-tool": None}


def trial(scene: str, planner: str, robot: str, timeout_s: float, seed: int, layout: str = "compact",
          clock: str = "wall") -> tuple[str, float, float | None]:
    """One run: (status, time in s of ``clock`` capped at the timeout, the search's CPU s or None for
    the portfolio)."""
    if planner == "portfolio":
        out = PortfolioPlanner().plan(scene, timeout_s, seed, robot, layout=layout)
        return out["status"], min(out["time_s"], timeout_s), None
    r = run(make_scene(scene, robot, layout), planner, timeout_s, seed=seed, clock=clock)
    return r.status, min(r.time_s, timeout_s), r.stats.get("cpu_s")


def main() -> None:
    """Run the benchmark and print the table (and one JSON line per trial with --json)."""
    ap = argparse.ArgumentParser()
    ap.add_argument("--trials", type=int, default=30)
    ap.add_argument("--timeout", type=float, default=600.0)
    ap.add_argument("--robot", default="iiwa")
    ap.add_argument("--scenes", default=None, help="default: every scene the layout builds")
    ap.add_argument("--layout", default="compact", choices=("compact", "original"))
    ap.add_argument("--planners", default="taamp,tamp")
    ap.add_argument("--clock", default="wall", choices=("wall", "cpu"), help="what the timeout and the times count")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--ray", default=None, help="run the trials on the Ray cluster at this address")
    a = ap.parse_args()
    planners = a.planners.split(",")
    a.scenes = a.scenes or ",".join(ORIGINAL_SCENES if a.layout == "original" else SCENES)
    if a.clock == "cpu" and "portfolio" in planners:
        ap.error("--clock cpu: not for the portfolio (two processes)")
    tag = ("" if a.layout == "compact" else " (original layout)") + ("" if a.clock == "wall" else " (CPU clock)")
    calls = [(sc, pl, a.robot, a.timeout, k, a.layout, a.clock) for sc in a.scenes.split(",") for pl in planners for k in range(a.trials)]
    if a.ray:
        from tooluse.core.evaluation.parallel import ray_map

        done = dict(zip(calls, ray_map(trial, calls, a.ray)))
    else:
        done = {}
    means: dict[tuple[str, str], float] = {}
    print(f"{'scene':18s} {'planner':9s} {'time s (M +- SD)':>18s} {'success':>8s}   paper TAAMP / TAMP s", flush=True)
    for sc in a.scenes.split(","):
        want = "infeasible" if sc.startswith("infeasible") else "solved"
        for pl in planners:
            times, ok, statuses, cpus = [], 0, [], []
            for k in range(a.trials):
                c = (sc, pl, a.robot, a.timeout, k, a.layout, a.clock)
                status, t, cpu = done[c] if c in done else trial(*c)
                times.append(t)
                cpus.append(cpu)
                statuses.append(status)
                ok += status == want
                if a.json:
                    print(json.dumps({"scene": sc, "planner": pl, "layout": a.layout, "clock": a.clock, "seed": k, "status": status,
                                      "time_s": round(t, 3), "cpu_s": cpu}), flush=True)
            means[sc, pl] = stats.mean(times)
            solved = [t for t, s in zip(times, statuses) if s == want]
            if pl == "taamp":
                med = stats.median(solved) if solved else a.timeout
                record("taamp", f"TAAMP {sc}{tag} median s over solved ({ok}/{a.trials})", med, "s",
                       "the original TAAMP (PDDLStream) on this machine, issue 19", ORIGINAL.get(sc))
                record("taamp", f"TAAMP {sc}{tag} mean s", means[sc, pl], "s", "the paper's TAAMP, Table 4.2", PAPER[sc][0])
            sd = stats.stdev(times) if len(times) > 1 else 0.0
            med_s = f"{stats.median(solved):7.2f}" if solved else f"{'-':>7s}"
            cpu_ok = [c for c, st in zip(cpus, statuses) if st == want and c is not None]
            med_s += f" (CPU {stats.median(cpu_ok):.2f})" if cpu_ok else ""
            orig = ORIGINAL.get(sc)
            print(f"{sc:18s} {pl:9s} {means[sc, pl]:8.2f} +- {sd:6.2f} {100 * ok / a.trials:7.0f}%   "
                  f"{PAPER[sc][0]:.2f} / {PAPER[sc][1]:.2f} ({PAPER[sc][2]}%)   solved {ok}/{a.trials}, median {med_s} s"
                  f" (original TAAMP {orig if orig is not None else 'no plan in 600'} s)", flush=True)
    print(f"\n{'scene':18s} {'TAMP/TAAMP':>10s} {'paper':>7s} {'portfolio/faster':>17s}")
    for sc in a.scenes.split(","):
        r = f"{means[sc, 'tamp'] / means[sc, 'taamp']:10.1f}" if {"tamp", "taamp"} <= set(planners) else f"{'-':>10s}"
        pf = (f"{means[sc, 'portfolio'] / min(means[sc, 'taamp'], means[sc, 'tamp']):17.2f}"
              if {"tamp", "taamp", "portfolio"} <= set(planners) else f"{'-':>17s}")
        print(f"{sc:18s} {r} {PAPER[sc][1] / PAPER[sc][0]:7.1f} {pf}")
        if {"tamp", "taamp"} <= set(planners):
            record("taamp", f"TAAMP {sc}{tag} mean s", means[sc, "taamp"], "s", "the project's TAMP (timeouts count as the timeout)",
                   means[sc, "tamp"])


if __name__ == "__main__":
    main()

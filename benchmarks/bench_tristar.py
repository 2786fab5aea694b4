"""Star 1 timings: learning from 20 demonstrations and applying, for push, screw, stir and write,
each beside the per-demonstration, per-candidate reference (tests/tristar_reference, the code before
it was vectorised) in the same run, the two interleaved call by call. BLAS runs single-threaded
(threadpoolctl), as in bench_robots.py; no assertions.

Each call is timed twice over: CPU time (``time.process_time``, what the < 5 ms aim is read in on a
shared machine) and wall time (``time.perf_counter``). Per case it prints the CPU median, its
quartiles and minimum, the wall median, and the reference's CPU and wall medians with the ratios.
The CPU medians go to the run_all table. To time another checkout's code against the same
reference, put its package first on the path (``PYTHONPATH=/copy/with/tooluse``; see
docs/status/i19.md, session 6).

Run: ``python benchmarks/bench_tristar.py [--repeat N] [--seed S] [--tasks push,screw] [--json PATH]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

from threadpoolctl import threadpool_limits

from figures import record
from tooluse.core.synthetic import make_config, make_task
from tooluse.core.tristar import apply_skill, learn_skill

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
from tristar_reference import apply as ref_apply  # noqa: E402
from tristar_reference import learn as ref_learn  # noqa: E402

SCRIPT = "bench_tristar"
#: the configuration each task is applied to (stir: one circle, 360 contact candidates)
PARAMS = {"push": {}, "screw": {"turns": 6.0}, "stir": {"circles": 1}, "write": {"scale": 1.5, "rotation_deg": 30.0}}


def timings_ms(fns: dict, repeat: int) -> dict[str, dict[str, float]]:
    """CPU and wall milliseconds of each function, the functions called in turn ``repeat`` times
    (after one untimed warm-up call each): median, quartiles and minimum of the CPU times, median
    of the wall times."""
    cpu: dict[str, list[float]] = {k: [] for k in fns}
    wall: dict[str, list[float]] = {k: [] for k in fns}
    for fn in fns.values():
        fn()
    for _ in range(repeat):
        for k, fn in fns.items():
            c0, w0 = time.process_time(), time.perf_counter()
            fn()
            w1, c1 = time.perf_counter(), time.process_time()
            cpu[k].append((c1 - c0) * 1000)
            wall[k].append((w1 - w0) * 1000)
    out = {}
    for k in fns:
        q = statistics.quantiles(cpu[k], n=4) if len(cpu[k]) > 1 else [cpu[k][0]] * 3
        out[k] = {"cpu": statistics.median(cpu[k]), "q1": q[0], "q3": q[2], "min": min(cpu[k]),
                  "wall": statistics.median(wall[k])}
    return out


HEAD = (f"{'case (20 demonstrations)':30s} {'CPU ms':>7s} {'(q1-q3)':>13s} {'min':>6s} {'wall':>7s} | "
        f"{'ref CPU':>8s} {'ref wall':>8s} | {'CPU ratio':>9s} {'wall ratio':>10s}")


def line(label: str, m: dict) -> str:
    a, b = m["new"], m.get("ref")
    head = f"{label:30s} {a['cpu']:7.2f} ({a['q1']:5.2f}-{a['q3']:5.2f}) {a['min']:6.2f} {a['wall']:7.2f} | "
    if b is None:
        return head + f"{'-':>8s} {'-':>8s} | {'-':>9s} {'-':>10s}"
    return head + f"{b['cpu']:8.2f} {b['wall']:8.2f} | {a['cpu'] / b['cpu']:9.3f} {a['wall'] / b['wall']:10.3f}"


def dump(args: argparse.Namespace, case: str, m: dict) -> None:
    if args.json:
        with open(args.json, "a", encoding="utf-8") as f:
            f.write(json.dumps({"case": case, "seed": args.seed, **m}) + "\n")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=21)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--tasks", default=",".join(PARAMS), help="comma-separated subset of " + ",".join(PARAMS))
    ap.add_argument("--json", metavar="PATH", help="also append each case's timings to PATH as one JSON line")
    ap.add_argument("--no-reference", action="store_true",
                    help="time the code alone (the reference's calls in between cost the code ~5-15%% here)")
    args = ap.parse_args()
    tasks = [t for t in args.tasks.split(",") if t]
    bad = sorted(set(tasks) - set(PARAMS))
    if bad:
        ap.error(f"unknown task(s) {', '.join(bad)}; choose from {', '.join(PARAMS)}")
    print(HEAD)
    with threadpool_limits(1):
        for task in tasks:
            prm = PARAMS[task]
            demos, _ = make_task(task, n=20, seed=args.seed)
            fns = {"new": lambda: learn_skill(demos), "ref": lambda: ref_learn.learn_skill(demos)}
            m = timings_ms({"new": fns["new"]} if args.no_reference else fns, args.repeat)
            print(line("learn " + task, m), flush=True)
            dump(args, f"learn {task}", m)
            record(SCRIPT, f"learn {task} (20 demonstrations), CPU median", m["new"]["cpu"], "ms",
                   "per-demonstration reference", m["ref"]["cpu"] if "ref" in m else None)
            skill, skill_ref = learn_skill(demos), ref_learn.learn_skill(demos)
            cfg = make_config(task, seed=args.seed + 1, **prm)
            n = len(apply_skill(skill, cfg).candidates)
            fns = {"new": lambda: apply_skill(skill, cfg), "ref": lambda: ref_apply.apply_skill(skill_ref, cfg)}
            m = timings_ms({"new": fns["new"]} if args.no_reference else fns, args.repeat)
            label = f"apply {task} ({n} candidate{'s' if n > 1 else ''})"
            print(line(label, m), flush=True)
            dump(args, f"apply {task}", m)
            record(SCRIPT, f"{label}, CPU median", m["new"]["cpu"], "ms", "per-candidate reference",
                   m["ref"]["cpu"] if "ref" in m else None)


if __name__ == "__main__":
    main()

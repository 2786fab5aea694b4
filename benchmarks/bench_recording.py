"""What recording costs (issue 20): per trial, the time with and without ``--record`` and the
recording's size, for several tasks and seeds; and the viewer's browser test time.

Run: ``python benchmarks/bench_recording.py [--tasks push,cut,write] [--seeds 3] [--repeat 3] [--rate 30] [--browser]
[--portfolio N]``.
Each trial runs twice in this process, the same configuration and grasp (``evaluate_task`` with one
trial per seed, the skill learned once per task and seed beforehand): once plain, once recording at
``--rate`` poses a second (0: every physics step). ``--browser`` also times
``tests/test_viewer_browser.py``'s default tests (Debian's chromium: the live viewer, the player page's
marked timeline, a crowded timeline). ``--portfolio N`` runs ``tooluse plan constrained1 --planner
portfolio`` N times (seeds 0..N-1) with and without ``--record`` (separate processes: wall time and the
CPU time of the process and its planner children) and checks the kept recording is the winner's
replayed plan. Figures only.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", default="push,cut,write")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--rate", type=float, default=30.0, help="poses per second (0: every physics step)")
    ap.add_argument("--repeat", type=int, default=3, help="runs of each trial, with and without (median)")
    ap.add_argument("--browser", action="store_true")
    ap.add_argument("--portfolio", type=int, default=0, help="runs of the portfolio planner, with and without")
    a = ap.parse_args()
    if a.portfolio:
        portfolio(a.portfolio)
    if not a.tasks:
        return

    from tooluse.core.evaluation import evaluate_task
    from tooluse.core.plugins import get_plugin_manager
    from tooluse.core.recording import load_recording
    from tooluse.core.tristar import learn_skill

    pm = get_plugin_manager()
    robot = pm.objects("robots")["ur5e"].create()
    rate = a.rate or None
    print("CPU seconds of this process per trial (the wall time on a shared machine is noisier), each the "
          "median of --repeat runs")
    print("| task | seed | CPU s without | CPU s with --record | overhead s | overhead % | size KiB | samples | links |")
    print("|---|---|---|---|---|---|---|---|---|")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in a.tasks.split(","):
            task = pm.objects("tasks")[name]
            for seed in range(a.seeds):
                demos = task.demonstrate(20, seed)
                skill = learn_skill(demos)
                path = Path(tmp) / f"{name}-{seed}.rec"
                without, with_ = [], []
                for _ in range(a.repeat):
                    t0 = time.process_time()
                    plain = evaluate_task(task, robot, skill, 1, seed, "method", demos=demos)
                    t1 = time.process_time()
                    rec = evaluate_task(task, robot, skill, 1, seed, "method", demos=demos, record=lambda i: path,
                                        record_rate_hz=rate)
                    t2 = time.process_time()
                    without.append(t1 - t0)
                    with_.append(t2 - t1)
                t0, t1, t2 = 0.0, statistics.median(without), statistics.median(without) + statistics.median(with_)
                assert abs(plain.trials[0].result.value - rec.trials[0].result.value) < 1e-9 or \
                    plain.trials[0].result.value != plain.trials[0].result.value, "recording changed the trial"
                r = load_recording(path)
                row = (name, seed, t1 - t0, t2 - t1, path.stat().st_size / 1024, len(r.times.array()), len(r.bodies))
                rows.append(row)
                print(f"| {name} | {seed} | {row[2]:.2f} | {row[3]:.2f} | {row[3] - row[2]:+.2f} | "
                      f"{100 * (row[3] - row[2]) / row[2]:+.0f} | {row[4]:.0f} | {row[5]} | {row[6]} |", flush=True)
    for name in a.tasks.split(","):
        sub = [r for r in rows if r[0] == name]
        print(f"{name}: median overhead {statistics.median(r[3] - r[2] for r in sub):+.2f} s per trial, "
              f"median size {statistics.median(r[4] for r in sub):.0f} KiB")
    if a.browser:
        root = Path(__file__).resolve().parent.parent
        t0 = time.perf_counter()
        res = subprocess.run([sys.executable, "-m", "pytest", "-q", "-s", "--durations=5", "tests/test_viewer_browser.py"],
                             cwd=root, capture_output=True, text=True, env=dict(os.environ))
        lines = [ln for ln in res.stdout.splitlines() if ln.startswith(("browser test:", "player page:")) or " call " in ln]
        print(f"browser tests (pytest process, {'passed' if res.returncode == 0 else 'FAILED'}): "
              f"{time.perf_counter() - t0:.1f} s wall")
        for ln in lines:
            print("  " + ln.strip())


def portfolio(n: int) -> None:
    """``tooluse plan constrained1 --planner portfolio`` with and without ``--record``, seeds 0..n-1."""
    import json
    import resource

    from tooluse.core.recording import load_recording

    print("| seed | wall s without | wall s with --record | CPU s without | CPU s with | winner | size KiB | samples | axes |")
    print("|---|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(n):
            got = []
            for record in (False, True):
                path = Path(tmp) / f"portfolio-{seed}.rec"
                cmd = [sys.executable, "-m", "tooluse.core", "plan", "constrained1", "--planner", "portfolio", "--json",
                       "--seed", str(seed), "--timeout", "60"] + (["--record", str(path)] if record else [])
                c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
                t0 = time.perf_counter()
                res = subprocess.run(cmd, capture_output=True, text=True)
                wall = time.perf_counter() - t0
                c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
                out = json.loads(res.stdout.strip().splitlines()[-1])
                got.append((wall, (c1.ru_utime + c1.ru_stime) - (c0.ru_utime + c0.ru_stime), out))
            r = load_recording(path)
            assert r.figures["portfolio_winner"] == got[1][2]["winner"] == r.figures["planner"] and r.figures["replay_ok"]
            print(f"| {seed} | {got[0][0]:.1f} | {got[1][0]:.1f} | {got[0][1]:.1f} | {got[1][1]:.1f} | {got[1][2]['winner']} | "
                  f"{path.stat().st_size / 1024:.0f} | {len(r.times.array())} | {r.figures['affordance_axes_drawn']} |", flush=True)


if __name__ == "__main__":
    main()

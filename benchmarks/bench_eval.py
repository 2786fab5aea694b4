"""Evaluation in parallel: ``tooluse eval --workers N`` against the serial run (``--workers 1``).

``python benchmarks/bench_eval.py [--tasks push,stir] [--robot ur5e] [--trials 8] [--workers 2]
[--repeats 3]`` times the command's work (:func:`tooluse.core.cli.eval.run_eval`: learning, trials of
the method and both baselines, files) serially and on N workers, alternately in the same process
``--repeats`` times, and prints the medians, the speed-up and the load average beside them (on a
machine shared with other work the speed-up is what the other work leaves). It also checks that
both give the same results (the clocks aside). No assertions: figures only.
"""

from __future__ import annotations

import argparse
import os
import statistics as stats
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from figures import record  # noqa: E402

SCRIPT = "bench_eval"


def _clockless(d):
    if isinstance(d, dict):
        return {k: _clockless(v) for k, v in d.items() if k not in ("time_s", "seconds")}
    return [_clockless(x) for x in d] if isinstance(d, list) else d


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", default="push,stir")
    ap.add_argument("--robot", default="ur5e")
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    a = ap.parse_args()
    from rich.console import Console

    from tooluse.core.cli.eval import run_eval

    quiet = Console(file=open(os.devnull, "w"))
    times: dict[int, list[float]] = {1: [], a.workers: []}
    same = True
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(a.repeats):
            got = {}
            for w in (1, a.workers) if k % 2 == 0 else (a.workers, 1):
                t0 = time.perf_counter()
                runs, _ = run_eval(a.tasks, a.robot, a.trials, 0, "all", Path(tmp) / f"r{k}w{w}", console=quiet, workers=w)
                times[w].append(time.perf_counter() - t0)
                got[w] = [_clockless(r.to_json()) for r in runs]
                print(f"repeat {k}: {w} worker(s) {times[w][-1]:.1f} s (load {os.getloadavg()[0]:.1f})", flush=True)
            same &= got[1] == got[a.workers]
    m1, mw = stats.median(times[1]), stats.median(times[a.workers])
    n = a.trials * 3 * len(a.tasks.split(","))
    print(f"\n{a.tasks} on {a.robot}, {n} trials (method + 2 baselines): serial median {m1:.1f} s, "
          f"{a.workers} workers {mw:.1f} s, speed-up {m1 / mw:.2f}x; same results: {same}")
    record(SCRIPT, f"eval {n} trials on {a.workers} workers, median", mw, "s", "the same run serially", m1,
           f"speed-up {m1 / mw:.2f}x, same results {same}, load {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()

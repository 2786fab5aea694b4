"""Evaluation in parallel: ``tooluse eval --workers N`` against the serial run (``--workers 1``).

``python benchmarks/bench_eval.py [--tasks push,stir] [--robot ur5e] [--trials 8] [--workers 2]
[--repeats 3] [--ray ADDRESS|loopback]`` times the command's work (:func:`tooluse.core.cli.eval.run_eval`: learning, trials of
the method and both baselines, files) serially and on N workers, alternately, each run in a fresh
process as the command is (so both pay their imports, and no run finds what an earlier one
loaded), ``--repeats`` times, and prints the medians, the speed-up (of the whole process and of
``run_eval`` alone) and the load average beside them (on a machine shared with other work the
speed-up is what the other work leaves). Beside them: where the parallel run's time goes (setup,
the pool's start-up, each worker's busy and idle seconds and its CPU, the tail, the files) and
the trials' CPU in the workers against the serial run's. It also checks that both give the same
results (the clocks aside). ``--contention R``: first, the CPU of the same trials alone and with a
twin at once on the other core (above 1x: the cores slow each other, a limit no pool removes). ``--ray``: the parallel run is ``--ray`` on that
cluster instead of ``--workers`` (``loopback``: a two-node cluster of one CPU each started here on
127.0.0.1, :class:`tooluse.core.evaluation.cluster.LoopbackCluster`). No assertions: figures only.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import resource
import statistics as stats
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))
from figures import record  # noqa: E402

from tooluse.core.evaluation.parallel import without_clocks  # noqa: E402

SCRIPT = "bench_eval"




def _child(a: argparse.Namespace) -> None:
    """One timed run in this (fresh) process, as the command would make it: prints one JSON line with
    its phases, the pool's timeline and the results without their clocks."""
    from rich.console import Console

    from tooluse.core.cli.eval import run_eval
    from tooluse.core.evaluation import parallel

    quiet = Console(file=open(os.devnull, "w"))
    par = {"ray": a.ray} if a.ray else {"workers": a.child}
    ph: dict = {}
    runs, _ = run_eval(a.tasks, a.robot, a.trials, 0, "all", Path(a.out), console=quiet, phases=ph, **par)
    print(json.dumps({"phases": ph, "timeline": dict(parallel.TIMELINE) if a.child > 1 and not a.ray else None,
                      "results": [without_clocks(r.to_json()) for r in runs]}))


def _one(a: argparse.Namespace, w: int, out: Path, ray: str | None) -> tuple[float, float, dict]:
    """A fresh process's run (:func:`_child`) on ``w`` workers (or on Ray): its wall and CPU seconds
    (the whole process, its workers included) and what it printed."""
    cmd = [sys.executable, __file__, "--child", str(w), "--tasks", a.tasks, "--robot", a.robot,
           "--trials", str(a.trials), "--out", str(out)] + (["--ray", ray] if ray and w > 1 else [])
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(cmd, check=True, stdout=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return wall, cpu, json.loads(done.stdout.strip().splitlines()[-1])


def _twin(bar: Any, out: Any, reps: int) -> None:
    """:func:`contention`'s worker: the same push trials (method and paper baseline, two indices)
    ``reps`` times, each start held at ``bar`` with its twin's; puts the CPU seconds of each."""
    from threadpoolctl import threadpool_limits

    from tooluse.core.cli.eval import eval_robot
    from tooluse.core.evaluation import evaluate_task
    from tooluse.core.tristar import learn_skill
    from tooluse.plugins.tasks.push import TASK

    threadpool_limits(1)
    demos = TASK.demonstrate(20, 0)
    robot, skill = eval_robot("ur5e"), learn_skill(demos)

    def work() -> None:
        for cond in ("method", "baseline"):
            evaluate_task(TASK, robot, skill, 2, 0, cond, None, demos)

    work()  # warm
    got = []
    for _ in range(reps):
        bar.wait()
        c0 = time.process_time()
        work()
        got.append(time.process_time() - c0)
    out.put(got)


def contention(rounds: int) -> None:
    """CPU seconds of one fixed piece of trial work alone and with a twin doing the same at once (on
    the other core), alternately ``rounds`` times: above 1, two trials at once cost more CPU each
    (cores that share a physical core or its caches), which no scheduling of the pool removes."""
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    got: dict[int, list[float]] = {1: [], 2: []}
    for r in range(rounds):
        for n in (1, 2) if r % 2 == 0 else (2, 1):
            bar, out = ctx.Barrier(n), ctx.Queue()
            ps = [ctx.Process(target=_twin, args=(bar, out, 3)) for _ in range(n)]
            for p in ps:
                p.start()
            for _ in ps:
                got[n] += out.get()
            for p in ps:
                p.join()
    one, two = stats.median(got[1]), stats.median(got[2])
    print(f"contention: CPU of the same trials alone {one:.2f} s, with a twin at once {two:.2f} s (medians of "
          f"{len(got[1])} and {len(got[2])}): {two / one:.2f}x; minima {min(got[1]):.2f} and {min(got[2]):.2f} s "
          f"({min(got[2]) / min(got[1]):.2f}x); load {os.getloadavg()[0]:.1f}")
    record(SCRIPT, "trial CPU with a twin on the other core", two, "s", "the same trials alone", one, "contention")


def _split(doc: dict) -> dict:
    """One run's wall and CPU split (``run_eval(phases=...)``, the pool's timeline)."""
    ph, tl = doc["phases"], doc["timeline"]
    wall = lambda a, b: ph[b][0] - ph[a][0]  # noqa: E731
    cpu = lambda a, b: ph[b][1] - ph[a][1]  # noqa: E731
    out = {"run": wall("start", "end"), "setup": wall("start", "trials"), "trials": wall("trials", "trials_end"),
           "files": wall("trials_end", "end"), "cpu": cpu("start", "end"), "trials_cpu": cpu("trials", "trials_end")}
    if tl is None:
        return out
    from tooluse.core.evaluation.parallel import timeline_summary

    sm = timeline_summary(tl)
    ws = sm["workers"]
    out.update(workers=ws, before_first=min(w["before_first_s"] for w in ws),
               tail=sm["last_chunk_end_s"] - min(sm["last_chunk_end_s"] - w["after_last_s"] for w in ws),
               worker_cpu=sum(w["cpu_s"] + w["startup_cpu_s"] for w in ws),
               idle=sum(w["before_first_s"] + w["after_last_s"] + w["gaps_s"] for w in ws) / len(ws))
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--tasks", default="push,stir")
    ap.add_argument("--robot", default="ur5e")
    ap.add_argument("--trials", type=int, default=8)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--ray", default=None, help="a Ray cluster's address, or loopback (two nodes started here)")
    ap.add_argument("--contention", type=int, default=0, metavar="ROUNDS",
                    help="also time the same trials alone and two at once, ROUNDS times")
    ap.add_argument("--child", type=int, default=0, help=argparse.SUPPRESS)
    ap.add_argument("--out", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.child:
        return _child(a)
    if a.contention:
        contention(a.contention)
    from tooluse.core.evaluation.cluster import LoopbackCluster

    if a.ray:
        a.workers = 2 if a.ray == "loopback" else a.workers
    times: dict[int, list[float]] = {1: [], a.workers: []}
    runs: dict[int, list[float]] = {1: [], a.workers: []}
    splits: dict[int, list[dict]] = {1: [], a.workers: []}
    same = True
    loads = [os.getloadavg()[0]]
    where = "a two-node Ray cluster on loopback" if a.ray == "loopback" else (f"Ray at {a.ray}" if a.ray else "")
    with tempfile.TemporaryDirectory() as tmp, (
            LoopbackCluster(2, 1) if a.ray == "loopback" else contextlib.nullcontext(a.ray)) as address:
        for k in range(a.repeats):
            got = {}
            for w in (1, a.workers) if k % 2 == 0 else (a.workers, 1):
                wall, cpu, doc = _one(a, w, Path(tmp) / f"r{k}w{w}", address)
                sp = _split(doc)
                times[w].append(wall)
                runs[w].append(sp["run"])
                splits[w].append(sp)
                got[w] = doc["results"]
                loads.append(os.getloadavg()[0])
                print(f"repeat {k}: {w} worker(s): the process {wall:.1f} s (CPU {cpu:.1f} s, its workers' included; "
                      f"load {loads[-1]:.1f}); its run_eval {sp['run']:.1f} s: setup {sp['setup']:.1f} s, trials "
                      f"{sp['trials']:.1f} s, files {sp['files']:.1f} s", flush=True)
                if "workers" in sp:
                    print(f"  pool: first chunk {sp['before_first']:.2f} s after the trials' start, the last worker "
                          f"idle {sp['tail']:.2f} s at the end; workers' CPU {sp['worker_cpu']:.1f} s", flush=True)
                    for i, wk in enumerate(sp["workers"]):
                        print(f"  worker {i}: {wk['chunks']} chunks, busy {wk['busy_s']:.1f} s (CPU {wk['cpu_s']:.1f} s, "
                              f"{wk['cpu_s'] / max(wk['busy_s'], 1e-9):.0%} of it), idle {wk['before_first_s']:.2f} s "
                              f"before its first, {wk['gaps_s']:.2f} s between, {wk['after_last_s']:.2f} s after its last; "
                              f"start-up CPU {wk['startup_cpu_s']:.2f} s", flush=True)
            same &= got[1] == got[a.workers]
    med = stats.median
    m1, mw = med(times[1]), med(times[a.workers])
    r1, rw = med(runs[1]), med(runs[a.workers])
    n = a.trials * 3 * len(a.tasks.split(","))
    on = where or f"{a.workers} workers"
    load = f"load {min(loads):.1f}-{max(loads):.1f}"
    print(f"\n{a.tasks} on {a.robot}, {n} trials (method + 2 baselines), medians of {a.repeats}: whole process serial "
          f"{m1:.1f} s, {on} {mw:.1f} s, speed-up {m1 / mw:.2f}x; run_eval alone {r1:.1f} s against {rw:.1f} s, "
          f"speed-up {r1 / rw:.2f}x; same results: {same}; {load}")
    s1, sw = splits[1], splits[a.workers]
    if not address:
        mk = lambda xs, key: med(x[key] for x in xs)  # noqa: E731
        cpu1, cpuw = mk(s1, "trials_cpu"), mk(sw, "worker_cpu")
        print(f"CPU of the trials: serial {cpu1:.1f} s, the workers together {cpuw:.1f} s ({cpuw / cpu1:.2f}x: above 1, "
              f"the same trials cost more CPU when {a.workers} run at once, or the workers' start-ups)")
        print(f"run_eval on {a.workers} workers against serial / {a.workers} = {r1 / a.workers:.1f} s: setup "
              f"{mk(sw, 'setup'):.1f} s (serial {mk(s1, 'setup'):.1f}), pool start-up {mk(sw, 'before_first'):.2f} s, "
              f"trials on the workers {mk(sw, 'trials') - mk(sw, 'before_first') - mk(sw, 'tail'):.1f} s "
              f"(serial trials / {a.workers}: {mk(s1, 'trials') / a.workers:.1f} s), tail {mk(sw, 'tail'):.2f} s, "
              f"files {mk(sw, 'files'):.1f} s (serial {mk(s1, 'files'):.1f}); a worker's mean idle {mk(sw, 'idle'):.2f} s")
        record(SCRIPT, f"eval {n} trials on {on}: workers' CPU against the serial trials'", cpuw, "s",
               "the serial trials' CPU", cpu1, load)
    record(SCRIPT, f"eval {n} trials on {on}, median (whole process)", mw, "s", "the same run serially", m1,
           f"speed-up {m1 / mw:.2f}x (run_eval alone {r1 / rw:.2f}x), same results {same}, {load}")


if __name__ == "__main__":
    main()

"""Star 1 learning of this tree against another commit's, in one process, call by call (issue 19,
session 11): CPU medians of ``learn_skill`` (20 demonstrations) for each, and their ratio.

On a machine shared by several sessions, two versions timed in turn by separate processes differ by
up to 1.5x from one process to the next (the other sessions' load); timed call by call in one
process, both see the same load. The other commit's ``core`` (it imports itself relatively) is
extracted with ``git archive`` into a temporary folder as the package ``tooluse_base.core``; each
version learns from its own documents (the same synthetic demonstrations, seeded).

Run: ``python benchmarks/bench_learn_inproc.py [--base 8e0b463] [--tasks screw,push] [--seeds 1,2,3]
[--repeat 100]``. One line per task and seed, and one JSON line each with ``--json PATH``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from threadpoolctl import threadpool_limits

ROOT = Path(__file__).resolve().parent.parent


def _base_package(commit: str, where: Path) -> str:
    """Extract ``core`` of ``commit`` as ``tooluse_base.core`` under ``where``; returns the package name."""
    pkg = where / "tooluse_base"
    pkg.mkdir(parents=True)
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", commit, "core"], check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", str(pkg)], input=archive, check=True)
    sys.path.insert(0, str(where))
    return "tooluse_base"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--base", default="8e0b463", help="the commit to compare with")
    ap.add_argument("--tasks", default="push,screw,stir,write")
    ap.add_argument("--seeds", default="1,2,3")
    ap.add_argument("--repeat", type=int, default=100)
    ap.add_argument("--json", metavar="PATH")
    args = ap.parse_args()
    from tooluse.core.synthetic import make_task
    from tooluse.core.tristar import learn_skill

    with tempfile.TemporaryDirectory() as tmp:
        name = _base_package(args.base, Path(tmp))
        base_learn = importlib.import_module(f"{name}.core.tristar").learn_skill
        base_make = importlib.import_module(f"{name}.core.synthetic").make_task
        with threadpool_limits(1):
            for task in args.tasks.split(","):
                for seed in (int(s) for s in args.seeds.split(",")):
                    demos, demos_base = make_task(task, n=20, seed=seed)[0], base_make(task, n=20, seed=seed)[0]
                    fns = {"base": lambda: base_learn(demos_base), "this": lambda: learn_skill(demos)}
                    for f in fns.values():
                        for _ in range(5):
                            f()
                    cpu: dict[str, list[float]] = {k: [] for k in fns}
                    for _ in range(args.repeat):
                        for k, f in fns.items():
                            c0 = time.process_time()
                            f()
                            cpu[k].append(time.process_time() - c0)
                    med = {k: 1e3 * statistics.median(v) for k, v in cpu.items()}
                    q = {k: [1e3 * x for x in statistics.quantiles(v, n=4)] for k, v in cpu.items()}
                    print(f"learn {task} seed {seed}: {args.base} {med['base']:.3f} ms ({q['base'][0]:.2f}-{q['base'][2]:.2f}), "
                          f"this tree {med['this']:.3f} ms ({q['this'][0]:.2f}-{q['this'][2]:.2f}), "
                          f"ratio {med['this'] / med['base']:.3f}", flush=True)
                    if args.json:
                        with open(args.json, "a") as fh:
                            fh.write(json.dumps({"task": task, "seed": seed, "base": args.base, "base_ms": med["base"],
                                                 "this_ms": med["this"], "quartiles": q}) + "\n")


if __name__ == "__main__":
    main()

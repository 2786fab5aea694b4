"""CPU-time figures of the robot back-ends for a before/after comparison of two versions of the code
in the same shell loop (issue 19, session 9): IK per solve on random reachable poses (median, p90,
p99, max, success within 1 mm and 0.5 degree) and the choice among bench_robots' 360 pushes (as
arrays, what apply_skill gives: CPU median, the candidate chosen and its joint motion), per robot.

The version measured is whichever ``tooluse`` is imported: this tree, or another commit put first on
``PYTHONPATH`` (``git archive COMMIT | tar -x -C /tmp/old/tooluse``, then
``PYTHONPATH=/tmp/old python benchmarks/bench_robots_cpu.py``). One JSON line per figure on stdout.
Where the code has compiled IK kernels (issue 19, session 10) and a robot uses them (Baxter), the
same figures follow without them (``"figure": "ik, no jit"``, ``"choice, no jit"``: pinocchio's LM
call and numpy's batched LM), in the same process, as the anchor.

Run: ``python benchmarks/bench_robots_cpu.py [--seed S] [--poses N] [--repeats R] [--robots baxter,ur5e]``.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_robots import GRASP, candidates  # noqa: E402

from tooluse.core import kinematics as kin  # noqa: E402
from tooluse.core import ik_numeric  # noqa: E402
from tooluse.core import robot as robot_mod  # noqa: E402
from tooluse.core.robot import choose_candidate  # noqa: E402
from tooluse.plugins.robots import baxter, ur5e, youbot  # noqa: E402

ROBOTS = {"ur5e": ur5e.create, "baxter": baxter.create, "youbot": youbot.create}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--poses", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=5, help="choices timed per robot (Baxter's old path: 1 s each)")
    ap.add_argument("--robots", default="ur5e,baxter,youbot")
    ap.add_argument("--truth", action="store_true",
                    help="Baxter: also track all 360 pose by pose (the least motion any candidate has that way)")
    ap.add_argument("--no-anchor", action="store_true",
                    help="without the anchor rows (code with compiled IK kernels: the same figures by pinocchio and numpy)")
    args = ap.parse_args()
    where = str(Path(robot_mod.__file__).resolve().parent.parent)
    cands = [(np.asarray(p), c) for p, c in candidates()]
    with threadpool_limits(1):
        for name in args.robots.split(","):
            robot = ROBOTS[name]()
            q = kin.random_configurations(robot.chain, args.poses, np.random.default_rng(args.seed))
            T = robot.fk(q)
            robot.ik(T[0])  # seed table, pinocchio model, compiled kernels
            # where the code has compiled IK kernels and this robot uses them: the same figures without
            # them, in the same process (the anchor: pinocchio's LM call and numpy's batched LM)
            anchor = (not args.no_anchor and getattr(ik_numeric, "JIT", None) is not None and robot.analytic is None
                      and ik_numeric.jit_chain(robot.chain) is not None)
            for jit in (True, False) if anchor else (True,):
                if anchor:
                    ik_numeric.JIT = jit
                label = "" if jit else ", no jit"
                print(json.dumps({"code": where, "seed": args.seed, "robot": name, "figure": "ik" + label,
                                  **ik_figures(robot, T)}), flush=True)
                print(json.dumps({"code": where, "seed": args.seed, "robot": name, "figure": "choice" + label,
                                  **choice_figures(robot, cands, args.repeats)}), flush=True)
            if anchor:
                ik_numeric.JIT = True
            if args.truth and name == "baxter":
                print(json.dumps(truth(robot, cands, choose_candidate(robot, cands, GRASP).index)), flush=True)


def ik_figures(robot, T) -> dict:
    """CPU per ``robot.ik`` over the poses ``T`` (median, p90, p99, max, ms) and the success rate."""
    cpu, ok = [], []
    for t in T:
        c0 = time.process_time()
        ok.append(robot.ik(t).success)
        cpu.append(time.process_time() - c0)
    ms = 1e3 * np.array(cpu)
    return {"median_ms": np.median(ms), "p90_ms": np.percentile(ms, 90), "p99_ms": np.percentile(ms, 99),
            "max_ms": ms.max(), "success": float(np.mean(ok)), "poses": len(T)}


def choice_figures(robot, cands: list, repeats: int) -> dict:
    """CPU of ``choose_candidate`` among ``cands`` (median and min of ``repeats``, ms), the candidate
    chosen, its joint motion and how many were tracked in full."""
    choose_candidate(robot, cands[::90], GRASP)  # warm-up
    cpu = []
    for _ in range(repeats):
        c0 = time.process_time()
        ch = choose_candidate(robot, cands, GRASP)
        cpu.append(time.process_time() - c0)
    return {"median_ms": 1e3 * statistics.median(cpu), "min_ms": 1e3 * min(cpu), "index": ch.index,
            "motion_rad": ch.total_joint_motion, "tracked": ch.fully_checked}


def truth(robot, cands: list, chosen: int) -> dict:
    """Every candidate tracked pose by pose (execution._choose_tracked with all of them in full):
    how many are fully executable, the least motion among them, and the chosen one's motion there."""
    from tooluse.core import execution as ex

    c0 = time.process_time()
    batch = ex._flange_targets_many(robot, cands, GRASP)
    Ts, labels = batch.Ts, batch.labels
    keep, q_first, _ = ex._prefilter(robot, Ts, labels, robot.home, 6)
    P = max(len(t) for t in Ts)
    T = np.stack([np.concatenate([Ts[k], np.repeat(Ts[k][-1:], P - len(Ts[k]), axis=0)]) for k in keep])
    lab = np.stack([np.concatenate([labels[k], np.repeat(labels[k][-1:], P - len(labels[k]))]) for k in keep])
    lengths = np.array([len(Ts[k]) for k in keep])
    q, pe, re, ok = ex._track(robot, T, lengths, q_first, lab == "functional")
    motion = {}
    for i, k in enumerate(keep):
        n = lengths[i]
        rep = ex._report(robot, labels[k], q[i, :n], pe[i, :n], re[i, :n], ok[i, :n], robot.home)
        if not rep.aborted:
            motion[int(k)] = rep.total_joint_motion
    best = min(motion, key=motion.get)
    return {"figure": "all tracked pose by pose", "executable": len(motion), "of": len(cands), "best_index": best,
            "best_motion_rad": motion[best], "chosen_there_rad": motion.get(chosen), "cpu_s": time.process_time() - c0}


if __name__ == "__main__":
    main()

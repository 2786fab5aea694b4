"""Robot back-ends: IK per solve (median, 99th percentile, success) on random reachable poses per
robot, and the time to choose among 360 contact-pose candidates, each beside its anchors in the
same run: the previous implementation (damped least squares with random restarts, kept below as
``OldIK``, with the pose-by-pose choice ``execution._choose_tracked``), for Baxter also the
pose-by-pose choice with today's IK and the same IK and choice with its LM not compiled (pinocchio's
calls and numpy, ``ik_numeric.JIT = False``), and, for the UR5e, the bare library call (``ur_analytic_ik``).
Prints medians (wall and CPU) and ratios; no assertions.

BLAS runs single-threaded here (threadpoolctl): on a shared 2-core machine its threads contend and
a 4x4 product over a stack can take 30x longer.

Run: ``python benchmarks/bench_robots.py [--quick] [--poses N] [--seed S]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
from threadpoolctl import threadpool_limits

from figures import record
from tooluse.core import ik_numeric
from tooluse.core import kinematics as kin
from tooluse.core import se3
from tooluse.core.errors import TaskFailed
from tooluse.core.robot import choose_candidate, top_down
from tooluse.core import execution  # noqa: I001 (after core.robot: execution is imported through it)
from tooluse.plugins.robots import baxter, ur5e, youbot

ROBOTS = {"ur5e": ur5e.create, "baxter": baxter.create, "youbot": youbot.create}
GRASP = se3.transform_from(p=[0.0, 0.0, 0.10])
SCRIPT = "bench_robots"


class OldIK:
    """The previous IK, as it was before closed forms and pinocchio (commit 8bcf22f): global solves by
    damped least squares from the seed plus 12 random restarts (3 rounds), tracking by 25 iterations
    of damped least squares; no closed form (so candidate choice takes its sampled-then-tracked path)."""

    def __init__(self, robot) -> None:
        self.robot = robot
        robot.analytic = None
        robot._arm = False  # no pinocchio either: FK by the product of exponentials
        robot.ik_many = self.ik_many
        robot.ik_track = self.ik_track
        self.rng = np.random.default_rng(0)

    def ik_many(self, T, q_pref):
        return kin.solve_ik_multistart(self.robot.chain, T, q_pref, 12, self.rng)

    def ik_track(self, T, q_seed):
        return kin.solve_ik(self.robot.chain, T, q_seed, max_iters=25)

    def ik(self, T, q_seed=None):
        seed = self.robot.home if q_seed is None else q_seed
        return self.ik_many(T[None], seed[None])


def candidates(n: int = 360, centre=(0.42, 0.0), length=0.12) -> list:
    """n straight pushes through ``centre`` from every direction, each dense (<= 9 mm, 4.5 deg)."""
    out = []
    c = np.asarray(centre)
    for k in range(n):
        a = 2 * np.pi * k / n
        d = np.array([np.cos(a), np.sin(a)])
        p0, p1 = c - length / 2 * d, c + length / 2 * d
        poses, comps = [], []
        for name, A, B, yaw0, yaw1 in (
                ("preparation", np.r_[p0 - 0.1 * d, 0.3], np.r_[p0 - 0.03 * d, 0.02], a - 0.5, a),
                ("contact", np.r_[p0 - 0.03 * d, 0.02], np.r_[p0, 0.02], a, a),
                ("functional", np.r_[p0, 0.02], np.r_[p1, 0.02], a, a),
                ("finishing", np.r_[p1, 0.02], np.r_[p1, 0.3], a, a + 0.5)):
            seg = se3.interpolate_poses(top_down(A, yaw0), top_down(B, yaw1), include_start=not poses)
            poses += seg
            comps += [name] * len(seg)
        out.append((poses, comps))
    return out


def _per_call(fn, items, cpu: list | None = None) -> tuple[np.ndarray, list]:
    """Seconds per call of ``fn`` on each item, and the results; CPU seconds per call appended to
    ``cpu`` when given (``time.process_time``: on a shared machine wall time counts the others)."""
    ts, res = [], []
    for x in items:
        t0, c0 = time.perf_counter(), time.process_time()
        res.append(fn(x))
        ts.append(time.perf_counter() - t0)
        if cpu is not None:
            cpu.append(time.process_time() - c0)
    return np.array(ts), res


def bench_ik(name: str, n: int, n_old: int, seed: int) -> None:
    robot = ROBOTS[name]()
    q = kin.random_configurations(robot.chain, n, np.random.default_rng(seed))
    T = robot.fk(q)
    robot.ik(T[0])  # builds the seed table / pinocchio model once, outside the timing
    cpu: list = []
    ts, res = _per_call(robot.ik, T, cpu)
    ok = np.array([r.success for r in res])
    cpu = 1e3 * np.array(cpu)
    old_robot = ROBOTS[name]()
    old = OldIK(old_robot)
    ts_old, res_old = _per_call(old.ik, T[:n_old])
    ok_old = np.concatenate([r.success for r in res_old])
    med, p99 = 1e3 * np.median(ts), 1e3 * np.percentile(ts, 99)
    med_o, p99_o = 1e3 * np.median(ts_old), 1e3 * np.percentile(ts_old, 99)
    print(f"{name:8} ik(): median {med:7.3f} ms  p99 {p99:7.3f} ms  success {ok.mean():6.1%} of {n}   |  "
          f"old: median {med_o:7.2f} ms  p99 {p99_o:7.2f} ms  success {ok_old.mean():6.1%} of {n_old}  "
          f"(median {med_o / med:.0f}x)")
    print(f"{'':8} CPU: median {np.median(cpu):7.3f} ms  p90 {np.percentile(cpu, 90):7.3f} ms  "
          f"p99 {np.percentile(cpu, 99):7.3f} ms  max {cpu.max():7.1f} ms")
    record(SCRIPT, f"IK {name} median per solve", med, "ms", "previous IK (same poses)", med_o)
    record(SCRIPT, f"IK {name} p99 per solve, CPU", float(np.percentile(cpu, 99)), "ms", "wall p99", p99)
    record(SCRIPT, f"IK {name} p99 per solve", p99, "ms", "previous IK (same poses)", p99_o)
    record(SCRIPT, f"IK {name} success (1 mm, 0.5 deg)", 100 * ok.mean(), "%", "previous IK", 100 * ok_old.mean())
    if name == "ur5e":
        import ur_analytic_ik

        lib = ur_analytic_ik.ur5e.inverse_kinematics
        ts_lib, _ = _per_call(lambda t: lib(np.ascontiguousarray(t)), T)
        med_l = 1e3 * np.median(ts_lib)
        print(f"{'':8} bare ur_analytic_ik.ur5e.inverse_kinematics (all branches, no choice, no check): "
              f"median {med_l:.3f} ms ({med / med_l:.1f}x of it)")
        record(SCRIPT, "IK ur5e median per solve", med, "ms", "bare ur_analytic_ik call", med_l)
    if name == "baxter" and getattr(ik_numeric, "JIT", None) is not None:  # the same solves, not compiled
        ik_numeric.JIT = False
        try:
            cpu_p: list = []
            _, res_p = _per_call(robot.ik, T, cpu_p)
        finally:
            ik_numeric.JIT = True
        cpu_p = 1e3 * np.array(cpu_p)
        ok_p = np.array([r.success for r in res_p])
        print(f"{'':8} uncompiled LM (pinocchio's calls, numpy): CPU median {np.median(cpu_p):7.3f} ms  "
              f"p99 {np.percentile(cpu_p, 99):7.3f} ms  success {ok_p.mean():6.1%}")
        record(SCRIPT, f"IK {name} median per solve, CPU, against the uncompiled LM", float(np.median(cpu)), "ms",
               "the same solves by pinocchio and numpy, CPU", float(np.median(cpu_p)))
        record(SCRIPT, f"IK {name} p99 per solve, CPU, against the uncompiled LM", float(np.percentile(cpu, 99)), "ms",
               "the same solves by pinocchio and numpy, CPU", float(np.percentile(cpu_p, 99)),
               note=f"success {ok.mean():.1%} vs {ok_p.mean():.1%}")
    if name == "baxter":
        arm = robot._pinocchio()
        ts_fk, _ = _per_call(arm.fk, q[:200])
        ts_fk_poe, _ = _per_call(lambda x: kin.fk(robot.chain, x), q[:200])
        print(f"{'':8} FK one pose: pinocchio {1e6 * np.median(ts_fk):.1f} us, product of exponentials (numpy) "
              f"{1e6 * np.median(ts_fk_poe):.1f} us")
        record(SCRIPT, "FK baxter one pose (pinocchio)", 1e6 * np.median(ts_fk), "us",
               "numpy product of exponentials", 1e6 * np.median(ts_fk_poe))


def bench_choice(name: str, cands: list, repeats: int, label: str = "") -> None:
    """``choose_candidate`` (new) against the previous IK with the pose-by-pose choice (old); for a
    numerical arm (Baxter) also the pose-by-pose choice with today's IK (tracked: the path before
    session 9's batched choice), in the same run."""
    times, cpus, res = {}, {}, {}
    kinds = ("new", "tracked", "old") if name == "baxter" else ("new", "old")
    for which in kinds:
        robot = ROBOTS[name]()
        if which == "old":
            OldIK(robot)
        choose = choose_candidate if which == "new" else execution._choose_tracked
        try:  # warm-up (tables, models)
            choose(robot, cands[:4], GRASP)
        except TaskFailed:
            pass
        ts, cpu = [], []
        for _ in range(repeats if which != "new" else 5 * repeats):  # the new choice is ms: more repeats
            t0, c0 = time.perf_counter(), time.process_time()
            res[which] = choose(robot, cands, GRASP)
            ts.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        times[which] = 1e3 * statistics.median(ts)
        cpus[which] = 1e3 * statistics.median(cpu)
    n, o = res["new"], res["old"]
    print(f"{name + label:8} new {times['new']:8.1f} ms (CPU {cpus['new']:.1f})  #{n.index:3d} {n.total_joint_motion:6.2f} rad "
          f"({n.fully_checked} tracked)   |  old {times['old']:8.1f} ms (CPU {cpus['old']:.1f})  #{o.index:3d} "
          f"{o.total_joint_motion:6.2f} rad ({o.fully_checked} tracked)  ({times['old'] / times['new']:.1f}x)")
    if "tracked" in res:
        t = res["tracked"]
        print(f"{'':8} tracked pose by pose with today's IK: {times['tracked']:8.1f} ms (CPU {cpus['tracked']:.1f})  "
              f"#{t.index:3d} {t.total_joint_motion:6.2f} rad ({t.fully_checked} tracked)  "
              f"(CPU {cpus['tracked'] / cpus['new']:.1f}x the new)")
        record(SCRIPT, f"choose among 360 candidates{label}, {name}, CPU, against pose-by-pose", cpus["new"], "ms",
               "pose-by-pose choice, today's IK, CPU", cpus["tracked"],
               note=f"motion {n.total_joint_motion:.2f} vs {t.total_joint_motion:.2f} rad")
    if name == "baxter" and getattr(ik_numeric, "JIT", None) is not None:  # the same choice, LM not compiled
        robot = ROBOTS[name]()
        ik_numeric.JIT = False
        try:
            choose_candidate(robot, cands[:4], GRASP)
            cpu = []
            for _ in range(repeats):
                c0 = time.process_time()
                res["uncompiled"] = choose_candidate(robot, cands, GRASP)
                cpu.append(time.process_time() - c0)
        finally:
            ik_numeric.JIT = True
        cpus["uncompiled"] = 1e3 * statistics.median(cpu)
        u = res["uncompiled"]
        print(f"{'':8} the same choice with the uncompiled LM: CPU {cpus['uncompiled']:.1f} ms  #{u.index:3d} "
              f"{u.total_joint_motion:6.2f} rad")
        record(SCRIPT, f"choose among 360 candidates{label}, {name}, CPU, against the uncompiled LM", cpus["new"], "ms",
               "the same choice by numpy's batched LM, CPU", cpus["uncompiled"],
               note=f"#{res['new'].index} {res['new'].total_joint_motion:.4f} vs #{u.index} {u.total_joint_motion:.4f} rad")
    record(SCRIPT, f"choose among 360 candidates{label}, {name}", times["new"], "ms", "previous IK and choice", times["old"],
           note=f"motion {n.total_joint_motion:.2f} vs {o.total_joint_motion:.2f} rad")
    record(SCRIPT, f"choose among 360 candidates{label}, {name}, CPU", cpus["new"], "ms", "previous IK and choice, CPU",
           cpus["old"], note="time.process_time, median")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="200 poses (50 for the old IK), one repeat")
    ap.add_argument("--poses", type=int, default=1000)
    ap.add_argument("--old-poses", type=int, default=300, help="poses for the previous IK (10-20 ms each)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    n, n_old, repeats = (200, 50, 1) if args.quick else (args.poses, args.old_poses, args.repeats)
    with threadpool_limits(1):
        print(f"IK per solve on {n} random reachable poses (random joints within limits, seed {args.seed}); "
              "success = within 1 mm and 0.5 deg, FK-checked")
        for name in ROBOTS:
            bench_ik(name, n, n_old, args.seed)
        cands = candidates()
        sizes = [len(p) for p, _ in cands]
        print(f"\nchoose_candidate among {len(cands)} push candidates ({min(sizes)}-{max(sizes)} poses each), "
              f"median of {repeats}")
        for name in ROBOTS:
            bench_choice(name, cands, repeats)
        # as apply_skill gives them: one (P, 4, 4) array per candidate (a list of 4x4s costs ~1 us a pose to convert)
        arrays = [(np.asarray(p), c) for p, c in cands]
        for name in ROBOTS:
            bench_choice(name, arrays, repeats, " (arrays)")


if __name__ == "__main__":
    main()

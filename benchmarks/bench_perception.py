"""Perception benchmark: object poses over 50 random placements per object, tool-in-gripper grasps,
a scanned model against the true mesh, and Star 2's alignment of scanned substitute tools against
the alignment of their true meshes. Prints figures; asserts nothing.

    /work/venv/bin/python benchmarks/bench_perception.py [--placements 50] [--grasps 50] [--no-scan]
        [--scan-seeds 0,1,2 --scan-objects bunny,hook,block,mug --scan-steps 12] [--mug 12] [--align knock,push,cut]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from tooluse.core import se3
from tooluse.core.interfaces import NotFound
from tooluse.core.plugins import get_plugin_manager
from tooluse.core.sim import World
from tooluse.plugins.perception import _mesh as M
from tooluse.plugins.perception import _objects as O
from tooluse.plugins.perception import _scan as S
from tooluse.plugins.perception.rgbd import RgbdPerception


def _row(name: str, errs: list[tuple[float, float]], misses: int, secs: float) -> str:
    e = np.array(errs) if errs else np.full((1, 2), np.nan)
    mm, deg = e[:, 0] * 1000, np.rad2deg(e[:, 1])
    return (f"| {name} | {len(errs)} | {misses} | {np.median(mm):.2f} | {np.percentile(mm, 90):.2f} | "
            f"{np.median(deg):.2f} | {np.percentile(deg, 90):.2f} | {secs:.1f} |")


HEADER = ("| object | estimates | not found | median mm | p90 mm | median deg | p90 deg | s/estimate |\n"
          "|---|---|---|---|---|---|---|---|")


def objects(n: int, seed: int) -> None:
    """Pose error of each test object over ``n`` random resting placements on the table."""
    per = RgbdPerception(seed=seed)
    print(f"\nObject pose, {n} random placements per object (rgbd, two cameras)\n" + HEADER)
    for obj in O.all_objects():
        rng = np.random.default_rng([seed, sum(obj.name.encode())])
        rests = O.stable_poses(obj.mesh)
        errs, misses, t0 = [], 0, time.perf_counter()
        for _ in range(n):
            T = O.random_placement(rng, obj.mesh, rests)
            with World(kinematic=True) as w:
                w.add_table()
                O.add_object(w, obj, T)
                try:
                    est = per.estimate_object_pose(w, obj.name, obj.mesh)
                    errs.append(O.pose_error(est.T_world_obj, T, obj.symmetries))
                except NotFound:
                    misses += 1
        print(_row(obj.name, errs, misses, (time.perf_counter() - t0) / n), flush=True)


def grasps(n: int, seed: int) -> None:
    """Grasp error of the hook held by the UR5e at ``n`` random grasps (turns and offsets)."""
    robot = get_plugin_manager().get("robots", "ur5e").create()
    per = RgbdPerception(seed=seed)
    obj = O.hook()
    rng = np.random.default_rng(seed)
    errs, misses, t0 = [], 0, time.perf_counter()
    for _ in range(n):
        yaw, along, roll = rng.uniform(-np.pi, np.pi), rng.uniform(0.02, 0.04), rng.choice([0.0, np.pi / 2])
        G = se3.transform_from(se3.so3_exp([0, 0, yaw]) @ se3.so3_exp([roll, 0, 0]), [0, 0, along])
        G = G @ se3.transform_from(p=[-0.08, 0, 0])
        with World(kinematic=True) as w:
            w.add_table()
            arm = w.add_robot(robot)
            w.add_mesh("tool", obj.mesh, np.eye(4), mass=0.0)
            arm.attach_tool("tool", G)
            try:
                est = per.estimate_tool_in_gripper(w, arm, "tool", obj.mesh)
                errs.append(O.pose_error(est.T_flange_tool, G))
            except NotFound:
                misses += 1
    print(f"\nTool in gripper (hook held by the UR5e at home), {n} random grasps\n" + HEADER)
    print(_row("hook in gripper", errs, misses, (time.perf_counter() - t0) / n), flush=True)


def mugs(n: int) -> None:
    """A generated mug in a random frame on the table (tests/test_perception_table.py's placements:
    upright and upside down, then lying on its side), perceived with and without the free-space
    check over its turns: the functional error (upright axis, handle side) per placement."""
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
    from test_perception_table import TOL_DEG, perceive

    print(f"\nA generated mug on the table (random frame), {n} placements upright / upside down and 4 on the side:"
          " functional error deg (max of axis and handle), with / without the table free-space check\n"
          "| placements | check | within 5 deg | median deg | max deg | errors deg | CPU s/estimate |\n|---|---|---|---|---|---|---|")
    for label, ks, rest in ((f"upright/upside down, {n}", range(n), None), ("on the side, 4", range(4), 2)):
        for check in (True, False):
            t0, errs = time.process_time(), []
            for k in ks:
                errs.append(max(perceive(k, check, None if rest is None else rest + k % 2)))
            e = np.array(errs)
            print(f"| {label} | {'on' if check else 'off'} | {int(np.sum(e < TOL_DEG))}/{len(e)} | {np.median(e):.1f} | "
                  f"{e.max():.1f} | {', '.join(f'{x:.1f}' for x in e)} | {(time.process_time() - t0) / len(e):.1f} |", flush=True)


def scans(seeds: list[int], names: list[str], steps: int = 12) -> None:
    """Scanned models against their true meshes (Chamfer and Hausdorff, mm), with the BFGS axis
    refinement and with the nominal axis, per object and seed; then the mean and SD over seeds."""
    robot = get_plugin_manager().get("robots", "ur5e").create()
    objs = {o.name: o.mesh for o in O.all_objects()}
    if "mug" in names:
        from tooluse.plugins.tasks.substitutes.generate import make

        objs["mug"] = make("stir", "manipulandum", "mug", seed=0).mesh()
    print(f"\nScanned models (UR5e, 2 x {steps} views, one camera), seeds {seeds}\n"
          "| object | seed | axis | Chamfer mm | Hausdorff mm | scan registration mm / deg | axis error before -> after deg | CPU s |\n"
          "|---|---|---|---|---|---|---|---|")
    figs: dict[tuple[str, bool], list[tuple[float, float]]] = {}
    for name in names:
        mesh = objs[name]
        for seed in seeds:
            for refine in (True, False):
                t0 = time.process_time()
                res = S.scan_object(mesh, robot, steps=steps, seed=seed, refine_axis=refine)
                true = mesh.copy()
                true.apply_transform(res.T_model_flange @ S.default_grasps(mesh)[0])
                ch, hd = M.surface_distances_mm(res.mesh, true)
                figs.setdefault((name, refine), []).append((ch, hd))
                d = res.details
                print(f"| {name} | {seed} | {'BFGS' if refine else 'nominal'} | {ch:.2f} | {hd:.1f} | "
                      f"{d['registration_error_mm']:.1f} / {d['registration_error_deg']:.1f} | "
                      f"{d['scan1_axis_error_before_deg']:.2f} -> {d['scan1_axis_error_after_deg']:.2f}, "
                      f"{d['scan2_axis_error_before_deg']:.2f} -> {d['scan2_axis_error_after_deg']:.2f} | "
                      f"{time.process_time() - t0:.0f} |", flush=True)
    print("\n| object | axis | Chamfer mm mean (SD) | Hausdorff mm mean (SD) | seeds where it is the better (Chamfer) |\n|---|---|---|---|---|")
    for name in names:
        for refine in (True, False):
            e, o = np.array(figs[(name, refine)]), np.array(figs[(name, not refine)])
            print(f"| {name} | {'BFGS' if refine else 'nominal'} | {e[:, 0].mean():.2f} ({e[:, 0].std(ddof=1) if len(e) > 1 else 0:.2f}) | "
                  f"{e[:, 1].mean():.1f} ({e[:, 1].std(ddof=1) if len(e) > 1 else 0:.1f}) | {int(np.sum(e[:, 0] < o[:, 0]))}/{len(e)} |")


def scan_alignment(tasks: list[str], seed: int) -> None:
    """Per task, its first Star 2 substitute tool scanned by the UR5e (nominal axis) and aligned to the
    task's source tool (``substitute_skill``, the three-step alignment), against the same alignment of
    the substitute's true mesh: the angle between the two rotations and how far apart they put the
    source's contact centre on the substitute (mm, in the substitute's true frame)."""
    from tooluse.core.substitution.skill import substitute_skill
    from tooluse.core.tristar import learn_skill
    from tooluse.plugins.tasks.substitutes import make_task, source_meshes, substitutes

    robot = get_plugin_manager().get("robots", "ur5e").create()
    print("\nStar 2 alignment of a scanned substitute tool vs of its true mesh (UR5e scan, nominal axis)\n"
          "| task | substitute tool | Chamfer mm | step (true / scanned) | rotation deg | contact centre mm | s |\n"
          "|---|---|---|---|---|---|---|")
    for task in tasks:
        st_mesh, sm_mesh = source_meshes(task)
        tool, man = substitutes(task)[0]
        skill = learn_skill(make_task(task, tool, man).task.demonstrate(20, seed))
        t0 = time.perf_counter()
        true_mesh = tool.mesh()
        res = S.scan_object(true_mesh, robot, seed=seed, refine_axis=False)
        T_model_true = res.T_model_flange @ S.default_grasps(true_mesh)[0]
        moved = true_mesh.copy()
        moved.apply_transform(T_model_true)
        a = substitute_skill(skill, st_mesh, true_mesh, sm_mesh, man.mesh(), tool.name, man.name, seed=seed)
        b = substitute_skill(skill, st_mesh, res.mesh, sm_mesh, man.mesh(), tool.name, man.name, seed=seed)
        A, B = a.T_srctool_subtool, b.T_srctool_subtool @ T_model_true  # both: substitute's true frame -> source
        c = np.append(a.clouds["src_tool"].points[a.src_tool_contact].mean(axis=0), 1.0)
        d_mm = float(np.linalg.norm((se3.inv(A) @ c)[:3] - (se3.inv(B) @ c)[:3]) * 1000)
        rot = float(np.degrees(se3.rotation_angle(A[:3, :3].T @ B[:3, :3])))
        print(f"| {task} | {tool.name} | {M.chamfer_mm(res.mesh, moved):.2f} | {a.tool.step} / {b.tool.step} | "
              f"{rot:.1f} | {d_mm:.1f} | {time.perf_counter() - t0:.0f} |", flush=True)


def main() -> None:
    """Run the selected parts."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--placements", type=int, default=50)
    ap.add_argument("--grasps", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-scan", action="store_true")
    ap.add_argument("--scan-seeds", default="0", help="seeds of the scans, e.g. 0,1,2")
    ap.add_argument("--scan-objects", default="bunny,hook", help="objects scanned: bunny, hook, block, mug")
    ap.add_argument("--scan-steps", type=int, default=12)
    ap.add_argument("--mug", type=int, default=0, help="placements of the generated mug (12: the test's)")
    ap.add_argument("--align", default="", help="tasks whose first substitute tool is scanned and aligned, e.g. knock,push,cut")
    a = ap.parse_args()
    if a.placements:
        objects(a.placements, a.seed)
    if a.grasps:
        grasps(a.grasps, a.seed)
    if a.mug:
        mugs(a.mug)
    if not a.no_scan:
        scans([int(x) for x in a.scan_seeds.split(",")], a.scan_objects.split(","), a.scan_steps)
    if a.align:
        scan_alignment(a.align.split(","), a.seed)


if __name__ == "__main__":
    main()

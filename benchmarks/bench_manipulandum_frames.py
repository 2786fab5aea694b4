"""How far the perceived pose of a generated manipulandum on the table is from the truth at
``--realism paper`` (the rgbd back-end), and the up direction the frame estimate takes from it.

Per task and manipulandum family, each object is written in a frame of its own and perceived resting
at a configuration's start in a kinematic copy of the task's scene. Printed per task, against the truth's
closest symmetric equivalent: the up error (the world's up in the object frame: what
:func:`~tooluse.core.substitution.frame.up_as_seen` gives the frame estimate), the rotation and the
position error, for ``raw`` (the back-end's estimate), ``axis`` (levelled by the body axis nearest the
vertical, the rule :func:`~tooluse.core.evaluation.perception.level_on_table` had before) and ``level``
(levelled by the mesh's resting poses, the rule now; ``up_as_seen`` applies it too). ``--frames
tilted`` writes each object in its convention frame turned by ``--tilt`` degrees about a horizontal
axis instead of a random frame: a body axis a few degrees off vertical while the object rests level
(what the axis rule gets wrong).

Also per task: how many were seen as a turned-over equivalent (the convention frame upside down, the
frame known), how many the plan still gets upside down after
:func:`~tooluse.core.substitution.evaluate.plan_config` takes the start among the symmetries found in the
mesh's own frame, and how many meshes have the symmetries of their convention frame found in their own.

    nice -n 10 .venv/bin/python benchmarks/bench_manipulandum_frames.py --n 5 --seeds 0,1 [--frames tilted --tilt 4]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tooluse.core import se3
from tooluse.core.evaluation import trial_rng
from tooluse.core.evaluation.perception import level_on_table, manipulandum_body, pose_errors, symmetries
from tooluse.core.evaluation.physics import _quiet_stdout
from tooluse.core.evaluation.realism import realism_profile
from tooluse.core.cli.eval import resolve_perception
from tooluse.core.sim import World
from tooluse.plugins.tasks.substitutes import make_task
from tooluse.plugins.tasks.substitutes.generate import generate


def retilt(man, deg: float, rng: np.random.Generator) -> None:
    """``man`` (in its convention frame) rewritten in that frame turned ``deg`` about a random horizontal axis."""
    a = rng.uniform(0, 2 * np.pi)
    T = se3.transform_from(se3.so3_exp(np.deg2rad(deg) * np.array([np.cos(a), np.sin(a), 0.0])), rng.uniform(-0.02, 0.02, 3))
    inv = se3.inv(T)
    man.T_conv_obj = T
    man.parts = [m.copy().apply_transform(inv) for m in man.parts]
    if man.visual is not None:
        man.visual = man.visual.copy().apply_transform(inv)


def level_by_axis(T_world_obj: np.ndarray, mesh, max_deg: float = 5.0) -> tuple[np.ndarray, float]:
    """The rule ``level_on_table`` had before issue 14's stop 17 (c14p), kept to compare: the body axis
    nearest the vertical made vertical (about the origin), then set on the table."""
    R = np.asarray(T_world_obj, float)[:3, :3]
    k = int(np.argmax(np.abs(R[2])))
    a = R[:, k] * np.sign(R[2, k])
    ang = float(np.degrees(np.arccos(np.clip(a[2], -1.0, 1.0))))
    if ang > max_deg:
        return np.asarray(T_world_obj, float), 0.0
    T = np.array(T_world_obj, dtype=float)
    if ang > 0.0:
        w = np.cross(a, [0.0, 0.0, 1.0])
        T[:3, :3] = se3.so3_exp(w * np.deg2rad(ang) / np.linalg.norm(w)) @ R
    v = np.asarray(mesh.vertices, float) @ T[:3, :3].T + T[:3, 3]
    T[2, 3] -= float(v[:, 2].min())
    return T, ang


def one(task: str, tool, man, perception, robot, seed: int) -> dict:
    st = make_task(task, tool, man)
    cfg = st.sample_config(trial_rng(seed, st.name, 0), robot.workspace)
    with _quiet_stdout():
        world = World(kinematic=True)
    try:
        scene = st.build_scene(world, cfg) or {}
        name, mesh = manipulandum_body(st, scene)
        T_true = world.pose(name)
        est = perception.estimate_object_pose(world, name, mesh).T_world_obj
    finally:
        world.close()
    # the model's symmetries found in its convention frame (the truth the generator knows, not the search in
    # the mesh's own frame that the method uses), carried into its own: the errors count an equivalent pose
    # of a symmetric object as right
    syms = [se3.inv(man.T_conv_obj) @ S @ man.T_conv_obj for S in symmetries(mesh.copy().apply_transform(man.T_conv_obj))]
    T_lev, deg = level_on_table(est, mesh, 0.0)
    T_old, deg_old = level_by_axis(est, mesh)
    up_true = [(T_true @ S)[:3, :3].T @ np.array([0.0, 0.0, 1.0]) for S in syms]
    def up_err(T: np.ndarray) -> float:  # the world's up in the object frame, estimated against the truth
        u = T[:3, :3].T @ np.array([0.0, 0.0, 1.0])
        return min(float(np.degrees(np.arccos(np.clip(u @ w, -1, 1)))) for w in up_true)

    # what the plan gets (the frame known, to isolate the choice among equivalents): the convention frame
    # as seen, upside down when the fit is a turned-over equivalent, and as plan_config takes it among the
    # symmetries found in the mesh's own frame (stop 18: in frames of its geometry; before, none in a random frame)
    from tooluse.core.substitution.evaluate import plan_config

    own = symmetries(mesh)
    planned = plan_config(cfg, T_lev, man.T_conv_obj, own).manipulandum_start.matrix()
    return {"family": man.family, "raw": pose_errors(est, T_true, syms) + (up_err(est),),
            "flip_seen": bool((T_lev @ se3.inv(man.T_conv_obj))[2, 2] < 0), "flip_planned": bool(planned[2, 2] < 0),
            "own_symmetries": len(own), "conv_symmetries": len(syms),
            "level": pose_errors(T_lev, T_true, syms) + (up_err(T_lev),),
            "axis": pose_errors(T_old, T_true, syms) + (up_err(T_old),), "axis_deg": deg_old,
            "level_deg": deg}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", default="knock,stir,push,scoop,cut")
    ap.add_argument("--n", type=int, default=5, help="manipulanda per task and seed")
    ap.add_argument("--seeds", default="0,1,2", help="generator seeds 10000 + s")
    ap.add_argument("--frames", default="random", choices=("random", "tilted"))
    ap.add_argument("--tilt", type=float, default=3.0, help="degrees, with --frames tilted")
    args = ap.parse_args()
    from tooluse.plugins.robots import ur5e

    robot = ur5e.create()
    perception = resolve_perception(realism_profile("paper").perception)
    t0 = time.process_time()
    for task in args.tasks.split(","):
        rows = []
        for s in map(int, args.seeds.split(",")):
            pairs = generate(task, args.n, 10_000 + s, random_manipulanda=args.frames == "random")
            for i, (tool, man) in enumerate(pairs):
                if args.frames == "tilted":
                    retilt(man, args.tilt, np.random.default_rng([s, i, 7]))
                try:
                    rows.append(one(task, tool, man, perception, robot, s))
                except Exception as exc:  # not found: a figure
                    rows.append({"family": man.family, "failed": str(exc)[:80]})
        ok = [r for r in rows if "raw" in r]
        for key in ("raw", "axis", "level"):
            E = np.array([r[key] for r in ok])
            print(f"{task:6s} {key:5s} n={len(ok)}/{len(rows)}  up error deg median {np.median(E[:, 3]):.2f} max {E[:, 3].max():.2f}"
                  f"  rotation deg median {np.median(E[:, 1]):.2f} max {E[:, 1].max():.2f}"
                  f"  position mm median {np.median(E[:, 0]):.2f} max {E[:, 0].max():.2f}"
                  + (f"  levelled {sum(r[key + '_deg'] > 0 for r in ok)}/{len(ok)}" if key != "raw" else ""))
        print(f"{task:6s} seen upside down (frame known) {sum(r['flip_seen'] for r in ok)}/{len(ok)}, planned upside down "
              f"{sum(r['flip_planned'] for r in ok)}/{len(ok)}; symmetries found in the mesh's frame equal to the "
              f"convention frame's: {sum(r['own_symmetries'] == r['conv_symmetries'] for r in ok)}/{len(ok)}")
        for r in rows:
            if "raw" in r:
                print(f"    {r['family']:14s} " + " | ".join(
                    f"{k} up {r[k][3]:5.2f} rot {r[k][1]:6.2f} pos {r[k][0]:6.2f}" + (f" (turned {r[k + '_deg']:.2f})" if k != "raw" else "")
                    for k in ("raw", "axis", "level")))
            else:
                print(f"    {r['family']:14s} {r['failed']}")
    print(f"CPU {time.process_time() - t0:.0f} s")


if __name__ == "__main__":
    main()

"""Star 2 figures: alignment time per pair, partial-view vs full-model alignment, substitute trials.

Run: ``python benchmarks/bench_star2.py [--tasks knock,stir,push,scoop,cut] [--trials 10] [--seed 0]
[--skip-eval] [--out star2-bench]``. Prints the figures (and writes results.json and one alignment
picture per pair under ``--out``); no assertions.

``--generated N --seeds K`` (issue 14) measures generated substitutes instead of the catalogue: see
:func:`generated`; with ``--ray ADDRESS`` each substitute is a task on that Ray cluster (the same rows).

* **time**: median over the 15 pairs of :func:`~tooluse.core.substitution.align.align` (steps
  1-3, the tool's and the manipulandum's), and separately of preparing a cloud (sampling and
  the SDF segmentation sweep, once per object) and of the whole ``substitute_skill``.
* **partial**: each substitute tool seen by one simulated depth camera (``depth_view``), aligned
  from that cloud alone, compared with the full-model alignment: the angle between the two
  rotations and how far apart they put the source's contact centre on the substitute (mm).
* **eval**: per pair, ``--trials`` trials on UR5e of the method (the substitute skill) and of
  the baseline (a random contact area and contact pose on the substitutes), seed fixed.
"""

from __future__ import annotations

import argparse
import json
import statistics
import time
from pathlib import Path

import numpy as np
import trimesh
from figures import record

from tooluse.core import se3
from tooluse.core.substitution._geometry import DEFAULT
from tooluse.core.substitution.align import Cloud, align
from tooluse.core.substitution.evaluate import baseline_skill, evaluate_substitute
from tooluse.core.substitution.partial import depth_view
from tooluse.core.substitution.plot import plot_alignment
from tooluse.core.substitution.skill import substitute_skill
from tooluse.core.tristar import learn_skill
from tooluse.plugins.tasks.substitutes import held_points, make_task, source_meshes, substitutes


def _fmt(run) -> str:
    s = run.summary()
    seen = f", {s['not_perceived']} not perceived" if s.get("not_perceived") else ""
    if s["mean"] is None:
        return f"unreachable ({s['unreachable']}/{s['trials']}{seen})"
    return f"{s['mean']:7.3g} ± {s['sd']:<6.2g} ({s['successes']}/{s['trials']}{seen})"


def reframed(task: str, role: str, obj0, seed: int, i: int, k: int):
    """Generated substitute ``i``'s ``role`` ("tool" or "manipulandum") as alignment seed ``k`` sees it:
    ``obj0`` itself for k = 0, else the same object written in another random frame (drawn from
    ``seed``, ``i`` and ``k``), as a scanned mesh arrives."""
    from tooluse.plugins.tasks.substitutes.generate import build

    if k == 0:
        return obj0
    if role == "tool":
        return build(task, "tool", obj0.family, obj0.params, obj0.name,
                     int(np.random.default_rng([seed, i, k, 99]).integers(2**31)))
    return build(task, "manipulandum", obj0.family, obj0.params, obj0.name,
                 int(np.random.default_rng([seed, i, k, 98]).integers(2**31)), True)


def same_answer(points: np.ndarray, As: list[np.ndarray], grasp: np.ndarray, tol_m: float = 0.005) -> bool:
    """Whether alignments ``As`` (each mapping the tool's convention frame into the source's) put the
    substitute's surface ``points`` (convention frame) in the same place: the mean nearest-point
    distance between every two placements under ``tol_m`` (5 mm: resampling the clouds alone moves
    a placement 1-2 mm; the flips seen were 13-30 mm), and the point held (``grasp``, the first
    grasp's tool origin) within 2 ``tol_m``. A half-turn of a round bar about its handle places the
    same surface and the same grip: the same answer; a chopstick turned end over end places the
    same surface but puts the held end in the bowl: not."""
    from scipy.spatial import cKDTree

    placed = [points @ A[:3, :3].T + A[:3, 3] for A in As]
    held = [A[:3, :3] @ grasp + A[:3, 3] for A in As]
    for i in range(len(placed)):
        for j in range(i + 1, len(placed)):
            d = cKDTree(placed[j]).query(placed[i])[0]
            if float(d.mean()) > tol_m or np.linalg.norm(held[i] - held[j]) > 2 * tol_m:
                return False
    return True


def right_answer(task: str, tool, P: np.ndarray) -> bool | None:
    """Whether an alignment puts the generated ``tool``'s functional part where the source's is, from
    its ground truth (never seen by the alignment); ``P`` maps the tool's convention frame into the
    source tool's frame. Symmetry-aware by construction: either face of a double-faced mallet and
    either edge of a dagger count (not either end of a stick: one end is held). ``None`` where there is no truth (push).

    * knock: the source's face centre within 1 cm of a striking face's centre, the face's outward
      normal within 30 degrees of the source's (+z);
    * stir: the tip (the end away from the grasp, a stick's too) within 3 cm of the source's tip;
    * scoop: the point 1 cm above the source's floor centre inside the substitute's cup;
    * cut: an edge's middle within 1 cm of the source edge's line, parallel within 20 degrees."""
    from tooluse.plugins.tasks import cut, knock, scoop, stir

    inv = se3.inv(P)
    to_conv = lambda q: inv[:3, :3] @ np.asarray(q, float) + inv[:3, 3]  # noqa: E731
    t = tool.truth
    if task == "knock":
        n = inv[:3, :3] @ np.array([0.0, 0.0, 1.0])
        q = to_conv(knock.FACE)
        return any(np.linalg.norm(q - np.array([x, 0.0, z])) <= 0.01 and sgn * n[2] >= np.cos(np.deg2rad(30))
                   for x, z, sgn in t["faces"])
    if task == "stir":
        src_tip = np.array([0.0, 0.0, stir.TIP_Z])
        return bool(np.linalg.norm(P[:3, :3] @ t["tip"] + P[:3, 3] - src_tip) <= 0.03)
    if task == "scoop":
        return bool(t["inside"](to_conv([scoop.BOWL_X_M, 0.0, scoop.FLOOR_Z_M - 0.01])[None])[0])
    if task == "cut":
        a, b = cut.EDGE
        d = (b - a) / np.linalg.norm(b - a)
        for ea, eb in t["edges"]:
            m = P[:3, :3] @ ((ea + eb) / 2) + P[:3, 3]
            e = P[:3, :3] @ (eb - ea)
            off = (m - a) - ((m - a) @ d) * d
            if np.linalg.norm(off) <= 0.01 and abs(e @ d) / np.linalg.norm(e) >= np.cos(np.deg2rad(20)):
                return True
        return False
    return None


_ROBOT: list = []  # the robot of a process that runs substitutes for :func:`generated` (made once)
SETTINGS: list = [DEFAULT]  # the alignment's settings of this process (``--canonical-clouds``; not on --ray nodes)
_PERCEPTION: dict = {}  # the perception back-end of a process, per realism profile (made once)


def perception_for(realism: str):
    """The perception back-end trials plan with at ``realism`` (None at ``ideal``: the true poses)."""
    from tooluse.core.cli.eval import resolve_perception
    from tooluse.core.evaluation.realism import realism_profile

    if realism not in _PERCEPTION:
        _PERCEPTION[realism] = resolve_perception(realism_profile(realism).perception)
    return _PERCEPTION[realism]


def learn(task_obj, args):
    """The source skill from ``--seed``'s 20 demonstrations, taught with the profile's noise at ``paper``."""
    from tooluse.core.evaluation.realism import realism_profile, teach

    demos = task_obj.demonstrate(20, args.seed)
    return learn_skill(teach(demos, realism_profile(args.realism), args.seed))


def manipulandum_frame(task: str, st, sm_mesh, man, args, robot) -> tuple[np.ndarray, dict]:
    """The method's estimate of the substitute manipulandum's frame (``T_conv_obj``, never read from
    ``man``): its mesh aligned to the source manipulandum (:func:`~tooluse.core.substitution.frame.estimate_frame`)
    with the up direction it is seen resting in (trial 0's configuration, perceived at ``--realism``:
    the body's true pose at ideal). ``--man-frame raw`` takes the mesh's own frame for the convention's
    (the identity: the bug random-frame manipulanda expose). ``--man-frame known`` (the default with
    ``--convention-manipulanda``, refused without): the frame is the convention's and known (None:
    planning as before issue 14's stop 17, the reference). The record holds the estimate's error against
    the truth, for the report only."""
    from tooluse.core.evaluation import trial_rng
    from tooluse.core.errors import TaskFailed
    from tooluse.core.evaluation.perception import resting_downs
    from tooluse.core.substitution.frame import estimate_frame, up_as_seen

    if args.man_frame == "known":
        return None, {"up_error_deg": 0.0, "origin_error_mm": 0.0}
    if args.man_frame == "raw":
        T_est, rec = np.eye(4), {}
    else:
        cfg = st.sample_config(trial_rng(args.seed, st.name, 0), robot.workspace)
        try:
            up, seen = up_as_seen(st, cfg, perception_for(args.realism)), True
        except TaskFailed:  # not found: the prior alone, its most probable rest (its trials then fail or not by themselves)
            up, seen = -resting_downs(man.mesh())[0][0], False
        T_est, rec = estimate_frame(sm_mesh, man.mesh(), up)
        rec["up_seen"] = seen
    # the truth, for the report: against the closest of its symmetric equivalents (the convention-frame
    # mesh's symmetries, which the axis test finds there), a symmetric block seen the other way up being right
    from tooluse.core.evaluation.perception import symmetries

    conv = man.mesh().copy().apply_transform(man.T_conv_obj)
    Ds = [T_est @ se3.inv(man.T_conv_obj) @ S for S in symmetries(conv)]
    D = max(Ds, key=lambda E: (round(float(E[2, 2]), 9), -float(np.linalg.norm(E[:3, 3]))))
    rec.update({"up_error_deg": float(np.degrees(np.arccos(np.clip(D[2, 2], -1.0, 1.0)))),
                "origin_error_mm": float(np.linalg.norm(D[:3, 3]) * 1000.0)})
    return T_est, rec


def one_generated(task: str, i: int, tool0, man0, skill, args, robot=None) -> dict:
    """One generated substitute pair of :func:`generated`: its ``--seeds`` alignments (each with the
    tool and the manipulandum in another random frame), their physics trials and the baseline's; the row
    of figures. ``robot``: the UR5e to run on (None: one made in this process, as on a Ray node)."""
    if robot is None:
        if not _ROBOT:
            from tooluse.plugins.robots import ur5e

            _ROBOT.append(ur5e.create())
        robot = _ROBOT[0]
    st_mesh, sm_mesh = source_meshes(task)
    placements, times, cpu, runs, res, frames = [], [], [], [], None, []
    random_man = not np.allclose(man0.T_conv_obj, np.eye(4))
    for k in range(args.seeds):
        tool = reframed(task, "tool", tool0, args.seed, i, k)
        man = man0 if not random_man else reframed(task, "manipulandum", man0, args.seed, i, k)
        st = make_task(task, tool, man)
        T_est, frame_rec = manipulandum_frame(task, st, sm_mesh, man, args, robot)
        frames.append(frame_rec)
        held = held_points(task, tool) if args.grasp_cue else None  # where each is held
        sub_man = man.mesh() if T_est is None else man.mesh().copy().apply_transform(T_est)  # in the frame estimated
        res = substitute_skill(skill, st_mesh, tool.mesh(), sm_mesh, sub_man, tool.name, man.name, seed=k, held=held,
                               settings=SETTINGS[0])
        times.append(res.tool.time_s + (res.manipulandum.time_s if res.manipulandum is not None else 0.0))
        cpu.append(res.tool.cpu_s + (res.manipulandum.cpu_s if res.manipulandum is not None else 0.0))
        placements.append(res.T_srctool_subtool @ se3.inv(tool.T_conv_obj))  # conv frame -> source frame
        if not args.skip_eval:
            runs.append(evaluate_substitute(st, robot, res.skill, args.trials, args.seed, "method",
                                            perception=perception_for(args.realism), T_conv_man_est=T_est))
    pts = trimesh.sample.sample_surface(tool0.mesh().copy().apply_transform(tool0.T_conv_obj), 600, seed=0)[0]
    right = [right_answer(task, tool0, Pk) for Pk in placements]
    row = {"task": task, "tool": tool0.name, "family": tool0.family, "tags": list(tool0.tags), "manipulandum": man0.name,
           "manipulandum_family": man0.family, "manipulandum_frames": frames,
           "same_on_all": same_answer(np.asarray(pts), placements, se3.inv(tool0.grasps[0] @ se3.inv(tool0.T_conv_obj))[:3, 3]),
           "align_s": times, "align_cpu_s": cpu,
           "right": right, "right_on_all": None if right[0] is None else all(right)}
    if runs:
        base = evaluate_substitute(st, robot, res.skill, args.trials, args.seed, "baseline",  # the last alignment's frames
                                   baseline=lambda rng, r=res: baseline_skill(r, rng), perception=perception_for(args.realism),
                                   T_conv_man_est=T_est)
        ok = [t.result.success for r in runs for t in r.trials]
        vals = [t.result.value for r in runs for t in r.trials if t.result.reachable]
        row.update({"success_rate": float(np.mean(ok)),
                    "per_alignment_success": [r.summary()["successes"] / max(1, args.trials) for r in runs],
                    "mean_metric": float(np.mean(vals)) if vals else None,
                    "not_perceived": sum(r.summary().get("not_perceived", 0) for r in runs),
                    "baseline_success_rate": float(np.mean([t.result.success for t in base.trials])),
                    "baseline_metric": float(np.mean([t.result.value for t in base.trials if t.result.reachable] or [np.nan])),
                    "unit": runs[0].unit})
        mix = [t.result.details["mixing_index"] for r in runs for t in r.trials if "mixing_index" in t.result.details]
        if mix:  # the stir's: each trial's mixing index (success needs the source's 0.6)
            row["mixing_index"] = [round(float(m), 3) for m in mix]
    return row


def _print_row(row: dict) -> None:
    print(f"  {row['task']:6s} {row['family']:14s} {row['manipulandum_family']:16s} same={row['same_on_all']!s:5s} "
          f"right={row['right']} align {statistics.median(row['align_s']):.2f} s (CPU {statistics.median(row['align_cpu_s']):.2f} s)"
          + (f" method {row['success_rate']:.2f} {row['per_alignment_success']} metric {row['mean_metric']}"
             f" baseline {row['baseline_success_rate']:.2f}"
             + (f" ({row['not_perceived']} trials not perceived)" if row.get("not_perceived") else "")
             + (f" mixing {' '.join(f'{m:.2f}' for m in row['mixing_index'])}" if row.get("mixing_index") else "")
             if "success_rate" in row else ""), flush=True)


def generated(args, robot) -> list[dict]:
    """Per task: the skill learned once (``--seed``'s demonstrations); ``--generated N`` substitute pairs
    generated with a fresh seed (``10_000 + --seed``, never one the families were looked at with). Each
    substitute tool is aligned ``--seeds K`` times: alignment seed k = 0 .. K-1 *and* the same tool
    written in a different random frame each time (k = 0: the generated frame; a scan never arrives
    twice in one frame; the alignment ignores the seed since issue 14, so the frames are what can
    still flip it). Each alignment is run ``--trials`` times in physics (the substitutes plugin's
    evaluators on the generated ground truth, the source task's thresholds), and the section 3.3.2
    baseline (a random contact area and pose) ``--trials`` times per substitute. Prints per task the
    success rate over substitutes (a substitute succeeds when most of its method trials do), the
    mean metric, the share of substitutes whose alignment is the same on all K (:func:`same_answer`,
    compared in the tool's own convention frame), the baseline, and the alignment time (steps 1-3,
    tool and manipulandum)."""
    from tooluse.plugins.tasks.substitutes.generate import generate

    rows, calls = [], []
    for task in args.tasks.split(","):
        pairs = generate(task, args.generated, 10_000 + args.seed, random_manipulanda=not args.convention_manipulanda)
        skill = learn(make_task(task, *pairs[0]).task, args)
        calls += [(task, i, tool0, man, skill, args) for i, (tool0, man) in enumerate(pairs)
                  if args.only is None or i in args.only]
    if args.ray:  # one substitute a task on the cluster, rows printed as they arrive, kept in order
        from tooluse.core.evaluation.parallel import ray_map

        rows = ray_map(one_generated, calls, args.ray, on_result=lambda _i, row: _print_row(row))
    else:
        for c in calls:
            rows.append(one_generated(*c, robot=robot))
            _print_row(rows[-1])
    print(f"\ngenerated substitutes: N = {args.generated} per task (seed {10_000 + args.seed}), K = {args.seeds} alignments each "
          f"(seeds 0..{args.seeds - 1}, each in another random frame), {args.trials} trials per alignment, realism {args.realism}, "
          f"manipulanda in {'the convention frame' if args.convention_manipulanda else 'random frames'}, "
          f"their frame {'taken raw (identity)' if args.man_frame == 'raw' else args.man_frame}")
    print(f"{'task':6s} {'success over subs':>17s} {'mean metric':>12s} {'same on all K':>13s} {'right on all K':>14s} "
          f"{'baseline succ.':>14s} {'baseline metric':>15s} {'align median s':>14s} {'CPU median s':>12s}")
    for task in args.tasks.split(","):
        R = [r for r in rows if r["task"] == task]
        same = np.mean([r["same_on_all"] for r in R])
        rights = [r["right_on_all"] for r in R if r["right_on_all"] is not None]
        right = f"{np.mean(rights):14.2f}" if rights else f"{'-':>14s}"
        t_med = statistics.median([t for r in R for t in r["align_s"]])
        c_med = statistics.median([t for r in R for t in r["align_cpu_s"]])
        up_err = [f["up_error_deg"] for r in R for f in r["manipulandum_frames"]]
        org_err = [f["origin_error_mm"] for r in R for f in r["manipulandum_frames"]]
        print(f"{task:6s} manipulandum frame estimate vs the truth: up error median {np.median(up_err):.2f} max "
              f"{max(up_err):.2f} deg, origin error median {np.median(org_err):.1f} max {max(org_err):.1f} mm")
        if "success_rate" in R[0]:
            succ = np.mean([r["success_rate"] > 0.5 for r in R])
            metric = np.nanmean([r["mean_metric"] if r["mean_metric"] is not None else np.nan for r in R])
            b_succ = np.mean([r["baseline_success_rate"] for r in R])
            b_metric = np.nanmean([r["baseline_metric"] for r in R])
            print(f"{task:6s} {succ:17.2f} {metric:12.3g} {same:13.2f} {right} {b_succ:14.2f} {b_metric:15.3g} {t_med:14.2f} {c_med:12.2f}")
            per_k = np.array([r["per_alignment_success"] for r in R]).mean(axis=0)  # per alignment k, over substitutes
            print(f"{task:6s} trial success per alignment k: {', '.join(f'{v:.2f}' for v in per_k)} (SD {per_k.std():.2f})")
        else:
            print(f"{task:6s} {'-':>17s} {'-':>12s} {same:13.2f} {right} {'-':>14s} {'-':>15s} {t_med:14.2f} {c_med:12.2f}")
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", default="knock,stir,push,scoop,cut")
    ap.add_argument("--trials", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip-eval", action="store_true")
    ap.add_argument("--generated", type=int, default=0, help="measure N generated substitutes per task instead of the catalogue")
    ap.add_argument("--seeds", type=int, default=3, help="alignment seeds per generated substitute (with --generated)")
    ap.add_argument("--only", type=lambda v: [int(x) for x in v.split(",")], default=None,
                    help="with --generated: only these substitutes (indices 0..N-1, comma-separated; the same objects and frames)")
    ap.add_argument("--grasp-cue", action="store_true", help="give the alignment where each tool is held (catalogue and --generated)")
    ap.add_argument("--ray", default=None, help="with --generated: one task per substitute on the Ray cluster at ADDRESS")
    ap.add_argument("--realism", default="ideal", choices=("ideal", "paper"),
                    help="paper: the skill taught with the rgbd cameras' noise, every trial (method and baseline) "
                         "planned with the substitutes' poses the rgbd cameras perceive")
    ap.add_argument("--convention-manipulanda", action="store_true",
                    help="with --generated: the manipulanda in the task's convention frame (before issue 14's stop 17)")
    ap.add_argument("--man-frame", default=None, choices=("estimated", "raw", "known"),
                    help="with --generated: the manipulandum's frame as the method estimates it (aligned to the source, "
                         "up as seen on the table; the default), its mesh's raw frame taken as the convention's (the bug; "
                         "a check), or known (only with --convention-manipulanda, its default: the reference)")
    ap.add_argument("--scale-rule", default=None, choices=("cavity", "longest"),
                    help="the functional scale of non-pose-based skills (core.substitution.skill.SCALE_RULE; default the "
                         "library's, cavity); longest: the paper's longest-side rule, as before issue 14's stop 20 (this "
                         "process only, not --ray nodes)")
    ap.add_argument("--canonical-clouds", action="store_true",
                    help="with --generated: clouds in each mesh's canonical frame (AlignSettings.canonical_clouds; "
                         "this process only, not --ray nodes)")
    ap.add_argument("--out", type=Path, default=Path("star2-bench"))
    args = ap.parse_args()
    if args.canonical_clouds:
        import dataclasses

        SETTINGS[0] = dataclasses.replace(DEFAULT, canonical_clouds=True)
    if args.scale_rule:
        from tooluse.core.substitution import skill as skill_mod

        skill_mod.SCALE_RULE = args.scale_rule
    if args.man_frame is None:
        args.man_frame = "known" if args.convention_manipulanda else "estimated"
    if args.man_frame == "known" and not args.convention_manipulanda:
        ap.error("--man-frame known needs --convention-manipulanda (a random frame is never known to the method)")
    args.out.mkdir(parents=True, exist_ok=True)
    if args.generated:
        from tooluse.plugins.robots import ur5e

        rows = generated(args, ur5e.create())
        (args.out / "generated.json").write_text(json.dumps(rows, indent=1, default=float) + "\n")
        print(f"results -> {args.out / 'generated.json'}")
        return
    from tooluse.plugins.robots import ur5e

    robot = ur5e.create()
    align_ms, prep_ms, total_s, partial_rows, eval_rows, results = [], [], [], [], [], []
    for task in args.tasks.split(","):
        st_mesh, sm_mesh = source_meshes(task)
        pairs = substitutes(task)
        demo_task = make_task(task, *pairs[0]).task
        skill = learn(demo_task, args)
        for k, (tool, man) in enumerate(pairs):
            t0 = time.perf_counter()
            res = substitute_skill(skill, st_mesh, tool.mesh(), sm_mesh, man.mesh(), tool.name, man.name, seed=args.seed,
                                   held=held_points(task, tool) if args.grasp_cue else None)
            total_s.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            Cloud.from_mesh(tool.mesh(), seed=args.seed)
            prep_ms.append((time.perf_counter() - t0) * 1000)
            t0 = time.perf_counter()
            align(res.clouds["src_tool"], res.clouds["sub_tool"], res.src_tool_contact, seed=args.seed)
            align_ms.append((time.perf_counter() - t0) * 1000)
            if res.manipulandum is not None:
                align_ms[-1] += res.manipulandum.time_s * 1000
            plot_alignment(res, args.out / f"align_{task}_{k}.png", f"{task}: {tool.name} + {man.name}")
            # one depth view of the substitute tool, aligned from that partial cloud alone
            pts, eye = depth_view(tool.mesh(), seed=args.seed)
            part = substitute_skill(skill, st_mesh, Cloud.from_points(pts, viewpoint=eye), sm_mesh, man.mesh(),
                                    tool.name, man.name, seed=args.seed)
            A, B = res.T_srctool_subtool, part.T_srctool_subtool
            c_src = res.clouds["src_tool"].points[res.src_tool_contact].mean(axis=0)
            d_mm = float(np.linalg.norm((se3.inv(A) @ np.append(c_src, 1))[:3] - (se3.inv(B) @ np.append(c_src, 1))[:3]) * 1000)
            rot_deg = float(np.degrees(se3.rotation_angle(A[:3, :3].T @ B[:3, :3])))
            partial_rows.append((task, tool.name, len(pts), rot_deg, d_mm))
            row = {"task": task, "tool": tool.name, "manipulandum": man.name, "tool_step": res.tool.step,
                   "functional_scale": res.functional_scale, "partial_points": len(pts),
                   "partial_rotation_deg": rot_deg, "partial_contact_mm": d_mm}
            if not args.skip_eval:
                wt = make_task(task, tool, man)
                for cond in ("method", "baseline"):
                    run = evaluate_substitute(wt, robot, res.skill, args.trials, args.seed, cond,
                                              baseline=lambda rng, r=res: baseline_skill(r, rng),
                                              perception=perception_for(args.realism))
                    row[cond] = run.to_json()["summary"]
                    row[cond + "_values"] = [t.result.value if t.result.reachable else None for t in run.trials]
                    eval_rows.append((task, f"{tool.name} + {man.name}", cond, run.metric, run.unit, _fmt(run)))
                    print(f"  {task:6s} {tool.name + ' + ' + man.name:34s} {cond:8s} {_fmt(run)}", flush=True)
            results.append(row)
    print(f"\nalignment (steps 1-3, tool + manipulandum), median of {len(align_ms)} pairs: "
          f"{statistics.median(align_ms):.0f} ms (max {max(align_ms):.0f} ms)")
    print(f"cloud preparation (sampling + SDF segmentation sweep, per object), median: {statistics.median(prep_ms):.0f} ms")
    print(f"whole substitute_skill (4 clouds, contacts, 2 alignments), median: {statistics.median(total_s):.2f} s")
    print("\npartial view (one simulated depth camera) vs full model, substitute tools:")
    print(f"{'task':6s} {'tool':20s} {'points':>6s} {'rotation deg':>12s} {'contact mm':>10s}")
    for t, n, pts, r, d in partial_rows:
        print(f"{t:6s} {n:20s} {pts:6d} {r:12.1f} {d:10.1f}")
    rots, ds = [r[3] for r in partial_rows], [r[4] for r in partial_rows]
    print(f"median: rotation {statistics.median(rots):.1f} deg, contact {statistics.median(ds):.1f} mm")
    if eval_rows:
        print(f"\nsubstitute trials on UR5e, {args.trials} per pair and condition, seed {args.seed}, realism {args.realism}: "
              "mean ± SD (successes/trials)")
        for r in eval_rows:
            print(f"{r[0]:6s} {r[1]:34s} {r[2]:8s} {r[3]} ({r[4]}): {r[5]}")
    record("bench_star2", "alignment per pair (tool + manipulandum), median", statistics.median(align_ms), "ms",
           "whole substitute_skill (its anchor: the call it is part of)", 1000 * statistics.median(total_s))
    record("bench_star2", "partial-view alignment: contact centre off the full model's, median", statistics.median(ds),
           "mm", "full-model alignment (0 by definition)", None, f"rotation {statistics.median(rots):.1f} deg")
    for cond in ("method",) if eval_rows else ():
        ok = {c: [r for r in results if c in r] for c in ("method", "baseline")}
        succ = {c: sum(r[c]["successes"] for r in v) for c, v in ok.items()}
        n = sum(r["method"]["trials"] for r in ok["method"])
        record("bench_star2", f"substitute trials succeeded ({n} per condition)", succ["method"], "trials",
               "section 3.3.2's random-contact baseline", succ["baseline"])
    (args.out / "results.json").write_text(json.dumps(results, indent=1, default=float) + "\n")
    print(f"\nresults and pictures -> {args.out}")


if __name__ == "__main__":
    main()

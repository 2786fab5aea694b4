"""Where the substitute stir runs in its container: the planned circle against the cavity and the beads (issue 14).

No physics. For each generated stir pair (``--generated N`` from generator seed ``10_000 + --seed``, as
``bench_star2.py`` makes them, alignment k = 0 and the manipulandum's frame estimated as there, ideal
perception) the substitute skill is made and applied, and the tool's planned path is measured in the
substitute's true convention frame against its inside (``tooluse.core.substitution.container`` of its convex
parts, what physics has and the stir's judge uses) and against the beads the judge lays on its floor:

* ``s``: Star 2's functional scale; ``R_in``: the cavity's inner radius at the beads' height (the median over
  the directions; a square box's is its half side, its corners reach further); ``R_beads``: the bead layer's
  outer radius (bead centres), ``n``: the beads that fit;
* ``r_c``: the planned tip circle's radius about the cavity's axis (the mean distance of the tip from the
  axis), ``off``: the planned circle's centre off the cavity's axis, ``h``: the tip's height above the floor;
* ``band``: the radii the tool's body sweeps through the beads' layer (floor to floor + one bead diameter),
  ``hit``: the share of the beads whose centre lies within a bead radius of that band (the beads the tool
  runs through), ``clear``: the narrowest gap left between the tool and the wall at the beads' height.

``--bowls R1,R2,...`` runs physics instead (``--trials`` trials per bowl, the substitutes plugin's stir judged by
the source's criterion): one tool (``--tool src``, a generated spatula of the source's blade, 3 x 3.5 cm; or
``gen:SEED:I``, tool I of the generator's set at SEED) in generated round bowls of those inner radii (m),
5 cm high, in the convention frame, with ``--rule`` and ``--rule unit`` (no scaling, the stir's own 3 cm):
whether a stir fails in a wide bowl because of its scale.
``nice -n 10 .venv/bin/python benchmarks/bench_stir_scale.py --bowls 0.045,0.055,0.068 --trials 4 --rule unit``

The source (the spatula in the task's own bowl, the source skill) is printed first as the reference: it
runs a 3 cm blade radially through a 4.6 cm bead layer, meeting almost every bead. ``--rule`` picks the
scale rule (``longest``: the ratio of the manipulanda's longest box sides, before issue 14's stop 20;
``cavity``: the default, the cavity's inner size) so the two can be compared on the same substitutes:
``nice -n 10 .venv/bin/python benchmarks/bench_stir_scale.py --generated 5 --seed 0 --rule longest``
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import trimesh

from tooluse.core import se3
from tooluse.core.documents import Pose, TaskConfig, TaskParams
from tooluse.core.substitution import skill as skill_mod
from tooluse.core.substitution.skill import substitute_skill
from tooluse.core.tristar import apply_skill

HERE = Path(__file__).parent


def _bench():
    spec = importlib.util.spec_from_file_location("bench_star2", HERE / "bench_star2.py")
    mod = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(HERE))
    spec.loader.exec_module(mod)
    return mod


def planned_tool_poses(skill, circles: int = 1) -> np.ndarray:
    """(N, 4, 4) ``T_man_tool`` of the functional part of the skill's first candidate (the manipulandum at
    the origin)."""
    cfg = TaskConfig(manipulandum_start=Pose.from_matrix(np.eye(4)), manipulandum_goal=Pose.from_matrix(np.eye(4)),
                     params=TaskParams(circles=circles))
    c = apply_skill(skill, cfg).candidates[0]
    return c.poses[c.functional_slice()]


def measure(poses: np.ndarray, tip: np.ndarray, tool_mesh: trimesh.Trimesh, T_conv_plan: np.ndarray, judge) -> dict:
    """The figures of the module docstring for the planned ``poses`` (``T_plan_tool``, the frame the skill was
    planned in) of a tool whose tip is ``tip`` (tool frame), ``T_conv_plan`` taking that frame to the
    judged container's, ``judge`` the stir task judging it."""
    from tooluse.plugins.tasks.stir import TRACER_R

    box = judge.container()
    P, _ = judge.bead_layout()
    T = np.einsum("ij,njk->nik", T_conv_plan, poses)
    tips = T[:, :3, :3] @ tip + T[:, :3, 3]
    d = tips[:, :2] - box.centre
    r_tip = np.hypot(d[:, 0], d[:, 1])
    fit = np.linalg.lstsq(np.c_[2 * tips[:, :2], np.ones(len(tips))], (tips[:, :2] ** 2).sum(axis=1), rcond=None)[0]
    off = float(np.linalg.norm(fit[:2] - box.centre))
    z0, z1 = box.floor, box.floor + 2 * TRACER_R
    S = np.asarray(trimesh.sample.sample_surface_even(tool_mesh, 4000, seed=0)[0])
    W = np.einsum("nij,kj->nki", T[:, :3, :3], S) + T[:, None, :3, 3]
    W = W.reshape(-1, 3)
    layer = W[(W[:, 2] >= z0) & (W[:, 2] <= z1)]
    bead_r = np.hypot(*(P[:, :2] - box.centre).T)
    zb = box.floor + TRACER_R
    r_in = float(np.median(box.radii[np.argmin(np.abs(box.levels - zb))]))
    if len(layer):
        q = layer[:, :2] - box.centre
        rr, aa = np.hypot(q[:, 0], q[:, 1]), np.arctan2(q[:, 1], q[:, 0])
        band = (float(rr.min()), float(rr.max()))
        hit = float(np.mean((bead_r >= band[0] - TRACER_R) & (bead_r <= band[1] + TRACER_R)))
        clear = float(np.min(box.wall_radius(aa, np.full(len(aa), zb)) - rr))
    else:
        band, hit, clear = (np.nan, np.nan), 0.0, np.nan
    return {"R_in": r_in, "R_beads": float(bead_r.max()), "n": len(P), "r_c": float(r_tip.mean()), "off": off,
            "h": float(tips[:, 2].min() - box.floor), "band": band, "hit": hit, "clear": clear}


def _row(name: str, s: float, m: dict) -> str:
    cm = lambda v: f"{100 * v:5.2f}"  # noqa: E731
    return (f"{name:28s} s {s:5.3f}  R_in {cm(m['R_in'])}  R_beads {cm(m['R_beads'])} n {m['n']:2d}  r_c {cm(m['r_c'])}"
            f"  off {cm(m['off'])}  h {cm(m['h'])}  band {cm(m['band'][0])}-{cm(m['band'][1])}  hit {m['hit']:.2f}"
            f"  clear {cm(m['clear'])} cm")


def bowls(args) -> None:
    """The ``--bowls`` physics runs (see the module docstring)."""
    from tooluse.core.substitution.evaluate import evaluate_substitute
    from tooluse.core.tristar import learn_skill
    from tooluse.plugins.robots import ur5e
    from tooluse.plugins.tasks import stir
    from tooluse.plugins.tasks.substitutes import held_points, make_task, source_meshes
    from tooluse.plugins.tasks.substitutes.generate import build, generate

    if args.rule == "unit":
        skill_mod.functional_scale = lambda a, b, boxes=None: 1.0
    skill = learn_skill(stir.TASK.demonstrate(20, args.seed))
    st, sm = source_meshes("stir")
    robot = ur5e.create()
    if args.tool == "src":
        tool = build("stir", "tool", "spatula", {"handle_m": stir.HANDLE_M, "handle_r": 0.006, "a": 0.0125, "b": 0.004,
                                                 "c": 0.0125}, "source-like-spatula", 7)
    else:
        _, gs, gi = args.tool.split(":")
        tool = generate("stir", int(gi) + 1, int(gs))[int(gi)][0]
    print(f"rule {args.rule or skill_mod.SCALE_RULE}; tool {tool.name} {getattr(tool, 'params', '')}")
    for R in (float(r) for r in args.bowls.split(",")):
        man = build("stir", "manipulandum", "bowl", {"inner": R, "height": 0.05, "wall": 0.005}, f"bowl-{R}")
        res = substitute_skill(skill, st, tool.mesh(), sm, man.mesh(), tool.name, man.name, seed=0, held=held_points("stir", tool))
        run = evaluate_substitute(make_task("stir", tool, man), robot, res.skill, args.trials, args.seed, "method")
        mix = [t.result.details.get("mixing_index", 0.0) for t in run.trials]
        slip = [t.result.details.get("grasp_slip_mm", 0.0) for t in run.trials]
        print(f"R_in {100 * R:4.1f} cm  s {res.functional_scale:.3f}  success {sum(t.result.success for t in run.trials)}/"
              f"{len(run.trials)}  mixing {' '.join(f'{m:.2f}' for m in mix)}  inside "
              f"{np.mean([t.result.value for t in run.trials]):.1f} %  grasp slip max {max(slip):.1f} mm", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generated", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rule", default=None, choices=("longest", "cavity", "unit"),
                    help="the functional scale rule (default: the library's; unit: no scaling, --bowls only)")
    ap.add_argument("--bowls", default=None, help="physics: inner radii (m) of generated round bowls, comma-separated")
    ap.add_argument("--tool", default="src", help="with --bowls: src (a spatula of the source's blade) or gen:SEED:I")
    ap.add_argument("--trials", type=int, default=4, help="with --bowls: trials per bowl")
    args = ap.parse_args()
    if args.rule in ("longest", "cavity"):
        skill_mod.SCALE_RULE = args.rule
    if args.bowls:
        return bowls(args)
    if args.rule == "unit":
        ap.error("--rule unit is for --bowls")
    b = _bench()
    from tooluse.plugins.robots import ur5e
    from tooluse.plugins.tasks.stir import TASK as STIR, TIP_Z
    from tooluse.plugins.tasks.substitutes import held_points, make_task, source_meshes
    from tooluse.plugins.tasks.substitutes.generate import generate

    bargs = SimpleNamespace(seed=args.seed, realism="ideal", man_frame="estimated")
    robot = ur5e.create()
    pairs = generate("stir", args.generated, 10_000 + args.seed)
    skill = b.learn(make_task("stir", *pairs[0]).task, bargs)
    st_mesh, sm_mesh = source_meshes("stir")
    src = measure(planned_tool_poses(skill), np.array([0, 0, TIP_Z]), st_mesh, np.eye(4), STIR)
    print(f"rule {skill_mod.SCALE_RULE}; generator seed {10_000 + args.seed}")
    print(_row("source: spatula + bowl", 1.0, src))
    for tool, man in pairs:
        st = make_task("stir", tool, man)
        T_est, rec = b.manipulandum_frame("stir", st, sm_mesh, man, bargs, robot)
        sub_man = man.mesh().copy().apply_transform(T_est)
        res = substitute_skill(skill, st_mesh, tool.mesh(), sm_mesh, sub_man, tool.name, man.name, seed=0,
                               held=held_points("stir", tool))
        tip = tool.to_obj(tool.truth["tip"])[0]
        m = measure(planned_tool_poses(res.skill), tip, tool.mesh(), man.T_conv_obj @ se3.inv(T_est), st.task)
        print(_row(f"{tool.family} + {man.family}", res.functional_scale, m)
              + f"  (frame origin error {rec['origin_error_mm']:.1f} mm)", flush=True)


if __name__ == "__main__":
    main()

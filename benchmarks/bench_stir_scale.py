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


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--generated", type=int, default=5)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--rule", default=None, choices=("longest", "cavity"), help="the functional scale rule (default: the library's)")
    args = ap.parse_args()
    if args.rule:
        skill_mod.SCALE_RULE = args.rule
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

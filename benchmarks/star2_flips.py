"""Why the K alignments of a generated tool differ (issue 14, part 3): which step of the alignment differs.

Run: ``python benchmarks/star2_flips.py [--tasks knock,stir,push,scoop,cut] [--generated 20] [--seeds 3]
[--seed 0] [--grasp-cue] [--canonical-clouds] [--no-reach-past]``. The same substitutes, frames and skill as ``bench_star2.py --generated N --seeds K
--skip-eval`` (the tool's alignment only, no manipulandum). Per substitute whose answers differ
(:func:`bench_star2.same_answer`): the cause, the first of

* ``global``: step 1's choice (its rotation, placed as ``align`` places it) differs between frames;
* ``choice``: step 1 agrees, but step 3 keeps the global candidate in one frame and the local in another;
* ``local``: both keep the local candidate and step 2's ICP minimum differs;
* ``shift``: the same rotation, another placement (the surface and rim shifts);

and, for ``global``, how much worse (relative box score) frame k scores frame 0's choice than its own (a
small gap: a near-tie). Prints the rows and the count of causes per task; no assertions.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections import Counter

import numpy as np
import trimesh
from bench_star2 import reframed, right_answer, same_answer

from tooluse.core import se3
from tooluse.core.substitution import align as al
from tooluse.core.substitution._geometry import DEFAULT
from tooluse.core.substitution.skill import substitute_skill
from tooluse.core.tristar import learn_skill
from tooluse.plugins.tasks.substitutes import held_points, make_task, source_meshes
from tooluse.plugins.tasks.substitutes.generate import generate

_SEEN: dict = {}  # the last global and local candidates align made (wrapped below)


def _wrap(name: str):
    fn = getattr(al, name)

    def inner(*a, **k):
        _SEEN[name] = fn(*a, **k)
        return _SEEN[name]
    setattr(al, name, inner)


def one(task: str, i: int, tool0, skill, args) -> dict:
    st, sm = source_meshes(task)
    places, gs, ls, steps, hyps, gshape, cpu = [], [], [], [], [], [], []
    for k in range(args.seeds):
        tool = reframed(task, "tool", tool0, args.seed, i, k)
        res = substitute_skill(skill, st, tool.mesh(), sm, None, tool.name, seed=k, settings=args.settings,
                               held=held_points(task, tool) if args.grasp_cue else None)
        inv = se3.inv(tool.T_conv_obj)
        c_src = res.clouds["src_tool"].points[res.src_tool_contact].mean(axis=0)
        places.append(res.T_srctool_subtool @ inv)
        gs.append(al.placed(_SEEN["global_step"], c_src) @ inv)
        ls.append(al.placed(_SEEN["local_step"], c_src) @ inv)
        steps.append(res.tool.step)
        cpu.append(res.tool.cpu_s)
        gshape.append(_SEEN["global_step"].shape_score)
        hyps.append([(h.shape_score, al.placed(h, c_src) @ inv)
                     for h in al.global_hypotheses(res.clouds["src_tool"], res.clouds["sub_tool"], res.src_tool_contact)])
    pts = np.asarray(trimesh.sample.sample_surface(tool0.mesh().copy().apply_transform(tool0.T_conv_obj), 600, seed=0)[0])
    grip = se3.inv(tool0.grasps[0] @ se3.inv(tool0.T_conv_obj))[:3, 3]
    same = lambda As: same_answer(pts, As, grip)  # noqa: E731
    if same(places):
        cause = "-"
    elif not same(gs):
        cause = "global"
    elif len(set(steps)) > 1:
        cause = "choice"
    elif steps[0] == "local" and not same(ls):
        cause = "local"
    else:
        cause = "shift"
    gaps = []
    if cause == "global":
        for k in range(1, args.seeds):
            match = [sc for sc, P in hyps[k] if same([P, gs[0]])]
            if match:
                gaps.append(round((min(match) - gshape[k]) / gshape[k], 3))
    return {"task": task, "i": i, "family": tool0.family, "cause": cause, "steps": steps, "gaps": gaps,
            "right": [right_answer(task, tool0, P) for P in places], "cpu": cpu}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--tasks", default="knock,stir,push,scoop,cut")
    ap.add_argument("--generated", type=int, default=20)
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--grasp-cue", action="store_true")
    ap.add_argument("--canonical-clouds", action="store_true", help="AlignSettings.canonical_clouds on")
    ap.add_argument("--frame-clouds", action="store_true", help="canonical_clouds off (the library's default, said explicitly)")
    ap.add_argument("--no-reach-past", action="store_true", help="AlignSettings.reach_past off (step 3 as before stop 24)")
    args = ap.parse_args()
    args.settings = dataclasses.replace(DEFAULT, canonical_clouds=args.canonical_clouds and not args.frame_clouds,
                                        reach_past=float("inf") if args.no_reach_past else DEFAULT.reach_past)
    _wrap("global_step")
    _wrap("local_step")
    total = Counter()
    for task in args.tasks.split(","):
        pairs = generate(task, args.generated, 10_000 + args.seed)
        skill = learn_skill(make_task(task, *pairs[0]).task.demonstrate(20, args.seed))
        rows = [one(task, i, tool0, skill, args) for i, (tool0, _) in enumerate(pairs)]
        for r in rows:
            if r["cause"] != "-":
                print(f"  {task:6s} {r['i']:2d} {r['family']:14s} {r['cause']:7s} steps {r['steps']} "
                      f"box-score gap {r['gaps']} right {r['right']}", flush=True)
        c = Counter(r["cause"] for r in rows)
        total += c
        rights = [all(r["right"]) for r in rows if r["right"][0] is not None]
        right = f"{np.mean(rights):.2f}" if rights else "-"
        cpu = np.median([x for r in rows for x in r["cpu"]])
        print(f"{task:6s} same on all K {c['-'] / len(rows):.2f}, right on all K {right}; CPU median {cpu:.2f} s; "
              f"differ {len(rows) - c['-']}/{len(rows)}: "
              + ", ".join(f"{k} {v}" for k, v in c.items() if k != "-"))
    print("all: " + ", ".join(f"{k} {v}" for k, v in total.items() if k != "-"))


if __name__ == "__main__":
    main()

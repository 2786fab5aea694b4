"""``tooluse eval --tool MESH --manipulandum MESH`` with a manipulandum mesh in a frame of its own (issue 14).

For each task (push, stir by default) and each of its first ``--meshes`` generated manipulandum families
(the generator's seed 0, one generated tool per task), on ``--seeds`` seeds (the eval's ``--seed``: the
demonstrations and configurations), three ways through the CLI:

* ``own``: the mesh written in a random frame (another per seed), ``--manipulandum-frame own`` (the
  default: set down resting, its frame estimated);
* ``convention``: the mesh in the task's convention frame, ``--manipulandum-frame convention`` (the
  reference: the frame known);
* ``raw`` (``--raw``): the random-frame mesh given as ``--manipulandum-frame convention`` (its raw frame
  taken for the convention's: the bug the default removes).

Prints per task and way the success rate over trials per seed (per mesh and seed also the stir's mixing
index of each trial, which must reach 0.6), its mean and SD over seeds, the mean
metric, and the CPU time. ``nice -n 10 .venv/bin/python benchmarks/bench_own_frame.py --trials 3 --seeds 3 --raw``
(``--scale-rule longest``: the stir scaled as before issue 14's stop 20).
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
import trimesh

TOOLS = {"push": "rake", "stir": "spoon", "knock": "hammer", "scoop": "scoop", "cut": "knife"}


def random_frame(mesh: trimesh.Trimesh, seed: int) -> trimesh.Trimesh:
    rng = np.random.default_rng([11, seed])
    T = trimesh.transformations.random_rotation_matrix(rng.random(3))
    T[:3, 3] = rng.uniform(-0.05, 0.05, 3)
    return mesh.copy().apply_transform(T)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tasks", default="push,stir")
    ap.add_argument("--meshes", type=int, default=3, help="manipulandum families per task")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--raw", action="store_true", help="also the random-frame mesh taken in its raw frame")
    ap.add_argument("--scale-rule", default=None, choices=("cavity", "longest"),
                    help="core.substitution.skill.SCALE_RULE for the runs (default the library's, cavity; longest: the "
                         "paper's longest-side rule, as before issue 14's stop 20)")
    args = ap.parse_args()
    if args.scale_rule:
        from tooluse.core.substitution import skill as skill_mod

        skill_mod.SCALE_RULE = args.scale_rule

    from typer.testing import CliRunner

    from tooluse.core.cli import _mount_subcommands, app
    from tooluse.plugins.tasks.substitutes.generate import FAMILIES, make

    if not any(c.name == "substitute" for c in app.registered_commands):
        _mount_subcommands()
    runner = CliRunner()
    ways = ["own", "convention"] + (["raw"] if args.raw else [])
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        for task in args.tasks.split(","):
            tool = d / f"{task}-tool.obj"
            make(task, "tool", TOOLS[task], 0).mesh().export(str(tool))
            rows: dict = {w: {} for w in ways}
            cpu = {w: 0.0 for w in ways}
            for fam in list(FAMILIES[task]["manipulandum"])[: args.meshes]:
                man = make(task, "manipulandum", fam, 0)
                assert np.allclose(man.T_conv_obj, np.eye(4))
                conv = d / f"{task}-{fam}.obj"
                man.mesh().export(str(conv))
                for s in range(args.seeds):
                    turned = d / f"{task}-{fam}-{s}.obj"
                    random_frame(man.mesh(), s).export(str(turned))
                    for w in ways:
                        mesh, given = {"own": (turned, "own"), "convention": (conv, "convention"),
                                       "raw": (turned, "convention")}[w]
                        out = d / f"ev-{task}-{fam}-{s}-{w}"
                        c0 = time.process_time()
                        r = runner.invoke(app, ["eval", "--task", task, "--tool", str(tool), "--manipulandum", str(mesh),
                                                "--manipulandum-frame", given, "--trials", str(args.trials),
                                                "--seed", str(s), "--out", str(out)])
                        cpu[w] += time.process_time() - c0
                        if r.exit_code not in (0, 1):
                            raise SystemExit(f"{task} {fam} seed {s} {w}: {r.output}")
                        run = json.loads((out / "summary.json").read_text())["runs"][0]
                        rows[w].setdefault(s, []).append((run["successes"], run["trials"], run["mean"]))
                        est = json.loads((out / "summary.json").read_text())["manipulandum_frame"]["estimate"]
                        trials = json.loads(next(out.glob("*/*/method/results.json")).read_text())["trials"]
                        mix = [t["details"]["mixing_index"] for t in trials if "mixing_index" in t.get("details", {})]
                        print(f"  {task} {fam:16s} seed {s} {w:10s} {run['successes']}/{run['trials']} "
                              f"metric {run['mean']:.3f} {run['unit']}"
                              + (f" mixing {' '.join(f'{m:.2f}' for m in mix)}" if mix else "")
                              + (f" up error {est['up_error_deg']:.2f} deg, origin {est['origin_error_mm']:.2f} mm"
                                 if est else ""), flush=True)
            for w in ways:
                per_seed = [sum(a for a, _, _ in v) / sum(b for _, b, _ in v) for _, v in sorted(rows[w].items())]
                metric = [m for v in rows[w].values() for _, _, m in v if m is not None]
                print(f"{task} {w:10s}: success per seed {[round(x, 2) for x in per_seed]} mean {statistics.mean(per_seed):.2f} "
                      f"SD {statistics.pstdev(per_seed):.2f}; mean metric {statistics.mean(metric):.3f}; CPU {cpu[w]:.0f} s",
                      flush=True)


if __name__ == "__main__":
    main()

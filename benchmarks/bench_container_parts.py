"""How open a container's convex parts leave its cavity: V-HACD against CoACD (issue 14, stop 19).

``tooluse eval --manipulandum MESH`` simulates a substitute's mesh as convex parts
(``tooluse.core.cli.substitute_eval.convex_parts``). For the generator's containers (the stir's bowls,
square boxes and mugs, the scoop's cups; ``--seeds`` of each, written as the CLI gets them: ``mesh()``, a
mug's cup and handle as separate pieces) this prints per decomposition:

* ``free``: the share of the cavity (points drawn inside the mesh's own inside, ``container(mesh)``)
  that no part covers: 1 is an open cavity, 0 a solid body (a cup taken as its hull);
* ``floor``: how far above the mesh's floor the parts' floor is (mm), and ``wall``: how far inside the
  mesh's inner wall the parts' wall is at mid-height (mm; the median over directions), both as
  ``container()`` measures the parts (what the stir judges and lays its beads by);
* the number of parts and the CPU time of the decomposition.

``--old`` adds the rule before stop 19 (each connected piece of a several-piece mesh taken as its hull).
``nice -n 10 .venv/bin/python benchmarks/bench_container_parts.py --seeds 3 --old``
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import trimesh

OBJECTS = (("stir", "manipulandum", "bowl"), ("stir", "manipulandum", "square box"), ("stir", "manipulandum", "mug"),
           ("scoop", "tool", "cup"), ("scoop", "tool", "square cup"))


def standing(task: str, role: str, fam: str, seed: int) -> trimesh.Trimesh:
    """The object's mesh as the CLI gets it, standing open side up (a scoop cup put upright by its truth)."""
    from tooluse.plugins.tasks.substitutes.generate import make

    o = make(task, role, fam, seed)
    m = o.mesh().copy().apply_transform(o.T_conv_obj)
    if role == "tool":
        m.apply_transform(np.linalg.inv(o.truth["cup"]["T_conv_cup"]))
    return m


def free_share(mesh: trimesh.Trimesh, parts: list, n: int = 3000, seed: int = 0) -> float:
    """The share of ``n`` points drawn in ``mesh``'s cavity that lie in none of ``parts``."""
    from tooluse.core.substitution import container

    box = container(mesh)
    rng = np.random.default_rng(seed)
    lo, hi = mesh.bounds
    P = rng.uniform(lo, hi, (n * 8, 3))
    P = P[box.inside(P)][:n]
    if not len(P):
        raise ValueError("the mesh has no cavity")
    return 1.0 - float(np.any([p.contains(P) for p in parts], axis=0).mean())


def old_parts(mesh: trimesh.Trimesh) -> list:
    """The rule before stop 19: a mesh of several pieces, each piece's hull."""
    from tooluse.core.cli.substitute_eval import convex_parts

    pieces = [m for m in mesh.split(only_watertight=False) if len(m.faces) >= 4]
    return [m.convex_hull for m in pieces] if len(pieces) > 1 else convex_parts(mesh, "vhacd")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--old", action="store_true", help="also the rule before stop 19")
    args = ap.parse_args()

    from tooluse.core.cli import substitute_eval as se
    from tooluse.core.substitution import container

    ways = (["old"] if args.old else []) + ["vhacd", "coacd"]
    rows: dict = {w: [] for w in ways}
    for task, role, fam in OBJECTS:
        for s in range(args.seeds):
            m = standing(task, role, fam, s)
            own = container(m)
            line = [f"{task}/{fam}/{s}:"]
            for w in ways:
                se._PARTS.clear()
                c0 = time.process_time()
                parts = old_parts(m) if w == "old" else se.convex_parts(m, w)
                dt = time.process_time() - c0
                b = container(trimesh.util.concatenate(parts))
                free = free_share(m, parts)
                mid = len(own.radii) // 2
                wall = (float(np.median(own.radii[mid])) - float(np.median(b.radii[min(mid, len(b.radii) - 1)]))) * 1000
                floor = (b.floor - own.floor) * 1000
                rows[w].append((free, floor, wall, dt))
                line.append(f"{w} n={len(parts)} free {free:.3f} floor +{floor:.1f} mm wall -{wall:.1f} mm "
                            f"{dt:.1f} s")
            print(" | ".join(line), flush=True)
    for w in ways:
        f = [r[0] for r in rows[w]]
        print(f"{w:6s}: free mean {statistics.mean(f):.3f} min {min(f):.3f}; floor above the mesh's median "
              f"{statistics.median(r[1] for r in rows[w]):.1f} mm; wall inside median {statistics.median(r[2] for r in rows[w]):.1f} mm; "
              f"CPU median {statistics.median(r[3] for r in rows[w]):.1f} s per mesh", flush=True)


if __name__ == "__main__":
    main()

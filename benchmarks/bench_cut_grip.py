"""Cut in the 2F-85's hand: the taught rocking draw and other variants, at the grip's torque limit and at
the limit of the pads' real contact patch on the knife's handle.

Why the cut fails with the gripper (docs/status/i13d.md): the edge's resistance, 9-13 cm along the blade
from the hold, twists the knife about the closing axis (the blade's normal), which only the pads'
torsional friction resists: 0.94 N m in ``ROBOTIQ_2F85`` (2/3 mu F r, a 10 mm-radius patch), 1.14 N m for
the patch the 2F-85's 22 mm-wide pads (ROS-Industrial robotiq_arg2f_85 model: pad box 22 x 6.35 x 37.5 mm)
press on the knife's 20 mm-tall handle (mu F <r>, <r> = 8.05 mm for 22 x 20 mm, 2 pads, mu 0.3, 235 N).
Variants (``--variant``, several with commas):

* ``plain``: the stop-23 straight slice (down 29 mm while drawing 4 cm back; ``cut.SLICE``), the control;
* ``taught``: the taught cut since stop 24 (``cut.ROCK``): heel down 10 degrees for the first 70 % of the
  depth while drawn 6 mm back, rocked level 1 mm above the table at a 1 cm draw;
  ``notilt``: its depths and draws with the edge level (the tilt broken); ``nodraw``: its tilt without the draw;
* ``rockpush``: s13rock's rocking push cut of stop 24: the heel end in first (17 degrees), pushed
  forward while going down, rocked down to level, drawn 1 cm back along the bottom;
* ``rocklevel``: ``rockpush`` without the final draw; ``rockpast``: rocked past level (heel up 4 mm about
  the line's tip end) instead of the draw, which sends the blade's tip under the table's top;
* ``levelpush``: ``rockpush``'s push and draw with the edge kept level (the tilt broken on purpose);
* ``rock``: (i13d, stop 18) heel down 10 degrees (about the line's middle on the blade) for the first two thirds of the
  slice, level at the end: fewer cells under the edge at once, the engaged part nearer the hand;
* ``fin``: ``rock`` then the tip down 2.5 degrees about the line's far end (the blade's tip stays
  0.13 mm above the table): what the knife's slight turn in the hand (the tip rises) leaves uncut.

Each variant is learned from its own 20 demonstrations (TRI-STAR) and run as method trials on the UR5e.
Prints per variant and torque limit: successes (two pieces) per seed, and the medians of the separated
share, the turn in the hand, the block's move, the slice/push ratio at the cuts and the peak edge and
along-edge forces. Usage::

    python benchmarks/bench_cut_grip.py [--variant plain,rockpush,rock,fin] [--torque 0.94,1.14] [--trials 3]
        [--seeds 0,1,2] [--resistance 800]

``--resistance`` (N/m, several with commas) sets the material's cutting resistance for the run (the model's is
``_putty.CUT_RESISTANCE_N_PER_M`` = 800, chosen): what the taught slice in the 2F-85 needs, not a figure to adopt.

Measured (stop 24, the final hold, 0.94 N m, seeds 0/1/2; docs/tasks.md, cut, *The rocking cut*): taught
5/5/5 of 5 (separated 100 %, moved 1.9 mm), notilt 0/0/0, nodraw 4/5/5, rockpush 0/0/1 (the block lifted
with the knife); of 3: rocklevel 0/0/0, rockpast 0/0/1, levelpush 0/0/0, rock 3/3/1, fin 1/0/1, plain 0/0/0.

Measured in stop 18 (i13d, before the slice rule; seed 0, 3 trials; seed 1, 6 trials at 1.14 for fin): plain 0/3 at 0.94 and 1.14 (slip 3.5-8
degrees, separated 44-79 %); rock 0/2 at 0.94, 1/3 at 1.14; fin 1/3 at 0.94, 2/3 at 1.14 and 2/6 on seed 1
(slip 0.1-2 degrees, separated 88-100 %). Welded, plain cuts in two (tests/test_tasks_cut.py).
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from tooluse.core import evaluation as ev
from tooluse.core import se3
from tooluse.core.sim import ROBOTIQ_2F85
from tooluse.core.tristar import learn_skill
from tooluse.plugins.robots import ur5e
from tooluse.plugins.tasks import cut as C
from tooluse.plugins.tasks._common import Tr


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return se3.transform_from(np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]]), np.zeros(3))


def _about(x: float, tilt: float) -> np.ndarray:
    """A turn about the tool's y axis (the blade's normal) through the edge point at tool x (tilt > 0: heel down)."""
    return Tr(x, 0, C.BLADE[2]) @ _ry(tilt) @ Tr(-x, 0, -C.BLADE[2])


#: s13rock's rocking push cut (17 degrees, pushed forward, rocked level, drawn 1 cm back): taught for a few
#: hours of stop 24; it cut in two only while the hold kept the solver's lag as slip (the knife rode 8 mm
#: up the hand), and 1/9 once the hold stopped doing so
ROCKPUSH = ((0.0, 0.0, 0.0), (0.012, 0.0, 0.005), (C.DOWN_M, C.DOWN_M - 0.012, 0.014), (C.DOWN_M, C.DOWN_M, 0.018),
            (C.DOWN_M, C.DOWN_M, 0.008))
#: the middle of the taught cut's edge at each key (level variants keep it, without the tilt)
_MID = [(h + t) / 2 for h, t, _ in C.ROCK]
#: variants given as the task's edge keys (``cut.ROCK``'s form)
EDGE_KEYS = {
    "taught": C.ROCK,
    # the taught cut's depths and draws with the edge kept level: the tilt broken on purpose
    "notilt": tuple((m, m, d) for m, (_, _, d) in zip(_MID, C.ROCK)),
    "nodraw": tuple((h, t, 0.0) for h, t, _ in C.ROCK),  # the taught tilt without the draw (a rocking press)
    "rockpush": ROCKPUSH,
    "rocklevel": ROCKPUSH[:4],  # without the final draw along the bottom
    "rockpast": ROCKPUSH[:4] + ((C.DOWN_M - 0.004, C.DOWN_M, 0.019),),  # rocked past level instead (tip into the table)
    # the rocking push cut's push and draw with the edge kept level
    "levelpush": ((0.0, 0.0, 0.0), (C.DOWN_M / 2, C.DOWN_M / 2, 0.007), (C.DOWN_M, C.DOWN_M, 0.014),
                  (C.DOWN_M, C.DOWN_M, 0.018), (C.DOWN_M, C.DOWN_M, 0.008)),
}
#: the task's own keyframes (the run below replaces ``Cut.keyframes`` by the variant's)
_TASK_KEYFRAMES = C.Cut.keyframes


def keyframes(variant: str, T_putty: np.ndarray, side: int) -> list[np.ndarray]:
    """The taught keyframes of ``variant`` (see the module docstring)."""
    if variant == "plain":
        return _TASK_KEYFRAMES(C.TASK, T_putty, side, C.SLICE)
    if variant in EDGE_KEYS:
        return _TASK_KEYFRAMES(C.TASK, T_putty, side, EDGE_KEYS[variant])
    fs = T_putty @ se3.inv(C.contact_pose(side))
    down = C.PUTTY[2] - C.CLEARANCE_M
    a = np.deg2rad(10.0)

    def at(f_down: float, f_draw: float, tilt: float) -> np.ndarray:
        return fs @ Tr(-C.DRAW_M * f_draw, 0.0, down * f_down) @ _about(C.LINE_AT_X_M, tilt)

    keys = [at(0, 0, 0), at(0.35, 0.3, a), at(0.7, 0.6, a), at(1.0, 1.0, 0)]
    if variant == "fin":
        keys.append(keys[-1] @ _about(C.LINE_AT_X_M + C.DRAW_M + C.PUTTY[1] / 2, -np.deg2rad(2.5)))
    return [Tr(0, 0, 0.06) @ fs] + keys + [Tr(0, 0, 0.10) @ keys[-1]]


def run(variant: str, torque_nm: float, trials: int, seed: int, resistance_n_per_m: float | None = None) -> dict:
    """Method trials of ``variant`` held with the 2F-85 at ``torque_nm`` (the material's resistance
    ``resistance_n_per_m``, N/m, or the model's)."""
    grip = dataclasses.replace(ROBOTIQ_2F85, pad_radius_m=torque_nm / (ROBOTIQ_2F85.fingers * 2 / 3
                                                                        * ROBOTIQ_2F85.friction * ROBOTIQ_2F85.grip_force_n))
    # the rule reads CUT_RESISTANCE_N_PER_M (since ed8285f; setting CELL_STRENGTH_N alone changed nothing)
    orig, strength = C.Cut.keyframes, C._putty.CUT_RESISTANCE_N_PER_M
    if resistance_n_per_m is not None:
        C._putty.CUT_RESISTANCE_N_PER_M = resistance_n_per_m
    C.Cut.keyframes = lambda self, T, s, keys=None: keyframes(variant, T, s)
    try:
        skill = learn_skill(C.TASK.demonstrate(20, seed))
        m = ev.evaluate_task(C.TASK, ur5e.create(), skill, trials=trials, seed=seed, condition="method", gripper=grip)
    finally:
        C.Cut.keyframes, C._putty.CUT_RESISTANCE_N_PER_M = orig, strength
    d = [t.result.details for t in m.trials if t.result.reachable]
    return {"successes": sum(t.result.success for t in m.trials), "trials": trials, "details": d,
            "line": [t.result.value for t in m.trials if t.result.reachable]}


KEYS = (("separated_pct", "separated %"), ("grasp_slip_deg", "turn deg"), ("grasp_slip_path_deg", "turn path deg"),
        ("grasp_slip_mm", "slip mm"), ("max_depth_mm", "depth mm"), ("putty_moved_mm", "moved mm"),
        ("slice_push_ratio", "xi"), ("peak_edge_force_N", "edge N"), ("peak_along_force_N", "along N"))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--variant", default="taught,notilt,plain")
    ap.add_argument("--torque", default="0.94,1.14", help="torque limits (N m) to hold the knife with")
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--seeds", default="0")
    ap.add_argument("--resistance", default="", help="the material's cutting resistance (N/m, commas); default the model's")
    a = ap.parse_args()
    seeds = [int(x) for x in a.seeds.split(",")]
    print("| variant | torque limit (N m) | resistance (N/m) | two pieces per seed | line % (median) | "
          + " | ".join(f"{h} (median)" for _, h in KEYS) + " |\n|" + "---|" * (5 + len(KEYS)))
    t0 = time.process_time()
    for res in [float(x) for x in a.resistance.split(",")] if a.resistance else [None]:
        for v in a.variant.split(","):
            for tq in (float(x) for x in a.torque.split(",")):
                rs = [run(v, tq, a.trials, s, res) for s in seeds]
                d = [x for r in rs for x in r["details"]]
                line = [x for r in rs for x in r["line"]]
                shown = f"{res:g}" if res is not None else f"{C._putty.CUT_RESISTANCE_N_PER_M:g}"
                meds = " | ".join(f"{np.median([x[k] for x in d]):.2f}" if d else "-" for k, _ in KEYS)
                print(f"| {v} | {tq:.2f} | {shown} | {'/'.join(str(r['successes']) for r in rs)} of {a.trials} | "
                      f"{np.median(line) if line else float('nan'):.1f} | {meds} |", flush=True)
    print(f"\nCPU {time.process_time() - t0:.0f} s")


if __name__ == "__main__":
    main()

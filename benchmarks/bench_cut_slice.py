"""The slice rule of the putty (``_putty.cutting_resistance``: R / (1 + xi^2)) broken on purpose: method
trials on the UR5e, the knife in the 2F-85 and welded, with the model whole and with one part of it off.

Variants (``--variants``, several with commas):

* ``model``: the material as it is (the slice/push ratio credited, the along-edge resistance applied);
* ``no-slice``: the ratio ignored (the old rule: 800 N/m whatever the motion; ``_putty.SLICE_RULE``);
* ``no-along``: the along-edge resistance not applied (``_putty.ALONG_FORCE``): how much easier it is;
* ``rock``, ``slice`` and ``press``: the demonstrator's noise-free paths, the model whole (not learned): the
  rocking cut taught since stop 24 (``cut.ROCK``), the stop-23 straight slice (``cut.SLICE``), and that
  slice's path without the draw (straight down). The learned variants learn the taught (rocking) cut.

Prints per variant and hold: two pieces per seed, the separated share, the putty's move, the knife's
turn in the hand, the median slice/push ratio at the cuts and the peak along-edge force. Usage::

    python benchmarks/bench_cut_slice.py [--variants model,no-slice,no-along,slice,press] [--holds 2f85,welded]
        [--trials 3] [--seeds 0,1,2]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tooluse.core import evaluation as ev
from tooluse.core import se3
from tooluse.core.tristar import learn_skill
from tooluse.plugins.robots import ur5e
from tooluse.plugins.tasks import _putty
from tooluse.plugins.tasks import cut as C
from tooluse.plugins.tasks._common import Tr


def press_keyframes(self: C.Cut, T_putty: np.ndarray, side: int) -> list[np.ndarray]:
    """The taught keyframes without the draw: the slice's two keyframes straight down."""
    fs = T_putty @ se3.inv(C.contact_pose(side))
    down = C.PUTTY[2] - C.CLEARANCE_M
    end = fs @ Tr(0.0, 0.0, down)
    return [Tr(0, 0, 0.06) @ fs, fs, fs @ Tr(0.0, 0.0, down / 2), end, Tr(0, 0, 0.10) @ end]


def run(variant: str, hold: str, trials: int, seed: int) -> list[dict]:
    """Method trials of ``variant`` with the knife held by ``hold`` (``2f85`` or ``welded``); each trial's
    details (``press`` and ``slice``: the demonstrator's noise-free path, with and without the draw, on
    ``trials`` configurations)."""
    orig = (_putty.SLICE_RULE, _putty.ALONG_FORCE)
    _putty.SLICE_RULE = variant != "no-slice"
    _putty.ALONG_FORCE = variant != "no-along"
    gripper = {"gripper": None} if hold == "welded" else {}
    robot = ur5e.create()
    try:
        if variant in ("press", "slice", "rock"):
            rng, out = np.random.default_rng(seed), []
            for _ in range(trials):
                cfg = C.TASK.sample_config(rng, robot.workspace)
                T = cfg.manipulandum_start.matrix()
                side = C.natural_side(T)
                keys = (press_keyframes(C.TASK, T, side) if variant == "press"
                        else C.TASK.keyframes(T, side, C.SLICE if variant == "slice" else C.ROCK))
                out.append(_taught(robot, cfg, keys, gripper))
            return out
        skill = learn_skill(C.TASK.demonstrate(20, seed))
        m = ev.evaluate_task(C.TASK, robot, skill, trials=trials, seed=seed, condition="method", **gripper)
    finally:
        _putty.SLICE_RULE, _putty.ALONG_FORCE = orig
    return [{"success": t.result.success, **t.result.details} if t.result.reachable else {"success": False}
            for t in m.trials]


def _taught(robot, cfg, keys: list[np.ndarray], gripper: dict) -> dict:
    """The keyframes (the first the preparation, the next the contact pose, then the functional part and a
    lift) densified and run with the training grasp; the trial's details."""
    from tooluse.core.robot import execute_trajectory

    poses, labels = [keys[0]], ["preparation"]
    # down to the contact pose, which starts the function; the last segment (the lift) finishes
    names = ["preparation"] + ["functional"] * (len(keys) - 3) + ["finishing"]
    for lab, (a, b) in zip(names, zip(keys[:-1], keys[1:])):
        seg = se3.interpolate_poses(a, b, 0.009, np.deg2rad(4.5), include_start=False)
        poses += seg
        labels += [lab] * (len(seg) - 1) + ["functional" if lab == "preparation" else lab]
    grasp = C.TASK.training_grasp()
    rep = execute_trajectory(robot, poses, labels, grasp)
    if rep.aborted:
        return {"success": False}
    lab = [x for x, e in zip(labels, rep.executed) if e]
    r = ev.run_trajectory(C.TASK, robot, cfg, grasp, rep.joints, lab, np.asarray(poses)[rep.executed], rep, **gripper)
    return {"success": r.success, **r.details}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--variants", default="model,no-slice,no-along")
    ap.add_argument("--holds", default="2f85,welded")
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--seeds", default="0,1,2")
    a = ap.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    print("| variant | hold | two pieces per seed | separated % (median) | putty moved mm (median) | turn in hand deg "
          "(median) | xi at cuts (median) | peak along force N (median) |\n|---|---|---|---|---|---|---|---|")
    t0 = time.process_time()
    for v in a.variants.split(","):
        for h in a.holds.split(","):
            per_seed, rows = [], []
            for s in seeds:
                d = run(v, h, a.trials, s)
                per_seed.append(sum(x["success"] for x in d))
                rows += [x for x in d if "separated_pct" in x]

            def med(k: str) -> str:
                return f"{np.median([x[k] for x in rows]):.2f}" if rows else "-"

            print(f"| {v} | {h} | {'/'.join(map(str, per_seed))} of {a.trials} | {med('separated_pct')} | "
                  f"{med('putty_moved_mm')} | {med('grasp_slip_deg')} | {med('slice_push_ratio')} | "
                  f"{med('peak_along_force_N')} |", flush=True)
    print(f"\nCPU {time.process_time() - t0:.0f} s")


if __name__ == "__main__":
    main()

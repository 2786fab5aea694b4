"""Scoop: where the toy lies in the tray decides whether the scoop gets under it (issue 13, item 4).

The method's trials (UR5e, ideal realism: true poses, the skill learned from the 20 demonstrations)
on configurations drawn as ``tooluse eval`` draws them (``--base seed:index``: the tray's yaw and the
toy's place on the table), with the toy's place in the tray (``--ahead``, ``--aside``, m, tray frame)
and its yaw against the tray (``--yaw``, deg) replaced: a sweep. Moving the toy in the tray moves the
tray (the toy stays where the robot reaches it), so only the toy's place relative to the tray's walls
and its yaw change. Per run, at the end of the slide (the last ``contact`` step, where the lift starts):

* ``push``: how far the toy has moved along the tray's +x (the scoop's direction) from its start, cm;
* ``x``: the toy's centre along the scoop (its frame; the floor spans 5.5-14.5 cm, the front edge at 14.5);
* ``on``: filler spheres on the scoop's floor; ``ahead``: spheres ahead of the scoop's front edge;
* the rating after the lift and the 1 s hold (1 toy, 0.5 filler only, 0 nothing).

``--tray L`` (m): a tray of another inner length (``params.tray_in_m``, diagnosis only: it moves the
front wall ``(L - 0.20) / 2`` nearer or farther; trials never set it). ``--break`` runs a wrong method
on purpose (every planned pose moved before it is executed, as benchmarks/bench_mutations.py does):
``high`` 1.5 cm up (the floor passes above the toy's bottom), ``short`` 3 cm back along the tray's -x
(the scoop stops short of the toy); ``ahead`` 2 cm along the tray's +x (what a placement of the scoop
2 cm further under the toy would do; not a fix: it runs into the front wall for a toy near it). Usage::

    python benchmarks/bench_scoop_place.py [--base 2:0,2:2,0:1] [--ahead 0.035,0.04,0.045,0.05,0.06]
        [--aside 0] [--yaw 0,30,...,330] [--tray 0.20] [--break none|high|short|ahead] [--welded]

Prints one row per base and place: successes over the yaws, push and x (mean, sd, range), where the toy
and the front edge are along the tray at the end of the slide, the floor's height above the tray's
floor (planned 1.2 cm: 8 mm under the toy's bottom at 2.0), the spheres, and the per-yaw ratings
(1, h = 0.5, 0, u = unreachable; ``*``: no slide was executed, the run started with the scoop under the toy).

Measured (session 13, docs/status/i13f.md; bases 2:0, 2:2, 0:1, 12 yaws each): 6/36 scooped 3.5 cm
ahead, 12/36 at 3.75, 22/36 at 4.0, 36/36 at 4.5 and 5.0, 35/36 at 6.0; the push falls from 4.8 to 2.0
cm. The floor rides up to 2.1-2.2 cm and the toy ends with its front on the front wall (7.2-8.5 cm ahead
of the centre) wherever it starts. On 2:0: the front wall alone 2 cm nearer (``--tray 0.18 --ahead
0.045``) 12/12 where the default tray gives 2/12; 2 cm farther (``--tray 0.22 --ahead 0.035``) 7/12 where
it gives 12/12. Broken: ``short`` 0/24 where the intact skill gives 24/24; ``high`` 17/24.
"""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from tooluse.core import se3
from tooluse.core.documents import Pose, TaskConfig, TaskParams
from tooluse.core.errors import TaskFailed
from tooluse.core.evaluation import plan_method, run_trajectory, trial_rng
from tooluse.core.evaluation.trials import _reseed, trial_seed
from tooluse.core.robot import execute_trajectory
from tooluse.core.cli.eval import eval_robot
from tooluse.core.sim import ROBOTIQ_2F85
from tooluse.core.tristar import learn_skill
from tooluse.plugins.tasks import scoop as S

BREAKS = {"none": np.zeros(3), "high": np.array([0.0, 0.0, 0.015]), "short": np.array([-0.03, 0.0, 0.0]),
          "ahead": np.array([0.02, 0.0, 0.0])}


def placed(base: TaskConfig, ahead_m: float, aside_m: float, yaw_deg: float, tray_m: float | None = None) -> TaskConfig:
    """``base`` with the toy ``ahead_m`` / ``aside_m`` from the tray's centre (tray frame) and turned
    ``yaw_deg`` against the tray; the toy's place on the table, the tray's yaw and the lift are kept."""
    ex = dict(base.params.model_extra or {})
    tray_yaw = np.deg2rad(float(ex["tray_yaw_deg"]))
    T0, G0 = base.manipulandum_start.matrix(), base.manipulandum_goal.matrix()
    T = S.toy_pose(T0[:2, 3], tray_yaw + np.deg2rad(yaw_deg))
    G = S.Tr(*(G0[:3, 3] - T0[:3, 3])) @ T
    ex["toy_in_tray_m"] = [float(ahead_m), float(aside_m)]
    if tray_m is not None:
        ex["tray_in_m"] = [float(tray_m), S.TRAY_IN[1]]
    return TaskConfig(manipulandum_start=Pose.from_matrix(T), manipulandum_goal=Pose.from_matrix(G),
                      params=TaskParams(**ex))


class SlideEnd:
    """A ``monitor`` that keeps the world at the last ``contact`` step (the end of the slide), or at the first
    ``functional`` one when no slide was executed (``slid`` False: the robot could not reach it, so the run
    starts with the scoop already under the toy, as on the youBot)."""

    def __init__(self) -> None:
        self.toy: np.ndarray | None = None
        self.tool: np.ndarray | None = None
        self.filler: np.ndarray | None = None
        self.slid = False

    def __call__(self, world: Any, log: dict[str, Any]) -> None:
        comp = log.get("component")
        self.slid = self.slid or comp == "contact"
        if comp == "contact" or (comp == "functional" and self.toy is None):
            self.toy, self.tool = world.pose("toy"), world.pose("tool")
            names = log.get("scene", {}).get("filler") or [n for n in world.bodies if n.startswith("filler_")]
            self.filler = np.array([world.pose(n)[:3, 3] for n in names])


def run(task: Any, robot: Any, skill: Any, cfg: TaskConfig, grasp: np.ndarray, seed: int, broken: str = "none",
        gripper: Any = ROBOTIQ_2F85) -> dict[str, Any]:
    """One method trial on ``cfg``; the figures of the module docstring (rating None: unreachable).
    ``gripper``: what holds the scoop (None: welded to the flange, diagnosis)."""
    mon = SlideEnd()
    task.monitor = mon
    _reseed(robot, seed)
    tray_yaw = np.deg2rad(float(cfg.params.model_extra["tray_yaw_deg"]))
    try:
        joints, labels, commanded, rep, _ = plan_method(skill, robot, cfg, grasp)
        if broken != "none":
            shift = S.Rz(tray_yaw)[:3, :3] @ BREAKS[broken]
            commanded = np.array([S.Tr(*shift) @ T for T in commanded])
            rep = execute_trajectory(robot, list(commanded), labels, grasp)
            if rep.aborted:
                raise TaskFailed(rep.reason or "broken path not executable")
            labels = [lb for lb, e in zip(labels, rep.executed) if e]
            joints, commanded = rep.joints, commanded[rep.executed]
        res = run_trajectory(task, robot, cfg, grasp, joints, labels, commanded, rep, "method", gripper=gripper)
    except TaskFailed as exc:
        return {"rating": None, "reason": str(exc)}
    finally:
        task.monitor = None
    T0, T_tray = cfg.manipulandum_start.matrix(), S.tray_pose(cfg)
    d = S.Rz(tray_yaw)[:3, 0]
    edge = mon.tool @ np.array([S.BOWL_X_M + S.BOWL[0] / 2, 0.0, S.FLOOR_Z_M, 1.0])  # the front edge's top
    floor = se3.inv(T_tray) @ mon.tool @ np.array([S.BOWL_X_M, 0.0, S.FLOOR_Z_M, 1.0])  # the floor's centre
    F = mon.filler
    return {"rating": res.value, "slid": mon.slid, "push_cm": 100.0 * float((mon.toy[:3, 3] - T0[:3, 3]) @ d),
            "x_cm": 100.0 * float((se3.inv(mon.tool) @ mon.toy)[0, 3]),
            "toy_tray_cm": 100.0 * float((se3.inv(T_tray) @ mon.toy)[0, 3]),
            "edge_tray_cm": 100.0 * float((se3.inv(T_tray) @ edge)[0]),
            "floor_cm": 100.0 * float(floor[2] - S.TRAY_FLOOR_M),
            "on": int(np.sum(S.bowl_contents(mon.tool, F))), "ahead": int(np.sum(F @ d > edge[:3] @ d)),
            "slip_mm": res.details.get("grasp_slip_mm"), "toy_lift_cm": res.details.get("toy_lift_cm")}


def sweep(task: Any, robot: Any, base_id: tuple[int, int], aheads: list[float], asides: list[float], yaws: list[float],
          tray_m: float | None, broken: str, gripper: Any = ROBOTIQ_2F85) -> list[dict[str, Any]]:
    """Every place and yaw on one base configuration; one row per place."""
    seed, index = base_id
    skill = learn_skill(task.demonstrate(20, seed))
    base = task.sample_config(trial_rng(seed, task.name, index), robot.workspace)
    grasp = task.grasps()[index % len(task.grasps())]
    rows = []
    for a in aheads:
        for s in asides:
            runs = [run(task, robot, skill, placed(base, a, s, y, tray_m), grasp, trial_seed(seed, task.name, index),
                        broken, gripper) for y in yaws]
            rows.append({"base": f"{seed}:{index}", "tray_yaw": float(base.params.model_extra["tray_yaw_deg"]),
                         "ahead": a, "aside": s, "runs": runs})
    return rows


def _stat(v: list[float]) -> str:
    v = np.asarray(v, dtype=float)
    if not len(v):
        return "-"
    return f"{v.mean():.2f} ± {v.std(ddof=1) if len(v) > 1 else 0.0:.2f} [{v.min():.2f}, {v.max():.2f}]"


def table(rows: list[dict[str, Any]]) -> str:
    """A Markdown table of :func:`sweep`'s rows."""
    out = ["| base (tray yaw) | ahead, aside (cm) | scooped | push (cm) | toy x in scoop (cm) | toy / edge, tray x (cm) "
           "| floor height (cm) | spheres on / ahead | per yaw |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        ok = [x for x in r["runs"] if x["rating"] is not None]
        ratings = "".join("u" if x["rating"] is None else {1.0: "1", 0.5: "h", 0.0: "0"}[x["rating"]]
                          + ("" if x["slid"] else "*") for x in r["runs"])
        out.append(f"| {r['base']} ({r['tray_yaw']:.0f} deg) | {100 * r['ahead']:.1f}, {100 * r['aside']:+.1f} | "
                   f"{sum(x['rating'] == 1.0 for x in ok)}/{len(r['runs'])} | {_stat([x['push_cm'] for x in ok])} | "
                   f"{_stat([x['x_cm'] for x in ok])} | {np.mean([x['toy_tray_cm'] for x in ok]):.1f} / "
                   f"{np.mean([x['edge_tray_cm'] for x in ok]):.1f} | {np.mean([x['floor_cm'] for x in ok]):.2f} | "
                   f"{np.mean([x['on'] for x in ok]):.1f} / "
                   f"{np.mean([x['ahead'] for x in ok]):.1f} | {ratings} |")
    return "\n".join(out)


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split(",") if v]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--base", default="2:0,2:2,0:1", help="seed:index of eval configurations, several with commas")
    ap.add_argument("--ahead", default="0.035,0.04,0.045,0.05,0.06")
    ap.add_argument("--aside", default="0")
    ap.add_argument("--yaw", default=",".join(str(y) for y in range(0, 360, 30)))
    ap.add_argument("--tray", type=float, default=None, help="the tray's inner length, m (diagnosis)")
    ap.add_argument("--break", dest="broken", default="none", choices=sorted(BREAKS))
    ap.add_argument("--welded", action="store_true", help="the scoop welded to the flange (diagnosis)")
    ap.add_argument("--robot", default="ur5e")
    args = ap.parse_args()
    task = S.Scoop()
    robot = eval_robot(args.robot)  # as tooluse eval builds it
    t0 = time.process_time()
    rows = []
    for b in args.base.split(","):
        seed, index = (int(v) for v in b.split(":"))
        rows += sweep(task, robot, (seed, index), _floats(args.ahead), _floats(args.aside), _floats(args.yaw), args.tray,
                      args.broken, None if args.welded else ROBOTIQ_2F85)
    print(f"scoop place sweep, {args.robot}, tray {args.tray or S.TRAY_IN[0]:.2f} m, break {args.broken}, "
          f"{'welded' if args.welded else '2F-85'}; yaws {args.yaw}")
    print(table(rows))
    n = [x for r in rows for x in r["runs"]]
    print(f"{sum(x['rating'] == 1.0 for x in n)}/{len(n)} scooped; {time.process_time() - t0:.0f} s CPU")


if __name__ == "__main__":
    main()

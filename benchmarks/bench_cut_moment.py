"""The moment the cut asks of the hand: the putty's contact forces on the knife, summed as a moment about
a point of the knife (its frame, i.e. the handle's middle, where the training grasp holds it, and the
handle's blade end, where a hand choking up would hold it), per physics step of method trials on the UR5e.

The material's along-edge resistance, applied to the knife with ``applyExternalForce`` (not a contact), is
counted with the contacts. The knife is held with a torque limit far above the 2F-85's (``--hold-nm``, default 94 N m) so the slice
runs as taught and the demand is read unclipped; compare it with the 2F-85's 0.94 N m (docs/status/i13e.md).
Usage::

    python benchmarks/bench_cut_moment.py [--trials 3] [--seed 0] [--hold-nm 94] [--putty-only]

``--putty-only`` counts the putty's contacts only (and the applied along-edge resistance), not the
table's: the rocking cut (stop 24) puts the blade on the table at its end.
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
import pybullet as p

from tooluse.core import evaluation as ev
from tooluse.core import se3
from tooluse.core.sim import ROBOTIQ_2F85, _gripper
from tooluse.core.tristar import learn_skill
from tooluse.plugins.robots import ur5e
from tooluse.plugins.tasks import cut as C

#: points of the knife (tool frame) the moment is taken about
POINTS = {"handle middle (training grasp)": np.zeros(3), "handle's blade end": np.array([C.HANDLE[0] / 2 - 0.011, 0, 0])}


#: the material's along-edge resistance applied to the knife in the step being read (``_putty``, through
#: ``applyExternalForce``, which is not a contact): (point, force) in the world frame
APPLIED: list[tuple[np.ndarray, np.ndarray]] = []
#: only the putty's contacts (``--putty-only``): the putty is the body of many links (its cells)
PUTTY_ONLY = [False]


def contact_moments(c, tool_body: int, robot_body: int, T_com_tool: np.ndarray) -> dict[str, np.ndarray]:
    """The moment (tool frame, N m) of every contact force on the knife but the robot's, and of the
    material's along-edge resistance applied to it, about each of POINTS."""
    pos, quat = c.getBasePositionAndOrientation(tool_body)
    T_w_tool = se3.transform_from_pq(pos, quat) @ T_com_tool
    forces = list(APPLIED)
    for pt in c.getContactPoints(tool_body):
        if pt[2] == robot_body or (PUTTY_ONLY[0] and c.getNumJoints(pt[2]) < 10):
            continue
        f = pt[9] * np.asarray(pt[7]) + pt[10] * np.asarray(pt[11]) + pt[12] * np.asarray(pt[13])
        forces.append((np.asarray(pt[5]), f))  # the normal on B (the putty) points at A (the knife)
    out = {}
    for k, r in POINTS.items():
        o = (T_w_tool @ np.append(r, 1.0))[:3]
        M = sum((np.cross(p - o, f) for p, f in forces), np.zeros(3))
        out[k] = T_w_tool[:3, :3].T @ M
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--trials", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--hold-nm", type=float, default=94.0)
    ap.add_argument("--putty-only", action="store_true", help="count the putty's contacts only, not the table's")
    a = ap.parse_args()
    PUTTY_ONLY[0] = a.putty_only
    rec: list[dict[str, np.ndarray]] = []
    orig = _gripper.GripHold.update

    def update(self):  # read the contacts after every physics step, then the hold as usual
        rec.append(contact_moments(self.c, self.tool_body, self.robot_body, self.T_com_tool))
        APPLIED.clear()  # the force applied after the last step acted in this one
        APPLIED.extend((x, f) for b, x, f in pending if b == self.tool_body)
        counted[0] += bool(APPLIED)
        pending.clear()
        return orig(self)

    pending: list[tuple[int, np.ndarray, np.ndarray]] = []
    counted = [0]
    from pybullet_utils.bullet_client import BulletClient

    def applied(self, body, link, force, pos, flags):  # record the material's pushes (world frame), then push
        if flags == p.WORLD_FRAME:
            pending.append((body, np.asarray(pos, dtype=float), np.asarray(force, dtype=float)))
        return p.applyExternalForce(body, link, force, pos, flags, physicsClientId=self._client)

    g = ROBOTIQ_2F85
    grip = dataclasses.replace(g, pad_radius_m=a.hold_nm / (g.fingers * 2 / 3 * g.friction * g.grip_force_n))
    _gripper.GripHold.update = update
    BulletClient.applyExternalForce = applied  # a class attribute: found before the client's __getattr__
    try:
        skill = learn_skill(C.TASK.demonstrate(20, a.seed))
        m = ev.evaluate_task(C.TASK, ur5e.create(), skill, trials=a.trials, seed=a.seed, condition="method", gripper=grip)
    finally:
        _gripper.GripHold.update = orig
        del BulletClient.applyExternalForce
    print(f"trials: {[(t.result.success, t.result.details['two_pieces'] == 1.0, round(t.result.details['putty_moved_mm'], 1), round(t.result.details['peak_edge_force_N'], 1)) for t in m.trials]} "
          f"(success, two pieces, moved mm, peak edge force N); steps with the along-edge resistance applied: {counted[0]}")
    print("| about | peak about the blade normal (N m) | 99th percentile |M| (N m) | steps over 0.94 N m |\n|---|---|---|---|")
    for k in POINTS:
        M = np.array([r[k] for r in rec])
        n = np.linalg.norm(M, axis=1)
        print(f"| {k} | {np.abs(M[:, 1]).max():.2f} | {np.percentile(n, 99):.2f} | {int((n > 0.94).sum())} |")


if __name__ == "__main__":
    main()

"""A parallel gripper's friction hold: the tool held by friction up to a force and torque limit, and
slipping in the hand beyond it.

The hold is two pybullet constraints between the flange and the tool's centre of mass: a
point-to-point constraint whose force is capped at the grip's friction force limit, and a fixed
constraint (rotation) whose torque is capped at the grip's friction torque limit (its three linear rows
add that figure in newtons to the force limit: under 1 % with the 2F-85's figures). Both sit at the
centre of mass because pybullet's solver does not hold a tool with the two at different points once
the fixed one saturates (measured: a 30 N pull at the flange, a fifth of the force limit, slipped the
tool 35 mm), so torques are limited about the tool's centre of mass, not about the pads (a tool held
near its centre of mass differs little). Within the limits the solver holds the tool; beyond them the
tool moves in the hand, and :meth:`GripHold.update` (called after every physics step) makes the slip
permanent by re-anchoring the constraints where the tool now is, as friction would (a slipped grip does
not spring back): its turn when the torque limit was reached, its shift when the force limit was. Only a hold loaded to a limit slips: pybullet's solver can leave the tool behind the
hand for a step far below the limits (a pen's first contact with the table: 0.6 mm at 30 N, measured),
and that lag the constraints correct. The slip is measured as the tool's displacement in the hand from the grasp it started
at.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pybullet as p

from .. import se3


@dataclass(frozen=True)
class Gripper:
    """A parallel gripper's hold on a tool (SI units).

    ``force_limit_n`` = ``fingers * friction * grip_force_n`` (Coulomb friction at each finger pad);
    ``torque_limit_nm`` = ``fingers * 2/3 * friction * grip_force_n * pad_radius_m`` (the torsional
    friction of a uniformly pressed circular patch), taken for every axis (for the axes in the pads'
    plane the pads' pressure resists as well, so this is the lower bound). ``slip_m``/``slip_rad`` is
    the drift of the tool in the hand counted as slip (the solver's own compliance stays below it).
    """

    name: str
    grip_force_n: float
    friction: float
    fingers: int = 2
    pad_radius_m: float = 0.01
    slip_m: float = 2e-4
    slip_rad: float = float(np.deg2rad(0.2))
    source: str = ""

    @property
    def force_limit_n(self) -> float:
        """The largest force (N) the grip passes to the tool without slipping."""
        return self.fingers * self.friction * self.grip_force_n

    @property
    def torque_limit_nm(self) -> float:
        """The largest torque (N m) the grip passes to the tool without turning in the hand."""
        return self.fingers * 2.0 / 3.0 * self.friction * self.grip_force_n * self.pad_radius_m


#: Robotiq 2F-85 at its largest grip force (235 N; its range is 20 to 235 N, Robotiq 2F-85 & 2F-140
#: instruction manual, mechanical specifications) with silicone fingertips and the static friction
#: coefficient 0.3 Robotiq's manuals give as tested for them (Hand-E instruction manual, "Payload and
#: force": W = 2 F Cf / Sf), on pads pressed over a 10 mm radius: 141 N, 0.94 N m
ROBOTIQ_2F85 = Gripper("Robotiq 2F-85", grip_force_n=235.0, friction=0.3, fingers=2, pad_radius_m=0.01,
                       source="Robotiq 2F-85/2F-140 instruction manual (grip force 20-235 N); Robotiq Hand-E "
                              "instruction manual (silicone fingertip static friction 0.3, W = 2 F Cf / Sf)")


#: a constraint row this close to its limit (share) counts as at the limit
SATURATED = 0.98


class GripHold:
    """The friction hold of ``tool_body`` at ``T_flange_tool`` by the flange link ``flange`` of
    ``robot_body`` (pybullet ids) in ``client``; ``T_com_tool`` is the tool's frame in its centre
    of mass frame (pybullet anchors constraints at the centre of mass)."""

    def __init__(self, client: object, robot_body: int, flange: int, tool_body: int, T_flange_tool: np.ndarray,
                 T_com_tool: np.ndarray, gripper: Gripper) -> None:
        self.c, self.robot_body, self.flange, self.tool_body = client, robot_body, flange, tool_body
        self.gripper, self.T_com_tool = gripper, np.asarray(T_com_tool, dtype=float)
        self.T_grasp = np.asarray(T_flange_tool, dtype=float).copy()  # the grasp the hold started at
        self.T_anchor = self.T_grasp.copy()  # the grasp it holds now (moved by slip)
        self.slip_path_m = 0.0
        self.slip_path_rad = 0.0
        self.slips = 0
        self.p2p, self.fixed = self._make()

    def _make(self) -> tuple[int, int]:
        """The two constraints holding the tool's centre of mass frame at ``T_flange_com`` (from
        :attr:`T_anchor`): the point-to-point one (force) and the fixed one (torque)."""
        T_flange_com = self.T_anchor @ se3.inv(self.T_com_tool)
        pos, quat = (x.tolist() for x in se3.pq_from_transform(T_flange_com))
        c = self.c
        p2p = c.createConstraint(self.robot_body, self.flange, self.tool_body, -1, p.JOINT_POINT2POINT, [0, 0, 0],
                                 parentFramePosition=pos, childFramePosition=[0, 0, 0])
        fixed = c.createConstraint(self.robot_body, self.flange, self.tool_body, -1, p.JOINT_FIXED, [0, 0, 0],
                                   parentFramePosition=pos, childFramePosition=[0, 0, 0], parentFrameOrientation=quat)
        c.changeConstraint(p2p, maxForce=self.gripper.force_limit_n)
        c.changeConstraint(fixed, maxForce=self.gripper.torque_limit_nm)
        return p2p, fixed

    def held(self) -> np.ndarray:
        """The grasp ``T_flange_tool`` (4, 4) as the bodies are now."""
        st = self.c.getLinkState(self.robot_body, self.flange, computeForwardKinematics=True)
        T_world_flange = se3.transform_from_pq(st[4], st[5])
        pos, quat = self.c.getBasePositionAndOrientation(self.tool_body)
        T_world_tool = se3.transform_from_pq(pos, quat) @ self.T_com_tool
        return se3.inv(T_world_flange) @ T_world_tool

    def saturated(self) -> bool:
        """Whether the last physics step loaded the hold to a limit (:meth:`limits`, either)."""
        return any(self.limits())

    def limits(self) -> tuple[bool, bool]:
        """Which limits the last physics step loaded the hold to: a row of the point-to-point
        constraint at the force limit, and an angular row of the fixed one at the torque limit
        (within :data:`SATURATED`). pybullet's solver can leave the tool behind the hand for a step
        with the hold far below its limits (a hard contact stopping a moving arm); that lag is
        corrected by the constraints and is not slip."""
        f = np.abs(np.asarray(self.c.getConstraintState(self.p2p), dtype=float))
        t = np.abs(np.asarray(self.c.getConstraintState(self.fixed), dtype=float))[3:6]
        return (bool(f.max(initial=0.0) >= SATURATED * self.gripper.force_limit_n),
                bool(t.max(initial=0.0) >= SATURATED * self.gripper.torque_limit_nm))

    def update(self) -> bool:
        """After a physics step: when the hold was at a limit (:meth:`limits`) and the tool has moved
        in the hand past the slip tolerance, the hold is re-anchored where the tool is (the slip stays),
        in what that limit holds only: at the torque limit the tool's turn about its centre of mass, at
        the force limit its centre of mass's shift. The other part of the tool's offset from the anchor
        is the solver's lag under a hold within that limit, which the constraints take back (a hand
        whose pads turn on a handle does not also let it ride along them). True when it slipped."""
        T = self.held()
        dp, dr = se3.pose_distance(self.T_anchor, T)
        if dp <= self.gripper.slip_m and dr <= self.gripper.slip_rad:
            return False
        force, torque = self.limits()
        if not (force or torque):
            return False
        inv_com = se3.inv(self.T_com_tool)
        C_old, C_now = self.T_anchor @ inv_com, T @ inv_com  # the centre of mass frame in the flange's
        C_new = C_old.copy()
        if torque:
            C_new[:3, :3] = C_now[:3, :3]
        if force:
            C_new[:3, 3] = C_now[:3, 3]
        T_new = C_new @ self.T_com_tool
        dp, dr = se3.pose_distance(self.T_anchor, T_new)
        self.slip_path_m += dp
        self.slip_path_rad += dr
        self.slips += 1
        self.T_anchor = T_new
        self.remove()
        self.p2p, self.fixed = self._make()
        return True

    def slip(self) -> dict[str, float]:
        """The tool's slip in the hand: ``slip_mm``/``slip_deg`` from the starting grasp to the one held
        now, ``slip_path_mm``/``slip_path_deg`` summed over every slip, and how many steps slipped."""
        dp, dr = se3.pose_distance(self.T_grasp, self.T_anchor)
        return {"slip_mm": dp * 1000.0, "slip_deg": float(np.degrees(dr)), "slip_path_mm": self.slip_path_m * 1000.0,
                "slip_path_deg": float(np.degrees(self.slip_path_rad)), "slip_steps": float(self.slips)}

    def remove(self) -> None:
        """Let go."""
        self.c.removeConstraint(self.p2p)
        self.c.removeConstraint(self.fixed)


__all__ = ["ROBOTIQ_2F85", "GripHold", "Gripper"]

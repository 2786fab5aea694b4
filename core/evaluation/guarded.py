"""A guarded move at the skill's contact: at the contact pose, the tool goes on along its own
axis until it feels the surface, within a bounded travel, and the rest of the trajectory is run that
much further along the axis.

The planned contact pose comes from perceived poses (the object's, the grasp's); millimetres of error
along the tool's axis put a pen above its paper or a driver above its slot. A robot that must touch a
surface it only sees does what a person does with closed eyes: moves towards it slowly until it feels
the contact (a *guarded move*, e.g. Mason 1981, "Compliance and force control for computer controlled
manipulators"; the UR's "until contact" move). The task asks for it through ``sim_params``::

    "guarded_contact": {"axis": (0, 0, 1), "force_n": 1.0, "travel_m": 0.015, "speed_m_s": 0.02}

``axis`` (tool frame, unit): the way the tool advances to meet the surface; ``force_n``: the contact
force on the tool (normal forces of its contacts with anything but the robot, N) that ends the search;
``travel_m``: the farthest it goes past the plan; ``speed_m_s``: how fast. The search runs once, after
the first ``functional`` waypoint (the contact pose) is reached and before the second; if the plan already
presses with ``force_n`` it ends at once (nothing changes). It never backs off: a plan that presses too
deep is run as planned.

A *seating search* (``sim_params["seat_search"]``, :func:`seat_search`) is the same sense used to find a
narrow opening the plan misses by a fraction of a millimetre, as a person finds a screw's slot with the
blade: stop short of the planned contact, then probe down at a row of small offsets across the opening
until the tool's end goes in (it is felt at the planned depth, not a slot's depth short of it on the
rim). It is the probing search of peg-in-hole assembly under position uncertainty (Chhatpar and Branicky
2001, "Search strategies for peg-in-hole assemblies with position uncertainty", IROS), on one axis::

    "seat_search": {"axis": (0, 0, 1), "across": (0, 1, 0), "lift_m": 0.0025, "step_m": 0.00015,
                    "reach_m": 0.00105, "accept_m": 0.00075, "travel_m": 0.0005, "force_n": 1.0,
                    "speed_m_s": 0.02}

It runs once, in place of the last stretch of the approach to the first functional waypoint; the rest of
the trajectory is run from the seat it found (moved by its offset). Nothing in it moves the object or
the tool but the arm's joints.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def contact_force_n(world: Any, arm: Any, tool: str = "tool") -> float:
    """The sum of the normal forces (N) of the tool's contacts with every body but the robot."""
    c = world.client
    return float(sum(max(pt[9], 0.0) for pt in c.getContactPoints(world.body(tool)) if pt[2] != arm.body))


def joint_offset(world: Any, arm: Any, q: np.ndarray, shift_world: np.ndarray) -> np.ndarray:
    """Joint change (dof,) that moves the flange by ``shift_world`` (3,, m) without turning it, to first
    order at joints ``q`` (least squares through the arm's 6 x dof Jacobian)."""
    c = world.client
    movable = [j for j in range(c.getNumJoints(arm.body)) if c.getJointInfo(arm.body, j)[2] != 4]  # 4: fixed
    pos = {j: s[0] for j, s in zip(movable, c.getJointStates(arm.body, movable))}
    pos.update(dict(zip(arm.joint_indices, np.asarray(q, dtype=float))))
    zeros = [0.0] * len(movable)
    Jv, Jw = c.calculateJacobian(arm.body, arm.flange_index, [0.0, 0.0, 0.0], [pos[j] for j in movable], zeros, zeros)
    cols = [movable.index(j) for j in arm.joint_indices]
    J = np.vstack([np.asarray(Jv)[:, cols], np.asarray(Jw)[:, cols]])
    twist = np.concatenate([np.asarray(shift_world, dtype=float), np.zeros(3)])
    return np.linalg.lstsq(J, twist, rcond=None)[0]


def guarded_search(world: Any, arm: Any, q: np.ndarray, spec: dict[str, Any], prm: dict[str, Any],
                   step: Any) -> tuple[float, np.ndarray]:
    """Advance the tool from joints ``q`` along its axis (``spec``, see the module docstring) until the
    contact force reaches ``spec["force_n"]`` or ``spec["travel_m"]`` is used up. ``step(q_target)``
    sets the motors and runs one physics step. Returns the distance advanced (m) and the world shift."""
    T_world_tool = arm.tool_pose()
    axis_world = T_world_tool[:3, :3] @ (np.asarray(spec["axis"], dtype=float) / np.linalg.norm(spec["axis"]))
    travel, force, ds = float(spec["travel_m"]), float(spec["force_n"]), float(spec["speed_m_s"]) * prm["time_step"]
    d = 0.0
    while contact_force_n(world, arm) < force and d < travel:
        d = min(travel, d + ds)
        step(q + joint_offset(world, arm, q, d * axis_world))
    for _ in range(int(round(0.05 / prm["time_step"]))):  # let the press settle at the found depth
        step(q + joint_offset(world, arm, q, d * axis_world))
    return d, d * axis_world


def seat_offsets(step_m: float, reach_m: float) -> np.ndarray:
    """The seating search's lateral offsets (m) along its search direction, nearest first:
    ``0, +s, -s, +2 s, -2 s, ...`` up to ``reach_m``."""
    n = int(np.floor(reach_m / step_m + 1e-9))
    return np.array([0.0] + [sgn * k * step_m for k in range(1, n + 1) for sgn in (1.0, -1.0)])


def seat_search(world: Any, arm: Any, q_above: np.ndarray, R_world_tool: np.ndarray, spec: dict[str, Any],
                prm: dict[str, Any], step: Any) -> tuple[np.ndarray, dict[str, Any], np.ndarray]:
    """Probe for the place where the tool's end drops into a narrow opening (a blade into a slot), from
    joints ``q_above``: the planned contact lifted ``spec["lift_m"]`` back along the tool's axis.

    At each lateral offset of :func:`seat_offsets` (``spec["step_m"]``, ``spec["reach_m"]``) along the
    tool-frame direction ``spec["across"]``, the tool moves there at the lifted height, then goes down
    along its axis ``spec["axis"]`` at ``spec["speed_m_s"]`` until the contact force (:func:`contact_force_n`)
    reaches ``spec["force_n"]`` or it is ``spec["travel_m"]`` past the plan. It is *seated* when the
    contact is felt no more than ``spec["accept_m"]`` short of the planned contact depth (a blade on the
    rim stops a slot's depth short); otherwise it goes back up and tries the next offset. A probe that
    feels nothing down to its travel's end ends the search unseated (the plan meets nothing there). ``step(q)``
    sets the motors and runs one physics step; the directions are turned into the world by the planned
    tool orientation ``R_world_tool`` (3, 3). Returns the world shift (3,) of the seat from the plan
    (the offset, and along the axis how far the felt contact lies past the plan when it does, never
    back), what it found (``seated``, ``offset_mm`` along ``across``, ``felt_mm``: the last probe's
    depth past the plan where it felt the contact, negative when short of it, or its travel's end when it
    felt nothing; ``probes``) and the joints it holds at the end. Not
    seated: it goes down to the plan's own pose (shift 0), so the trajectory runs as planned.
    """
    R = np.asarray(R_world_tool, dtype=float)
    axis = R @ (np.asarray(spec["axis"], dtype=float) / np.linalg.norm(spec["axis"]))
    across = R @ (np.asarray(spec["across"], dtype=float) / np.linalg.norm(spec["across"]))
    lift, ds = float(spec["lift_m"]), float(spec["speed_m_s"]) * prm["time_step"]
    force = float(spec["force_n"])

    # joint_offset is linear in the shift: its joints for the three world axes, once
    basis = np.array([joint_offset(world, arm, q_above, e) for e in np.eye(3)])

    def at(offset: np.ndarray) -> np.ndarray:  # the joints holding the tool ``offset`` (world, m) from q_above
        return q_above + offset @ basis

    def go(a: np.ndarray, b: np.ndarray) -> None:  # straight from offset a to b (world, m) at the probe speed
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / ds)))
        for j in range(1, n + 1):
            step(at(a + (b - a) * j / n))

    def back_to_plan(here: np.ndarray, top: np.ndarray, found: dict[str, Any]) -> tuple[np.ndarray, dict[str, Any], np.ndarray]:
        """Not seated: up to the lifted height, over the plan, down to it (as without the search)."""
        go(here, top)
        if np.any(top != 0.0):
            go(top, np.zeros(3))
            top = np.zeros(3)
        go(top, lift * axis)
        return np.zeros(3), found, at(lift * axis)

    offsets = seat_offsets(float(spec["step_m"]), float(spec["reach_m"]))
    deepest = lift + float(spec["travel_m"])
    here, felt = np.zeros(3), -np.inf
    for i, o in enumerate(offsets):
        top = o * across
        go(here, top)
        d = 0.0
        while contact_force_n(world, arm) < force and d < deepest:
            d = min(deepest, d + ds)
            step(at(top + d * axis))
        here, felt = top + d * axis, d - lift
        if contact_force_n(world, arm) < force:  # nothing felt down to the travel's end: nothing to seat in
            return back_to_plan(here, top, {"seated": False, "offset_mm": 0.0, "felt_mm": felt * 1000.0, "probes": i + 1})
        if felt >= -float(spec["accept_m"]):
            found = {"seated": True, "offset_mm": o * 1000.0, "felt_mm": felt * 1000.0, "probes": i + 1}
            return top + max(0.0, felt) * axis, found, at(here)
        go(here, top)
        here = top
    return back_to_plan(here, here, {"seated": False, "offset_mm": 0.0, "felt_mm": felt * 1000.0, "probes": len(offsets)})

"""screw: a slotted screwdriver drives a slotted screw into a board (finite effects, section 3.3.1).

Scene: a 10 x 10 x 2 cm board on the table with a slotted screw standing in it (head 8 mm across,
slot 1.2 mm wide and 1.5 mm deep, 2.5 mm pitch). The screw's frame sits at the centre of the top
of its head, z out of the board along the screw axis, x along the slot. The screwdriver is a
6 cm handle, a 5 cm shaft and a 6 mm wide, 1 mm thick flat tip (0.1 mm play either side in the
slot); its frame is at the top of the handle, z down the shaft, x along the tip's blade. The tip
fits the slot in two ways, 180 degrees apart about the screw axis.

The screw is a body on two joints in the board: it turns about its axis, held back by the
thread's friction (a joint velocity motor of at most :data:`THREAD_TORQUE_NM`: it holds the joint
still until the torque on it exceeds that, and resists with it while turning, i.e. dry friction),
and the thread is a constraint that sets its advance into the board to ``pitch * turns`` after every
physics step (:meth:`Screw.monitor`). Nothing else moves it: the screwdriver collides with the head,
whose collision shape has the slot, so the screw turns only from the torque the tip's faces pass to
the slot's walls through contact. A tip turned 90 degrees from the slot rests on the head (its
friction there, 0.02, cannot reach the thread's torque), one off the slot's centre by more than the
slot's 0.1 mm play sits on the rim; neither turns it (measured: 0.000 of the asked turn). That needs
the head's own friction and inertia (set one per ``changeDynamics`` call), a small collision margin
on the driver (:data:`COLLISION_MARGIN_M`) and the finer physics of :attr:`Screw.sim_params`.

Metric: the tip-slot position error at contact (mm, tip end to the slot bottom's centre at the
first functional waypoint); details: the angle errors there (deg), the largest tilt of the
driver's axis from the screw's while driving, the advance achieved and requested (mm). Success
(two-sided): the advance within 10 % of the request (``|advance / requested - 1| <= 0.1``, so
driving too far fails as well) and the driver's axis within 2 degrees of the screw's throughout
the functional part.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tooluse.core import se3
from tooluse.core.documents import Demonstrations, Pose, TaskConfig, TaskParams
from tooluse.core.hookspecs import hookimpl
from tooluse.core.interfaces import TrialResult

from ._common import Part, TaskBase, shape_arrays, ToolModel, Rx, Rz, Tr, flange_box, grasp, noisy_demo, sample_xy

PITCH_M = 0.0025
HEAD_R_M = 0.004
HEAD_H_M = 0.003
SLOT_W_M = 0.0012
SLOT_DEPTH_M = 0.0015
SHANK_R_M = 0.002
BOARD = (0.10, 0.10, 0.02)
HANDLE = (0.012, 0.06)  # radius, length
SHAFT = (0.003, 0.05)
TIP = (0.006, 0.001, 0.005)  # blade width (x), thickness (y), length (z)
#: the tip's end on the tool z axis (m from the tool frame)
TIP_END_M = HANDLE[1] + SHAFT[1] + TIP[2]
#: the screw's motion in its own frame: (omega, v), turning about -z (clockwise from above) into the board
S_SCREW = np.array([0.0, 0.0, -1.0, 0.0, 0.0, -PITCH_M / (2 * np.pi)])
#: the thread's friction (N m): the torque that turns the screw in the board; about a small wood
#: screw's driving torque (chosen)
THREAD_TORQUE_NM = 0.3
#: the turning screw's moment of inertia (kg m^2)
SCREW_INERTIA = 1e-4
#: the thread holds the advance with this force (N) and gain
THREAD_FORCE_N = 2000.0
#: friction of the tip on the head (steel on steel)
TIP_FRICTION = 0.02
#: the screwdriver's collision margin (m): pybullet's default rounds its 1 mm tip so that an aligned tip
#: reads 0.88 mm "inside" a slot wall with a normal 26 degrees off horizontal (getClosestPoints)
COLLISION_MARGIN_M = 1e-4
SUCCESS_MM, SUCCESS_DEG, SUCCESS_ADVANCE_TOL = 1.0, 2.0, 0.1
#: the seating search at the contact (:func:`tooluse.core.evaluation.guarded.seat_search`): stop 2.5 mm short
#: of the planned contact (1 mm above the rim), then probe down at offsets across the blade (tool y) every
#: 0.15 mm (under the 0.2 mm the slot leaves a 1 mm blade, so one probe lands within the 0.1 mm play) out to
#: 1.05 mm (the learned contact's across error over seeds 0-99: p99 0.86 mm, largest 1.01 mm); seated when
#: the blade is felt less than half the slot's depth short of the planned contact
SEAT_SEARCH = {"axis": (0.0, 0.0, 1.0), "across": (0.0, 1.0, 0.0), "lift_m": 0.0025, "step_m": 0.00015,
               "reach_m": 0.00105, "accept_m": SLOT_DEPTH_M / 2, "travel_m": 0.001, "force_n": 1.0,
               "speed_m_s": 0.02}
#: turns demonstrated, and turns asked in trials (the wrists' joint ranges allow about half a turn
#: on Baxter and the youBot without letting go of the handle)
DEMO_TURNS = (0.6, 1.0)
TRIAL_TURNS = (0.25, 0.45)

SCREWDRIVER = ToolModel("slotted_screwdriver", (
    Part("cylinder", (HANDLE[0], HANDLE[1]), Tr(0, 0, HANDLE[1] / 2), (0.85, 0.15, 0.1, 1.0)),
    Part("cylinder", (SHAFT[0], SHAFT[1]), Tr(0, 0, HANDLE[1] + SHAFT[1] / 2), (0.7, 0.7, 0.75, 1.0)),
    Part("box", TIP, Tr(0, 0, HANDLE[1] + SHAFT[1] + TIP[2] / 2), (0.6, 0.6, 0.65, 1.0)),
), mass=0.08, friction=0.05)

SCREW_RGBA = (0.8, 0.75, 0.5, 1.0)


def _head_parts() -> list[tuple[str, tuple[float, ...], np.ndarray]]:
    """The screw's collision parts (screw frame): the head below the slot, the head either side of
    the slot (each as four boxes inside the head's circle, so the slot's walls run to within 0.13 mm
    of the rim and a tip slid along the slot still meets both), the shank."""
    parts = [("cylinder", (HEAD_R_M, HEAD_H_M - SLOT_DEPTH_M), Tr(0, 0, -SLOT_DEPTH_M - (HEAD_H_M - SLOT_DEPTH_M) / 2)),
             ("cylinder", (SHANK_R_M, 0.03), Tr(0, 0, -HEAD_H_M - 0.015))]
    y_cuts = (SLOT_W_M / 2, 0.001, 0.0016, 0.0025, 0.0036)
    for side in (-1.0, 1.0):
        for y0, y1 in zip(y_cuts[:-1], y_cuts[1:]):
            half_x = np.sqrt(HEAD_R_M ** 2 - y1 ** 2)
            parts.append(("box", (2 * half_x, y1 - y0, SLOT_DEPTH_M), Tr(0, side * (y0 + y1) / 2, -SLOT_DEPTH_M / 2)))
    return parts


def add_screw(world: Any, T_world_screw: np.ndarray, name: str = "screw") -> int:
    """The screw as a pybullet multibody at ``T_world_screw``: a fixed, shapeless base, a prismatic
    joint along -z (advance, m) and a revolute joint about -z (turning in, rad) carrying the head
    with its slot and the shank. Registered under ``name``; its base frame is the start pose."""
    import pybullet as p

    c = world.client
    col, vis = shape_arrays(c, [Part(shape, tuple(size), T, SCREW_RGBA) for shape, size, T in _head_parts()])
    slider = c.createCollisionShape(p.GEOM_SPHERE, radius=0.001)
    pos, quat = se3.pq_from_transform(se3.check_transform(T_world_screw))
    body = c.createMultiBody(
        0.0, -1, -1, pos.tolist(), quat.tolist(),
        linkMasses=[0.05, 0.05], linkCollisionShapeIndices=[slider, col], linkVisualShapeIndices=[-1, vis],
        linkPositions=[[0, 0, 0], [0, 0, 0]], linkOrientations=[[0, 0, 0, 1]] * 2,
        linkInertialFramePositions=[[0, 0, 0]] * 2, linkInertialFrameOrientations=[[0, 0, 0, 1]] * 2,
        linkParentIndices=[0, 1], linkJointTypes=[p.JOINT_PRISMATIC, p.JOINT_REVOLUTE],
        linkJointAxis=[[0, 0, -1], [0, 0, -1]])
    c.setCollisionFilterGroupMask(body, 0, 0, 0)  # the slider is only a joint carrier
    # the head's inertia is a few grams at 4 mm: the solver's residuals would spin it; give it that of
    # the screw with the wood around its thread (chosen)
    # one figure per call: pybullet put these on the base (link -1) when given together for link 1
    c.changeDynamics(body, 1, lateralFriction=TIP_FRICTION)
    c.changeDynamics(body, 1, linearDamping=0.0, angularDamping=0.0)
    c.changeDynamics(body, 1, localInertiaDiagonal=[SCREW_INERTIA] * 3)
    for j in (0, 1):
        c.changeDynamics(body, j, jointDamping=0.0)
    # the thread's friction holds the turn; the advance follows it (both kept by Screw.monitor)
    thread_friction(world, body)
    set_thread(world, body, 0.0)
    if name in world.bodies:
        raise ValueError(f"a body named {name!r} already exists")
    world.bodies[name] = body
    return body


def set_thread(world: Any, body: int, theta: float) -> None:
    """Hold the screw's advance at ``pitch * theta / 2 pi`` (a stiff position motor and joint limits
    0.05 mm either side): the thread as a constraint."""
    import pybullet as p

    a = PITCH_M * theta / (2 * np.pi)
    c = world.client
    c.changeDynamics(body, 0, jointLowerLimit=a - 5e-5, jointUpperLimit=a + 5e-5)
    c.setJointMotorControl2(body, 0, p.POSITION_CONTROL, targetPosition=a, force=THREAD_FORCE_N,
                            positionGain=1.0, velocityGain=1.0)


def thread_friction(world: Any, body: int) -> None:
    """The thread's friction: a velocity motor holding the turn still with at most :data:`THREAD_TORQUE_NM`."""
    import pybullet as p

    world.client.setJointMotorControl2(body, 1, p.VELOCITY_CONTROL, targetVelocity=0.0,
                                       force=THREAD_TORQUE_NM, velocityGain=1.0)


def screw_turn(world: Any, name: str = "screw") -> tuple[float, float]:
    """``(turned, advanced)``: the screw's turn into the board (rad) and advance (m) now."""
    c = world.client
    b = world.body(name)
    return float(c.getJointState(b, 1)[0]), float(c.getJointState(b, 0)[0])


def contact_pose(k: int) -> np.ndarray:
    """``T_tool_man`` of contact member ``k`` (0 or 1): the tip's end at the slot bottom, blade along
    the slot, turned ``k * 180`` degrees about the screw axis."""
    return Tr(0.0, 0.0, TIP_END_M - SLOT_DEPTH_M) @ Rx(np.pi) @ Rz(k * np.pi)


def screw_pose(xy: np.ndarray, yaw: float, protrusion_m: float) -> np.ndarray:
    """``T_world_screw`` of a screw standing in the board with its head top ``protrusion_m`` above it."""
    return Tr(xy[0], xy[1], BOARD[2] + protrusion_m) @ Rz(yaw)


def advance_m(T_start: np.ndarray, T_now: np.ndarray) -> float:
    """How far (m) the screw has moved into the board along its axis from ``T_start``."""
    return float(-(se3.inv(T_start) @ T_now)[2, 3])


def tip_errors(T_world_screw: np.ndarray, T_world_tool: np.ndarray) -> tuple[float, float]:
    """Position (m) and angle (rad) error of the tool against the nearer of the two contact poses."""
    T_man_tool = se3.inv(T_world_screw) @ T_world_tool
    best = (np.inf, np.inf)
    for k in (0, 1):
        d, a = se3.pose_distance(T_man_tool, se3.inv(contact_pose(k)))
        best = min(best, (d, a), key=lambda x: x[1])
    tip = (T_man_tool @ np.array([0.0, 0.0, TIP_END_M, 1.0]))[:3]
    return float(np.linalg.norm(tip - [0.0, 0.0, -SLOT_DEPTH_M])), float(best[1])


class Screw(TaskBase):
    """The screw-driving task plugin (see the module docstring)."""

    name = "screw"
    metric = "tip-slot position error at contact"
    unit = "mm"
    higher_is_better = False
    success_label = "aligned and driven"
    tool_model = SCREWDRIVER
    manipulandum_name = "slotted_screw"
    _grasps = (grasp(0.0, 0.0), grasp(0.02, 90.0), grasp(-0.01, -45.0, 0.005))
    #: a finer physics step and more solver iterations than the other tasks: at 1/240 s and 30 iterations
    #: pybullet's solver passes a tip's push on the slot's walls as a soft spring (0.005 N m for 16 degrees
    #: of turn into a wall, then the tip rides up out of the slot), far from the thread's 0.3 N m; at
    #: 1/960 s and 300 iterations the tip turns the screw with the thread's torque (the joint's friction
    #: motor at its 0.3 N m limit), 2-4 % behind it (measured: advance 0.96-0.98 of the request; 1/960 s
    #: and 100 iterations 0.87-0.92, 1/2400 s and 100 iterations 0.97-0.985), at ~4 s of CPU a trial
    sim_params = {"dt": 0.1, "settle_s": 0.2, "position_gain": 0.5, "time_step": 1.0 / 960.0, "solver_iterations": 300,
                  "seat_search": SEAT_SEARCH}

    # ------------------------------------------------------------------ configurations
    def _place(self, rng: np.random.Generator, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        xy = sample_xy(rng, lower, upper, 0.02)
        return screw_pose(xy, rng.uniform(-np.pi, np.pi), rng.uniform(0.008, 0.012))

    def sample_config(self, rng: np.random.Generator, workspace: Any | None = None) -> TaskConfig:
        """A screw at a new place and slot angle, to be driven 0.25-0.45 turns (``params.turns``)."""
        lo, hi = flange_box(workspace, ((0.40, 0.60), (-0.15, 0.15)))
        T_start = self._place(rng, lo, hi)
        turns = float(rng.uniform(*TRIAL_TURNS))
        T_goal = T_start @ se3.se3_exp(S_SCREW, 2 * np.pi * turns)
        return TaskConfig(manipulandum_start=Pose.from_matrix(T_start), manipulandum_goal=Pose.from_matrix(T_goal),
                          params=TaskParams(turns=turns))

    # ------------------------------------------------------------------ demonstrations
    def keyframes(self, T_start: np.ndarray, turns: float, k: int) -> list[np.ndarray]:
        """Taught keyframes: above and aside, 4 cm above the slot and aligned, down into the slot,
        turning in 60 degree steps with the screw, straight up off the head."""
        T_man_tool = se3.inv(contact_pose(k))
        theta = 2 * np.pi * turns
        steps = int(np.ceil(theta / np.deg2rad(60.0)))
        func = [T_start @ se3.se3_exp(S_SCREW, theta * j / steps) @ T_man_tool for j in range(steps + 1)]
        T_goal = T_start @ se3.se3_exp(S_SCREW, theta)
        return ([T_start @ Tr(0.05, 0.0, 0.08) @ T_man_tool, T_start @ Tr(0.0, 0.0, 0.04) @ T_man_tool]
                + func + [T_goal @ Tr(0.0, 0.0, 0.06) @ T_man_tool])

    def demonstrate(self, n: int = 20, seed: int = 0) -> Demonstrations:
        """``n`` screws at varied places and slot angles driven 0.6-1 turn, either tip orientation."""
        rng = np.random.default_rng(seed)
        demos = []
        for _ in range(n):
            T_start = self._place(rng, np.array([0.40, -0.15]), np.array([0.60, 0.15]))
            turns = float(rng.uniform(*DEMO_TURNS))
            T_goal = T_start @ se3.se3_exp(S_SCREW, 2 * np.pi * turns)
            demos.append(noisy_demo(rng, T_start, T_goal, self.keyframes(T_start, turns, int(rng.integers(2)))))
        return self._document(demos)

    # ------------------------------------------------------------------ simulation
    def build_scene(self, world: Any, config: TaskConfig) -> dict[str, Any]:
        """The table, the board under the screw and the screw at its start pose."""
        T_start = config.manipulandum_start.matrix()
        world.add_table()
        T_board = Tr(T_start[0, 3], T_start[1, 3], BOARD[2] / 2)
        world.add_box("board", tuple(b / 2 for b in BOARD), T_board, mass=0.0, rgba=(0.7, 0.55, 0.35, 1.0))
        add_screw(world, T_start, "screw")
        c = world.client
        for other in ("board", "table"):  # the shank stands in its hole: only the thread holds it
            for link in (0, 1):
                c.setCollisionFilterPair(world.body("screw"), world.body(other), link, -1, 0)
        return {"screw": "screw", "T_screw_start": T_start}

    def manipulandum_body(self, scene: dict[str, Any]) -> tuple[str, Any]:
        """The screw's body and its model (head and shank, screw frame), for perception."""
        import trimesh

        meshes = []
        for shape, size, T in _head_parts():
            m = (trimesh.creation.box(size) if shape == "box"
                 else trimesh.creation.cylinder(radius=size[0], height=size[1], sections=24))
            meshes.append(m.apply_transform(T))
        return "screw", trimesh.util.concatenate(meshes)

    def add_tool(self, world: Any, T_world_tool: np.ndarray, name: str = "tool") -> None:
        """The screwdriver at ``T_world_tool``; it collides with the screw's head (and its slot), with
        the small collision margin (:data:`COLLISION_MARGIN_M`) the slot's fit needs."""
        self.tool_model.add_to(world, T_world_tool, name)
        self.tool_dynamics(world, name)

    def tool_dynamics(self, world: Any, name: str = "tool") -> None:
        """What the slot's fit needs of whatever body drives the screw (this driver, or a substitute
        tool in ``tooluse eval --tool`` and a handover's receiver): the small collision margin
        (:data:`COLLISION_MARGIN_M`); with pybullet's default a 1 mm blade cannot enter the 1.2 mm slot."""
        world.client.changeDynamics(world.body(name), -1, collisionMargin=COLLISION_MARGIN_M)

    def monitor(self, world: Any, log: dict[str, Any]) -> None:
        """The thread: the screw's advance follows its turn (``pitch`` per turn); and per step the
        driver's axis tilt from the screw's (functional part) and whether the tip is in the slot."""
        st = log.setdefault("screw_state", {"steps": 0, "in_slot_steps": 0, "max_tilt_deg": 0.0})
        body = world.body("screw")
        theta, _ = screw_turn(world)
        set_thread(world, body, theta)
        T_start = log["scene"]["T_screw_start"]
        T_man_tool = se3.inv(T_start @ se3.se3_exp(S_SCREW, theta)) @ world.pose("tool")
        tilt = float(np.degrees(np.arccos(np.clip(-T_man_tool[2, 2], -1.0, 1.0))))
        if log.get("component") == "functional":
            st["steps"] += 1
            st["max_tilt_deg"] = max(st["max_tilt_deg"], tilt)
            tip = (T_man_tool @ np.array([0.0, 0.0, TIP_END_M, 1.0]))[:3]
            st["in_slot_steps"] += bool(abs(tip[1]) < SLOT_W_M / 2 and tip[2] < -0.0002)

    def evaluate(self, world: Any, config: TaskConfig, log: dict[str, Any]) -> TrialResult:
        """Tip-slot errors at contact and the advance achieved (see the module docstring)."""
        T_start = config.manipulandum_start.matrix()
        want = advance_m(T_start, config.manipulandum_goal.matrix()) if config.manipulandum_goal else 0.0
        theta, slid = screw_turn(world)
        got = PITCH_M * theta / (2 * np.pi)  # the thread's advance for the turn the tip passed on
        comps = list(log.get("components", []))
        poses = np.asarray(log.get("tool_poses", np.zeros((0, 4, 4))))
        if "functional" in comps and len(poses) == len(comps):
            pos_m, ang = tip_errors(T_start, poses[comps.index("functional")])
        else:  # no functional part: the closest the tool came
            errs = [tip_errors(T_start, T) for T in poses] or [(np.inf, np.inf)]
            pos_m, ang = min(errs)
        pos_mm, ang_deg = pos_m * 1000.0, float(np.degrees(ang))
        ratio = got / want if want > 0 else 0.0
        st = log.get("screw_state", {})
        tilt = float(st.get("max_tilt_deg", 90.0)) if st.get("steps", 0) else 90.0
        ok = bool(abs(ratio - 1.0) <= SUCCESS_ADVANCE_TOL and tilt <= SUCCESS_DEG)
        return TrialResult(pos_mm, ok, True, {
            "angle_error_deg": ang_deg, "axis_tilt_max_deg": tilt, "advance_mm": got * 1000.0,
            "requested_mm": want * 1000.0, "advance_ratio": ratio, "turns": theta / (2 * np.pi),
            "thread_sag_mm": (slid - got) * 1000.0,
            "in_slot_share": st.get("in_slot_steps", 0) / max(1, st.get("steps", 0))})


TASK = Screw()


@hookimpl
def tooluse_tasks() -> list[Any]:
    """The screw task."""
    return [TASK]

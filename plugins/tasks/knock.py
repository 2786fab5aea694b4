"""knock: strike a target with a hammer (non-pose-based: the target stays where it is).

Scene: a fixed cylindrical target (a bell, 2 cm radius, 4 cm high) on the table. The hammer is a
9 cm handle (held horizontally, along the tool's x axis) with a 7 cm head at its end whose lower
face strikes. The demonstrations approach the round target from any direction, so the learned
contact class is a range about its axis and the robot may strike from whichever side it reaches.

Metric: the peak contact impulse (N s, one physics step) of the striking face on the target.
Success needs a *strike*: a contact of the striking face (points on the face, the target's normal
within 30 degrees of the face's) on the target's top (the face the skill strikes, judged in the
target's own frame: within 4 mm of the plane ``z = TARGET_H`` of the bell's frame, so a target standing
on its side is struck on its top as an upright one is) that the face ran into at
:data:`STRIKE_SPEED_M_S` or faster along its normal (measured the step before the contact), so
the hammer brought at least ``mass * STRIKE_SPEED_M_S`` (0.06 N s) of momentum, and that gave the
target at least that impulse within :data:`STRIKE_WINDOW_S`. A glancing touch (the face sliding
over the top, or lowered onto it slowly, or the hammer's side) is not a strike however hard the
stiff arm then presses: pressing is not knocking.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tooluse.core import se3
from tooluse.core.documents import Demonstrations, Pose, TaskConfig
from tooluse.core.hookspecs import hookimpl
from tooluse.core.interfaces import TrialResult

from ._common import Part, TaskBase, ToolModel, Rz, Tr, flange_box, grasp, noisy_demo, sample_xy

TARGET_R = 0.02
TARGET_H = 0.04
HANDLE_M = 0.09
HEAD = (0.025, 0.025, 0.07)
#: the striking face's centre in the tool frame (tool z points down through the head)
FACE = np.array([HANDLE_M, 0.0, 0.05])
#: the face ends this far inside the target's top at the end of the strike (a firm knock)
PRESS_M = 0.004
#: a strike: the face's approach speed along its normal (m/s) and the window its impulse counts in (s)
STRIKE_SPEED_M_S = 0.2
STRIKE_WINDOW_S = 0.01
FACE_NORMAL_DEG = 30.0

HAMMER = ToolModel("hammer", (
    Part("cylinder", (0.008, HANDLE_M + 0.04), Tr(HANDLE_M / 2 - 0.02, 0, 0) @ se3.transform_from(
        se3.so3_exp([0.0, np.pi / 2, 0.0])), (0.6, 0.4, 0.2, 1.0)),
    Part("box", HEAD, Tr(HANDLE_M, 0, FACE[2] - HEAD[2] / 2), (0.35, 0.35, 0.4, 1.0)),
), mass=0.3, friction=0.5)


def _contact(angle: float) -> np.ndarray:
    """``T_target_tool`` at the end of the strike for an approach from ``angle`` (target frame):
    the face centred on the top, pressed in by :data:`PRESS_M`, tool z down."""
    T_target_face = Rz(angle) @ Tr(0.0, 0.0, TARGET_H - PRESS_M) @ se3.transform_from(se3.so3_exp([np.pi, 0.0, 0.0]))
    return T_target_face @ Tr(*(-FACE))


class Knock(TaskBase):
    """The knock task plugin (see the module docstring).

    The striking face (:attr:`face` its centre, :attr:`face_half_m` half its sides along tool x and
    y) and the mass a strike's momentum is measured against (:attr:`strike_mass_kg`, None: the
    tool model's) are the source hammer's; a substitute tool's path sets its own (``tooluse eval
    --tool``), judged by the same thresholds."""

    face = FACE
    face_half_m = np.array([HEAD[0] / 2, HEAD[1] / 2])
    strike_mass_kg: float | None = None

    name = "knock"
    metric = "peak contact impulse"
    unit = "N s"
    higher_is_better = True
    tool_model = HAMMER
    manipulandum_name = "bell"
    _grasps = (grasp(0.02, 0.0), grasp(0.02, 90.0, T_tool_ref=Tr(0.03, 0, 0)),
               grasp(0.01, -60.0, T_tool_ref=Tr(-0.02, 0, 0)))
    #: a brisk strike: 9 mm waypoints every 20 ms (slowed where joint velocity limits need it)
    sim_params = {"dt": 0.02, "solver_iterations": 30, "settle_s": 0.2}

    def sample_config(self, rng: np.random.Generator, workspace: Any | None = None) -> TaskConfig:
        """The target somewhere inside ``workspace`` (x-y of the flange box), any yaw."""
        lo, hi = flange_box(workspace, ((0.40, 0.65), (-0.2, 0.2)))
        xy = sample_xy(rng, lo, hi, 0.02)
        T = Tr(xy[0], xy[1], 0.0) @ Rz(rng.uniform(-np.pi, np.pi))
        return TaskConfig(manipulandum_start=Pose.from_matrix(T), manipulandum_goal=Pose.from_matrix(T))

    def keyframes(self, T_target: np.ndarray, angle: float) -> list[np.ndarray]:
        """Raised and back, 3 cm above the top, the strike in two steps, lifted off."""
        hit = T_target @ _contact(angle)
        up = lambda dz: Tr(0, 0, dz) @ hit  # noqa: E731
        d = (T_target @ Rz(angle))[:3, 0]
        back = Tr(-0.05 * d[0], -0.05 * d[1], 0.07) @ hit
        return [back, up(0.03 + PRESS_M), up(0.015), hit, up(0.06)]

    def demonstrate(self, n: int = 20, seed: int = 0) -> Demonstrations:
        """``n`` knocks on targets at varied poses, from varied directions, with teaching noise."""
        rng = np.random.default_rng(seed)
        demos = []
        for _ in range(n):
            cfg = self.sample_config(rng)
            T = cfg.manipulandum_start.matrix()
            demos.append(noisy_demo(rng, T, T, self.keyframes(T, rng.uniform(-np.pi, np.pi))))
        return self._document(demos)

    def build_scene(self, world: Any, config: TaskConfig) -> dict[str, Any]:
        """The table and the fixed target."""
        import trimesh

        world.add_table()
        bell = trimesh.creation.cylinder(radius=TARGET_R, height=TARGET_H, sections=32)
        bell.apply_translation([0, 0, TARGET_H / 2])
        world.add_mesh("bell", bell, config.manipulandum_start.matrix(), mass=0.0, rgba=(0.85, 0.7, 0.2, 1.0))
        return {"target": "bell"}

    def manipulandum_body(self, scene: dict[str, Any]) -> tuple[str, Any]:
        """The bell's body and its model (the cylinder standing on its frame), for perception."""
        import trimesh

        bell = trimesh.creation.cylinder(radius=TARGET_R, height=TARGET_H, sections=32)
        bell.apply_translation([0, 0, TARGET_H / 2])
        return "bell", bell

    def on_face(self, a_tool: np.ndarray) -> bool:
        """Whether a contact point (3,) in the tool frame is on the striking face (within 4 mm of its
        plane, 2 mm of its sides)."""
        return bool(a_tool[2] > self.face[2] - 0.004 and np.all(np.abs(a_tool[:2] - self.face[:2]) <= self.face_half_m + 0.002))

    def on_target_top(self, b_target: np.ndarray) -> bool:
        """Whether a contact point (3,) in the target's own frame (the bell's, its axis z) is on the
        face the skill strikes: within 4 mm of the top's plane ``z = TARGET_H``. Judged in the target's
        frame, not the world's, so the rule holds for a target in any pose (the handover's upright
        xylophone lays it on its side)."""
        return bool(b_target[2] > TARGET_H - 0.004)

    def monitor(self, world: Any, log: dict[str, Any]) -> None:
        """Per physics step: the impulse of contacts on the striking face, other tool contacts, and
        strikes (see the module docstring)."""
        c = world.client
        st = log.setdefault("knock", {"vn_prev": 0.0, "in_contact": False, "strikes": [], "window": None})
        T_world_tool = world.pose("tool")
        pts = c.getContactPoints(world.body("tool"), world.body("bell"))
        face = other = 0.0
        if pts:
            T_tool_world = se3.inv(T_world_tool)
            T_target_world = se3.inv(world.pose("bell"))
            cos_min = np.cos(np.deg2rad(FACE_NORMAL_DEG))
            for pt in pts:
                a = (T_tool_world @ np.append(pt[5], 1.0))[:3]
                n_tool = T_tool_world[:3, :3] @ np.asarray(pt[7])  # on the bell, towards the hammer
                b = (T_target_world @ np.append(pt[6], 1.0))[:3]
                if self.on_face(a) and self.on_target_top(b) and -n_tool[2] >= cos_min:
                    face += pt[9]
                else:
                    other += pt[9]
        dt = world.time_step
        log["peak_impulse"] = max(log.get("peak_impulse", 0.0), face * dt)
        log["other_impulse"] = max(log.get("other_impulse", 0.0), other * dt)
        log["face_steps"] = log.get("face_steps", 0) + (face > 0)
        if face > 0 and not st["in_contact"]:  # a new face contact: how fast did the face run in?
            st["window"] = {"t0": log.get("t", 0.0), "speed": st["vn_prev"], "impulse": 0.0}
            st["strikes"].append(st["window"])
        st["in_contact"] = face > 0
        w = st["window"]
        if w is not None and log.get("t", 0.0) - w["t0"] < STRIKE_WINDOW_S - 1e-9:
            w["impulse"] += face * dt
        # the face's velocity along its outward normal (tool +z), for the next step
        v, om = c.getBaseVelocity(world.body("tool"))
        com = np.asarray(c.getBasePositionAndOrientation(world.body("tool"))[0])
        p_face = (T_world_tool @ np.append(self.face, 1.0))[:3]
        st["vn_prev"] = float((np.asarray(v) + np.cross(om, p_face - com)) @ T_world_tool[:3, 2])

    def evaluate(self, world: Any, config: TaskConfig, log: dict[str, Any]) -> TrialResult:
        """Peak face impulse (N s); success on a strike (see the module docstring)."""
        peak = float(log.get("peak_impulse", 0.0))
        landed = log.get("face_steps", 0) > 0
        strikes = log.get("knock", {}).get("strikes", [])
        j_min = (self.tool_model.mass if self.strike_mass_kg is None else self.strike_mass_kg) * STRIKE_SPEED_M_S
        good = [s for s in strikes if s["speed"] >= STRIKE_SPEED_M_S and s["impulse"] >= j_min]
        best = max(strikes, key=lambda s: (s["speed"], s["impulse"]), default={"speed": 0.0, "impulse": 0.0})
        return TrialResult(peak, bool(good), True,
                           {"landed": float(landed), "strikes": float(len(good)), "face_touches": float(len(strikes)),
                            "approach_speed_m_s": float(best["speed"]), "strike_impulse_Ns": float(best["impulse"]),
                            "other_impulse_Ns": float(log.get("other_impulse", 0.0)),
                            "face_contact_s": log.get("face_steps", 0) * world.time_step})


TASK = Knock()


@hookimpl
def tooluse_tasks() -> list[Any]:
    """The knock task."""
    return [TASK]

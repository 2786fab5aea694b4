"""scoop: a scoop lifts a small toy out of a tray of loose filler (pose-based, section 3.3.1).

Scene: a 20 x 14 cm tray (3.5 cm walls) on the table, its floor covered by one layer of 54 loose
spheres (1 cm radius, 2 g: the packing peanuts) and the toy (a 4 x 3 x 2.2 cm body with a head,
20 g) resting on top of them. The scoop is a 9 x 7 cm bowl (flat floor, 3 cm walls at the back
and sides, open front) with a 10.5 cm handle; its frame is on the handle's axis where it is held,
x towards the open front, z down (the floor's top is 3 cm below the handle's axis).

The teacher scoops along the world's +x (away from the robot): the scoop goes down into the
filler with its front edge 3.5 cm behind the toy's centre, tipped 20 degrees front-down, slides 8 cm forward
under it while levelling (the floor passing 8 mm under the toy's bottom, meant to let the filler ride
onto the floor; measured in the 2F-85's hold, the floor rides up over the spheres to the toy's bottom
and shoves the toy to the tray's front wall: benchmarks/bench_scoop_place.py),
lifts it 10-14 cm up and back towards the robot (63 degrees above the horizontal), and raises it a
little more. The toy lies at any yaw but always leaves along the same world direction, so its
effects have one axis in the world frame and many in its own frame: a pose-based task with
infinite effects whose possible affordances are finite in the world frame, as the dissertation's
Table 4.1 says of scooping.

Metric (rating): 1 if the toy rests in the scoop's bowl when the scoop is up, 0.5 if only filler
does, 0 if nothing. Success is a rating of 1.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import pybullet as p

from tooluse.core import se3
from tooluse.core.documents import Demonstrations, Pose, TaskConfig, TaskParams
from tooluse.core.hookspecs import hookimpl
from tooluse.core.interfaces import TrialResult

from ._common import Part, TaskBase, ToolModel, Rz, Tr, flange_box, grasp, noisy_demo, sample_xy

# ------------------------------------------------------------------ geometry (m, kg)
BOWL = (0.09, 0.07)  # floor length (x) and width (y)
BOWL_X_M = 0.10  # bowl floor centre along the tool x axis
FLOOR_Z_M = 0.03  # floor top below the handle axis (tool +z is down)
WALL_M, THICK_M = 0.03, 0.003
HANDLE = (BOWL_X_M - BOWL[0] / 2 + 0.05, 0.014, 0.012)  # length back from the bowl, width, height
TRAY_IN = (0.20, 0.14)
TRAY_WALL_M, TRAY_FLOOR_M = 0.035, 0.004
#: the toy lies this far (the tray's +x) ahead of the tray's centre in the demonstrations, so the
#: scoop enters inside the tray; trials put it anywhere in TOY_AHEAD_RANGE_M ahead and
#: TOY_SIDE_RANGE_M aside, in a tray turned TRAY_YAW_RANGE_DEG about the vertical
TOY_AHEAD_M = 0.045
TOY_AHEAD_RANGE_M = (0.035, 0.06)
TOY_SIDE_RANGE_M = (-0.025, 0.025)
TRAY_YAW_RANGE_DEG = (-45.0, 45.0)
FILLER_R_M, FILLER_MASS_KG = 0.01, 0.002
TOY_BODY = (0.04, 0.03, 0.022)
TOY_HEAD = (0.009, 0.016)  # radius, height
TOY_MASS_KG = 0.02
#: the scoop's floor passes this far under the toy's bottom at the start of the lift
UNDER_M = 0.008
#: the lift's world direction (towards the robot and up) and its length range
LIFT_DIR = np.array([-np.cos(np.deg2rad(63.0)), 0.0, np.sin(np.deg2rad(63.0))])
LIFT_M = (0.10, 0.14)
TIP_DEG, BEHIND_M = 20.0, 0.08

SCOOP = ToolModel("scoop", (
    Part("box", (BOWL[0], BOWL[1], THICK_M), Tr(BOWL_X_M, 0, FLOOR_Z_M + THICK_M / 2), (0.2, 0.5, 0.85, 1.0)),
    *(Part("box", (BOWL[0], THICK_M, WALL_M), Tr(BOWL_X_M, s * (BOWL[1] + THICK_M) / 2, FLOOR_Z_M - WALL_M / 2),
           (0.2, 0.5, 0.85, 1.0)) for s in (-1, 1)),
    Part("box", (THICK_M, BOWL[1] + 2 * THICK_M, WALL_M), Tr(BOWL_X_M - (BOWL[0] + THICK_M) / 2, 0, FLOOR_Z_M - WALL_M / 2),
         (0.2, 0.5, 0.85, 1.0)),
    Part("box", HANDLE, Tr(BOWL_X_M - BOWL[0] / 2 - HANDLE[0] / 2, 0, 0), (0.3, 0.3, 0.3, 1.0)),
), mass=0.12, friction=0.7)

TOY = ToolModel("toy", (
    Part("box", TOY_BODY, Tr(0, 0, 0), (1.0, 0.85, 0.1, 1.0)),
    Part("cylinder", TOY_HEAD, Tr(0.01, 0, TOY_BODY[2] / 2 + TOY_HEAD[1] / 2), (1.0, 0.85, 0.1, 1.0)),
), mass=TOY_MASS_KG, friction=0.8)


def tray_model(inner: tuple[float, float] = TRAY_IN) -> ToolModel:
    """The static tray with an ``inner`` (length x, width y, m) floor, its frame on the floor's centre
    under the filler, at the table's height."""
    L, W = inner
    return ToolModel("tray", (
        Part("box", (L + 0.01, W + 0.01, TRAY_FLOOR_M), Tr(0, 0, TRAY_FLOOR_M / 2), (0.55, 0.4, 0.3, 1.0)),
        *(Part("box", (0.005, W + 0.01, TRAY_WALL_M), Tr(s * (L + 0.005) / 2, 0, TRAY_WALL_M / 2),
               (0.55, 0.4, 0.3, 1.0)) for s in (-1, 1)),
        *(Part("box", (L + 0.01, 0.005, TRAY_WALL_M), Tr(0, s * (W + 0.005) / 2, TRAY_WALL_M / 2),
               (0.55, 0.4, 0.3, 1.0)) for s in (-1, 1)),
    ), mass=0.0, friction=0.6)


TRAY = tray_model()

#: the toy's centre height when it rests on the filler
TOY_Z_M = TRAY_FLOOR_M + 2 * FILLER_R_M + TOY_BODY[2] / 2


def Ry(a: float) -> np.ndarray:
    """Rotation about +y by ``a`` radians, as a 4x4 transform."""
    return se3.transform_from(se3.so3_exp([0.0, a, 0.0]))


#: the scoop in the world at the start of the lift, relative to the toy's position (world-aligned
#: frame): handle along world x, tool z down, floor top UNDER_M below the toy's bottom
T_POS_TOOL = Tr(-BOWL_X_M, 0.0, -TOY_BODY[2] / 2 - UNDER_M + FLOOR_Z_M) @ se3.transform_from(np.diag([1.0, -1.0, -1.0]))


def toy_pose(xy: np.ndarray, yaw: float) -> np.ndarray:
    """``T_world_toy`` resting on the filler at ``xy``, turned ``yaw``."""
    return Tr(xy[0], xy[1], TOY_Z_M) @ Rz(yaw)


def tray_pose(config: TaskConfig) -> np.ndarray:
    """``T_world_tray`` (its floor's centre on the table): turned ``params.tray_yaw_deg`` about the
    vertical with the toy ``params.toy_in_tray_m`` (x ahead, y aside, tray frame) from its centre;
    the demonstrations' tray (no such params) is not turned and has the toy TOY_AHEAD_M ahead."""
    extra = config.params.model_extra or {}
    yaw = np.deg2rad(float(extra.get("tray_yaw_deg", 0.0)))
    off = np.asarray(extra.get("toy_in_tray_m", (TOY_AHEAD_M, 0.0)), dtype=float)
    p_toy = np.asarray(config.manipulandum_start.position, dtype=float)
    c = p_toy[:2] - Rz(yaw)[:2, :2] @ off
    return Tr(c[0], c[1], 0.0) @ Rz(yaw)


def lift_start(T_world_toy: np.ndarray, yaw: float = 0.0) -> np.ndarray:
    """``T_world_tool`` when the lift starts: the bowl under the toy, level, facing the world's +x
    turned ``yaw`` (rad) about the vertical (the tray's +x)."""
    return Tr(*T_world_toy[:3, 3]) @ Rz(yaw) @ T_POS_TOOL


def bowl_contents(T_world_tool: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Which world points (K, 3) lie in the scoop's bowl (above its floor, below its walls' tops)."""
    q = (se3.inv(T_world_tool) @ np.c_[points, np.ones(len(points))].T).T[:, :3]
    return ((np.abs(q[:, 0] - BOWL_X_M) <= BOWL[0] / 2) & (np.abs(q[:, 1]) <= BOWL[1] / 2)
            & (q[:, 2] <= FLOOR_Z_M + 0.002) & (q[:, 2] >= FLOOR_Z_M - WALL_M - 0.02))


class Scoop(TaskBase):
    """The scooping task plugin (see the module docstring)."""

    name = "scoop"
    metric = "scoop rating"
    unit = "rating"
    higher_is_better = True
    success_label = "toy scooped"
    tool_model = SCOOP
    manipulandum_name = "toy"
    _grasps = (grasp(0.0, 0.0), grasp(0.015, 90.0), grasp(0.0, 0.0, -0.03), grasp(0.01, -90.0, 0.02))
    #: the rating is read after the scoop is held still at the end of the lift for 1 s
    sim_params = {"dt": 0.05, "solver_iterations": 50, "settle_s": 1.0}

    # ------------------------------------------------------------------ configurations
    def _place(self, rng: np.random.Generator, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """A toy whose scoop handle (the flange) is in the x-y box at the start of the lift."""
        lo = lower + [BOWL_X_M, 0.0]
        hi = upper + [BOWL_X_M, 0.0]
        return toy_pose(sample_xy(rng, lo, hi, 0.01), rng.uniform(-np.pi, np.pi))

    def _lift(self, rng: np.random.Generator, T_toy: np.ndarray, z_max: float | None, yaw: float = 0.0) -> np.ndarray:
        L = rng.uniform(*LIFT_M)
        d = Rz(yaw)[:3, :3] @ LIFT_DIR  # the lift turns with the tray (towards its back, and up)
        if z_max is not None:  # keep the flange below the workspace's top
            room = (z_max - lift_start(T_toy)[2, 3]) / d[2]
            L = float(np.clip(min(L, room), 0.06, LIFT_M[1]))
        return Tr(*(L * d)) @ T_toy

    def sample_config(self, rng: np.random.Generator, workspace: Any | None = None) -> TaskConfig:
        """A tray turned by a new yaw (``params.tray_yaw_deg``), the toy at a new place in it
        (``params.toy_in_tray_m``: ahead of and beside the tray's centre, tray frame) and at a new
        yaw, and a goal lifted 6-14 cm towards the tray's back (less where the workspace is low)."""
        lo, hi = flange_box(workspace, ((0.35, 0.50), (-0.12, 0.12)))
        T = self._place(rng, lo, hi)
        yaw = float(np.deg2rad(rng.uniform(*TRAY_YAW_RANGE_DEG)))
        off = [float(rng.uniform(*TOY_AHEAD_RANGE_M)), float(rng.uniform(*TOY_SIDE_RANGE_M))]
        goal = self._lift(rng, T, workspace.upper[2] if workspace is not None else None, yaw)
        return TaskConfig(manipulandum_start=Pose.from_matrix(T), manipulandum_goal=Pose.from_matrix(goal),
                          params=TaskParams(tray_yaw_deg=float(np.rad2deg(yaw)), toy_in_tray_m=off))

    # ------------------------------------------------------------------ demonstrations
    def keyframes(self, T_toy: np.ndarray, T_goal: np.ndarray, yaw: float = 0.0) -> list[np.ndarray]:
        """Taught keyframes: 8 cm above the entry point, tipped; in the filler 8 cm behind;
        under the toy, level; two keyframes of the lift; 4 cm higher (the scoop along the tray's
        +x, turned ``yaw`` about the vertical; the demonstrations' tray is not turned)."""
        fs = lift_start(T_toy, yaw)
        edge = Tr(BOWL_X_M + BOWL[0] / 2, 0.0, FLOOR_Z_M)  # the front edge, tool frame
        prep_end = Tr(-BEHIND_M, 0.0, 0.0) @ fs @ edge @ Ry(-np.deg2rad(TIP_DEG)) @ se3.inv(edge)
        fe = T_goal @ se3.inv(T_toy) @ fs
        mid = se3.transform_from(fs[:3, :3], (fs[:3, 3] + fe[:3, 3]) / 2)
        return [Tr(0, 0, 0.08) @ prep_end, prep_end, fs, mid, fe, Tr(0, 0, 0.04) @ fe]

    def demonstrate(self, n: int = 20, seed: int = 0) -> Demonstrations:
        """``n`` scoops of the toy at varied places and yaws, lifted 10-14 cm."""
        rng = np.random.default_rng(seed)
        demos = []
        for _ in range(n):
            T = self._place(rng, np.array([0.35, -0.12]), np.array([0.50, 0.12]))
            goal = self._lift(rng, T, None)
            demos.append(noisy_demo(rng, T, goal, self.keyframes(T, goal)))
        return self._document(demos)

    # ------------------------------------------------------------------ simulation
    def build_scene(self, world: Any, config: TaskConfig) -> dict[str, Any]:
        """The table, the tray around the toy's start, the filler and the toy on it, settled."""
        world.add_table()
        T = config.manipulandum_start.matrix()
        T_tray = tray_pose(config)
        # params.tray_in_m: another tray size, for diagnosis only (benchmarks/bench_scoop_place.py's
        # counterfactual: the front wall nearer or farther); trials and demonstrations never set it
        inner = tuple(float(v) for v in (config.params.model_extra or {}).get("tray_in_m", TRAY_IN))
        (TRAY if inner == TRAY_IN else tray_model(inner)).add_to(world, T_tray, "tray")
        c = world.client
        col = c.createCollisionShape(p.GEOM_SPHERE, radius=FILLER_R_M)
        vis = c.createVisualShape(p.GEOM_SPHERE, radius=FILLER_R_M, rgbaColor=[0.95, 0.95, 0.9, 1.0])
        nx, ny = int(inner[0] // (2 * FILLER_R_M + 0.001)), int(inner[1] // (2 * FILLER_R_M + 0.001))
        gx = (np.arange(nx) - (nx - 1) / 2) * inner[0] / nx
        gy = (np.arange(ny) - (ny - 1) / 2) * inner[1] / ny
        names = []
        for i, x in enumerate(gx):
            for j, y in enumerate(gy):
                q = (T_tray @ np.array([x, y, TRAY_FLOOR_M + FILLER_R_M, 1.0]))[:3]
                b = c.createMultiBody(FILLER_MASS_KG, col, vis, q.tolist())
                c.changeDynamics(b, -1, lateralFriction=0.5, rollingFriction=0.002, spinningFriction=0.002)
                name = f"filler_{i}_{j}"
                world.bodies[name] = b
                names.append(name)
        TOY.add_to(world, T, "toy")
        for _ in range(60):  # let the filler and the toy settle before the robot moves
            world.step()
        return {"toy": "toy", "filler": names, "T_toy_start": T}

    def evaluate(self, world: Any, config: TaskConfig, log: dict[str, Any]) -> TrialResult:
        """1 if the toy rests in the lifted bowl, 0.5 if only filler does, 0 otherwise."""
        T_tool = world.pose("tool")
        start_z = float(config.manipulandum_start.position[2])
        toy = world.pose("toy")[:3, 3]
        filler = [world.pose(n)[:3, 3] for n in log.get("scene", {}).get("filler", [])]
        lifted = T_tool[2, 3] - lift_start(config.manipulandum_start.matrix())[2, 3] > 0.03
        toy_in = bool(lifted and bowl_contents(T_tool, toy[None])[0] and toy[2] > start_z + 0.03)
        F = np.array(filler).reshape(-1, 3)
        n_fill = int(np.sum(bowl_contents(T_tool, F) & (F[:, 2] > TRAY_WALL_M + 0.005))) if lifted and len(F) else 0
        rating = 1.0 if toy_in else (0.5 if n_fill > 0 else 0.0)
        return TrialResult(rating, rating == 1.0, True, {
            "toy_lift_cm": float(toy[2] - start_z) * 100.0, "filler_in_scoop": float(n_fill),
            "scoop_lift_cm": float(T_tool[2, 3] - lift_start(config.manipulandum_start.matrix())[2, 3]) * 100.0})


TASK = Scoop()


@hookimpl
def tooluse_tasks() -> list[Any]:
    """The scoop task."""
    return [TASK]

"""cut: a knife cuts a block of putty in half (non-pose-based, section 3.3.1).

Scene: an 8 x 4 x 3 cm block of putty (0.15 kg) on the table; the intended cut runs across its
middle, along the block's y axis (the line x = 0 on the top face, 4 cm long). The knife is a
10 cm handle and a 12 cm blade, 3.5 cm tall and 1.5 mm thick; its frame is at the middle of the
handle's top, x along the blade (towards the tip), z down (towards the edge), so the edge is the
segment x in [0.05, 0.17] m at z = 0.035 m. The blade may cut from either side of the block (its
tip along +y or -y of the block): two contact poses 180 degrees apart about the vertical.

The putty is a material the knife collides with (:mod:`._putty`): 5 mm cells across the
block's middle that separate only where the blade's *edge* presses on them with at least the
material's cutting resistance for the edge's motion (lower the more it slices); the knife then moves
into the kerf, and the arm feels the resistance, along the edge as well. A
blade presented flat, spine first or too high does not cut. :meth:`Cut.monitor` runs the
material every physics step and records which points of the intended line (1 mm apart) the
edge reached at least 1 mm below the top face, within 1.5 mm of the line, inside a separated cell.

Metric: the share of the intended cut line cut at least 1 mm deep (%). Success: the putty in two
pieces (no chain of unseparated cells joins its ends) and left in place (moved < 5 mm). Details:
the separated share of the cross-section under the line (%), the pieces, the edge force and the
along-edge force (N), the slice/push ratio at the cuts.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tooluse.core import se3
from tooluse.core.documents import Demonstrations, Pose, TaskConfig
from tooluse.core.hookspecs import hookimpl
from tooluse.core.interfaces import TrialResult

from . import _putty
from ._common import Part, TaskBase, ToolModel, Rz, Tr, flange_box, grasp, noisy_demo, sample_xy

PUTTY = (0.08, 0.04, 0.03)
PUTTY_MASS_KG = 0.15
#: putty is tacky: it grips the table (and the blade slides in its kerf: the knife's friction is 0.2)
PUTTY_FRICTION = 1.2
HANDLE = (0.10, 0.016, 0.02)
BLADE = (0.12, 0.0015, 0.035)
#: the edge's ends in the tool frame
EDGE = (np.array([HANDLE[0] / 2, 0.0, BLADE[2]]), np.array([HANDLE[0] / 2 + BLADE[0], 0.0, BLADE[2]]))
#: where along the edge (tool x) the middle of the cut line is when the cut starts
LINE_AT_X_M = 0.09
#: the old straight slice (stop 23, kept as the control): the tool draws back along the blade while going
#: down, ending this far above the table
DRAW_M = 0.04
CLEARANCE_M = 0.001
#: how deep the edge goes under the top face: to 1 mm above the table, where a cut through ends
DOWN_M = PUTTY[2] - CLEARANCE_M
#: A taught cut as edge keys, each (the edge's depth under the top face at the line's heel end, at its
#: tip end, how far the blade has been pushed towards its tip; negative: drawn back), m; the heel end is
#: the end of the line nearer the handle. ROCK (the taught cut since stop 24, a rocking draw): the edge
#: goes in heel down, tilted ROCK_TILT_DEG about the blade's normal, to 35 % and 70 % of the way down while
#: drawn back 3 and 6 mm, then is rocked level 1 mm above the table at a 1 cm draw: a few cells under
#: the edge at a time, a small slice/push ratio (about 0.5) so the block is not dragged. SLICE: the stop-23
#: straight slice (level, drawn 4 cm back), a control.
ROCK_TILT_DEG = 10.0
_ROCK_TAN = float(np.tan(np.deg2rad(ROCK_TILT_DEG)))
_ROCK_HALF_M = PUTTY[1] / 2 * _ROCK_TAN  # heel below, tip above the line's middle
# each tilted key: its middle's depth under the top face (the draw lifts the edge over the line's middle
# by the draw times the tilt) and the draw
ROCK = ((0.0, 0.0, 0.0),) + tuple((m + _ROCK_HALF_M, m - _ROCK_HALF_M, -draw) for m, draw in (
    (0.35 * DOWN_M - 0.003 * _ROCK_TAN, 0.003), (0.70 * DOWN_M - 0.006 * _ROCK_TAN, 0.006))) + ((DOWN_M, DOWN_M, -0.010),)
SLICE = ((0.0, 0.0, 0.0), (DOWN_M / 2, DOWN_M / 2, -DRAW_M / 2), (DOWN_M, DOWN_M, -DRAW_M))
#: how deep counts as cut, how far off the line still counts, and the line's sampling step
DEPTH_MIN_M = 0.001
LINE_TOL_M = 0.0015
LINE_STEP_M = 0.001
#: success also needs this much of the line cut (the two pieces parted along the intended line)
SUCCESS_PCT = 95.0

KNIFE = ToolModel("knife", (
    Part("box", HANDLE, Tr(0, 0, HANDLE[2] / 2), (0.25, 0.15, 0.1, 1.0)),
    Part("box", BLADE, Tr(HANDLE[0] / 2 + BLADE[0] / 2, 0, BLADE[2] / 2), (0.8, 0.8, 0.85, 1.0)),
), mass=0.12, friction=0.2)


def contact_pose(side: int) -> np.ndarray:
    """``T_tool_man`` at the start of the cut: the edge on the top face across the block's middle,
    the blade's tip along the block's +y (``side`` 1) or -y (``side`` -1)."""
    s = float(side)
    R = np.array([[0.0, s, 0.0], [s, 0.0, 0.0], [0.0, 0.0, -1.0]])  # columns: tool x, y, z in the block
    edge_pt = np.array([LINE_AT_X_M, 0.0, BLADE[2]])
    p = np.array([0.0, 0.0, PUTTY[2] / 2]) - R @ edge_pt
    return se3.inv(se3.transform_from(R, p))


def edge_key_pose(T_world_start: np.ndarray, d_heel: float, d_tip: float, push: float) -> np.ndarray:
    """``T_world_tool`` of an edge key (see :data:`ROCK`): from the contact pose ``T_world_start`` (the
    edge level on the top face across the line), the blade pushed ``push`` along itself towards its tip
    and turned about its normal (tool y) so that the edge is ``d_heel`` under the top face at the line's
    heel end and ``d_tip`` at its tip end (m; the line is the block's width, 4 cm)."""
    tilt = np.arctan2(d_heel - d_tip, PUTTY[1])  # > 0: heel down
    c, s = np.cos(tilt), np.sin(tilt)
    R = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    x = LINE_AT_X_M - push  # the blade's point now over the line's middle
    about = Tr(x, 0, BLADE[2]) @ se3.transform_from(R, np.zeros(3)) @ Tr(-x, 0, -BLADE[2])
    return T_world_start @ Tr(push, 0.0, (d_heel + d_tip) / 2) @ about


def putty_pose(xy: np.ndarray, yaw: float) -> np.ndarray:
    """``T_world_putty``: the block's centre, on the table, turned ``yaw`` about +z."""
    return Tr(xy[0], xy[1], PUTTY[2] / 2) @ Rz(yaw)


def natural_side(T_world_putty: np.ndarray) -> int:
    """The side a person facing the robot's table would cut from: the handle towards the robot."""
    return 1 if float(T_world_putty[:2, 1] @ T_world_putty[:2, 3]) > 0 else -1


def line_points() -> np.ndarray:
    """The intended cut line's sample points' y coordinates in the block frame, (K,)."""
    k = int(round(PUTTY[1] / LINE_STEP_M))
    return -PUTTY[1] / 2 + (np.arange(k) + 0.5) * LINE_STEP_M


def cut_mask(T_putty_tools: np.ndarray, ys: np.ndarray, edge: tuple = EDGE) -> tuple[np.ndarray, float]:
    """Which line points (``ys``, block frame) the edge (its two ends in the tool frame; default the
    knife's) reached at least 1 mm deep within 1.5 mm of the line, over tool poses ``T_putty_tools``
    (N, 4, 4) in the block frame; and the deepest depth (m below the top face) reached near the line."""
    a, b = np.asarray(edge[0], dtype=float), np.asarray(edge[1], dtype=float)
    u = np.linspace(0.0, 1.0, int(np.linalg.norm(b - a) / 0.0005) + 1)
    pts_tool = a[None] + u[:, None] * (b - a)[None]  # (M, 3)
    P = np.einsum("nij,mj->nmi", T_putty_tools[:, :3, :3], pts_tool) + T_putty_tools[:, None, :3, 3]
    P = P.reshape(-1, 3)
    near = np.abs(P[:, 0]) <= LINE_TOL_M
    depth = PUTTY[2] / 2 - P[near, 2]
    deep = P[near][depth >= DEPTH_MIN_M]
    done = np.zeros(len(ys), bool)
    if len(deep):
        d = np.abs(ys[:, None] - deep[None, :, 1])
        done = d.min(axis=1) <= LINE_STEP_M / 2 + 1e-9
    return done, float(depth.max()) if depth.size else 0.0


class Cut(TaskBase):
    """The cutting task plugin (see the module docstring)."""

    name = "cut"
    metric = "share of the cut line cut 1 mm deep"
    unit = "%"
    higher_is_better = True
    success_label = "cut through"
    tool_model = KNIFE
    manipulandum_name = "putty"
    #: the edge's ends and the way it faces (tool frame), for the material and the line mask
    edge = EDGE
    edge_outward = np.array([0.0, 0.0, 1.0])
    #: the blade's thickness at the edge (m): the material counts a contact as the edge's within it
    edge_thickness_m = BLADE[1]
    _grasps = (grasp(0.0, 0.0), grasp(0.01, 180.0, 0.02), grasp(0.02, 90.0, -0.015))
    #: a steady slice, about 10 cm/s (0.4 mm a physics step, under half the blade's 1.5 mm: faster,
    #: the blade sinks so far into a cell in one step that the contact turns sideways)
    sim_params = {"dt": 0.1}

    # ------------------------------------------------------------------ configurations
    def _place(self, rng: np.random.Generator, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        """A block whose natural-side knife handle (the flange) lies in the x-y box."""
        for margin in (0.0, 0.03, 0.06):
            for _ in range(300):
                T = putty_pose(sample_xy(rng, lower - margin, upper + margin, 0.0), rng.uniform(-np.pi, np.pi))
                handle = (T @ se3.inv(contact_pose(natural_side(T))))[:2, 3]
                if np.all(handle >= lower) and np.all(handle <= upper):
                    return T
        return putty_pose((lower + upper) / 2 + [0.08, 0.0], 0.0)

    def sample_config(self, rng: np.random.Generator, workspace: Any | None = None) -> TaskConfig:
        """A block at a new place and yaw; the knife's handle in the workspace when cutting."""
        lo, hi = flange_box(workspace, ((0.35, 0.55), (-0.15, 0.15)))
        T = self._place(rng, lo, hi)
        return TaskConfig(manipulandum_start=Pose.from_matrix(T), manipulandum_goal=Pose.from_matrix(T))

    # ------------------------------------------------------------------ demonstrations
    def keyframes(self, T_putty: np.ndarray, side: int, keys: tuple = ROCK) -> list[np.ndarray]:
        """Taught keyframes: 6 cm above the line, the edge on the top face (the contact pose), the cut's
        edge keys (default :data:`ROCK`; :data:`SLICE` the stop-23 slice), lifted 10 cm."""
        fs = T_putty @ se3.inv(contact_pose(side))
        cut = [edge_key_pose(fs, *k) for k in keys]
        return [Tr(0, 0, 0.06) @ fs] + cut + [Tr(0, 0, 0.10) @ cut[-1]]

    def demonstrate(self, n: int = 20, seed: int = 0) -> Demonstrations:
        """``n`` cuts of blocks at varied places and yaws, from the side a person would cut from."""
        rng = np.random.default_rng(seed)
        demos = []
        for _ in range(n):
            T = self._place(rng, np.array([0.35, -0.15]), np.array([0.55, 0.15]))
            demos.append(noisy_demo(rng, T, T, self.keyframes(T, natural_side(T))))
        return self._document(demos)

    # ------------------------------------------------------------------ simulation
    def build_scene(self, world: Any, config: TaskConfig) -> dict[str, Any]:
        """The table and the putty at its start pose."""
        world.add_table()
        T = config.manipulandum_start.matrix()
        lay = _putty.build_putty(world, "putty", PUTTY, T, PUTTY_MASS_KG, friction=PUTTY_FRICTION)
        return {"putty": "putty", "T_putty_start": T, "putty_layout": lay}

    def manipulandum_body(self, scene: dict[str, Any]) -> tuple[str, Any]:
        """The putty's body and its model (the 8 x 4 x 3 cm box centred on its frame), for perception."""
        import trimesh

        return "putty", trimesh.creation.box(PUTTY)

    def add_tool(self, world: Any, T_world_tool: np.ndarray, name: str = "tool") -> None:
        """The knife at ``T_world_tool`` (it collides with the putty; the material decides where it cuts)."""
        self.tool_model.add_to(world, T_world_tool, name)

    def monitor(self, world: Any, log: dict[str, Any]) -> None:
        """One step of the material (the edge separates cells), then mark the line points the edge
        has cut so far (block frame of the putty's pose now)."""
        lay = log["scene"]["putty_layout"]
        st = log.get("cut_state")
        if st is None:
            st = log["cut_state"] = {"ys": line_points(), "deep": np.zeros(len(line_points()), bool), "depth": 0.0,
                                     "material": _putty.CutState(np.zeros(len(lay.centres), bool))}
        _putty.cut_step(world, "putty", "tool", lay, st["material"], self.edge, self.edge_thickness_m, self.edge_outward)
        T = se3.inv(world.pose("putty")) @ world.pose("tool")
        done, depth = cut_mask(T[None], st["ys"], self.edge)
        st["deep"] |= done
        st["depth"] = max(st["depth"], depth)

    def evaluate(self, world: Any, config: TaskConfig, log: dict[str, Any]) -> TrialResult:
        """The share of the line cut (%) and whether the putty is in two pieces (see the module docstring)."""
        lay = log["scene"]["putty_layout"]
        st = log.get("cut_state") or {"ys": line_points(), "deep": np.zeros(len(line_points()), bool), "depth": 0.0,
                                      "material": _putty.CutState(np.zeros(len(lay.centres), bool))}
        top = PUTTY[2] / 2 - DEPTH_MIN_M
        pts = np.c_[np.full(len(st["ys"]), 1e-4), st["ys"], np.full(len(st["ys"]), top)]
        cut = st["deep"] & _putty.parted_under(lay, st["material"].separated, pts)
        pct = 100.0 * float(np.mean(cut))
        two, details = _putty.material_details(lay, st["material"])
        moved = float(np.linalg.norm(world.pose("putty")[:3, 3] - config.manipulandum_start.position)) * 1000.0
        return TrialResult(pct, bool(two and pct >= SUCCESS_PCT and moved < 5.0), True,
                           {**details, "max_depth_mm": st["depth"] * 1000.0, "putty_moved_mm": moved})

    # ------------------------------------------------------------------ pictures
    def goal_geometry(self, config: TaskConfig) -> list[Any]:
        """The intended cut line: across the top face through the block's middle (world points)."""
        from tooluse.core.interfaces import GoalShape

        T = config.manipulandum_start.matrix()
        ys = np.array([-PUTTY[1] / 2, PUTTY[1] / 2])
        local = np.c_[np.zeros(2), ys, np.full(2, PUTTY[2] / 2 + 0.0005), np.ones(2)]
        return [GoalShape("line", "cut line", points=(T @ local.T).T[:, :3])]


TASK = Cut()


@hookimpl
def tooluse_tasks() -> list[Any]:
    """The cut task."""
    return [TASK]

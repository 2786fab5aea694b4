"""The task plugin kit (public API): what a task plugin needs beyond the :class:`~tooluse.core.interfaces.Task`
protocol -- a base class with the defaults (:class:`TaskBase`), tool bodies from primitive parts
(:class:`Part`, :class:`ToolModel`), the grasp convention (:func:`grasp`), the noisy demonstrator
(:func:`noisy_demo`), workspace sampling (:func:`flange_box`, :func:`sample_xy`) and the pose helpers
``Rx``, ``Rz``, ``Tr``. The built-in task plugins use exactly this; see docs/plugins.md.

Tool frame convention (the built-in tasks follow it, and :func:`grasp` builds it): the tool's z axis runs from the handle towards the working
end and points straight down while the tool is used, so every grasp ``T_flange_tool`` below keeps
the flange's z axis (pointing down) parallel to the tool's; grasps differ by where the handle is
held and by a turn about that axis. Top-down flange poses suit all three robots (the 5-DoF youBot
can reach them at any yaw).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from . import se3
from .documents import Demonstration, Demonstrations, ObjectRef, Pose
from .synthetic import Rx, Rz, Tr, add_noise

if TYPE_CHECKING:  # trimesh and pybullet are imported where they are used (both are slow to import)
    import trimesh

__all__ = ["NOISE_DEG", "NOISE_M", "TABLE_XY", "on_table", "Part", "ToolModel", "TaskBase", "Rx", "Rz", "Tr", "add_noise", "grasp",
           "noisy_demo", "sample_xy", "contact_points", "flange_box", "shape_arrays", "goal_square",
           "default_goal_geometry"]

#: noise of kinesthetic teaching on every keyframe (RMS position offset, RMS rotation)
NOISE_M = 0.001
NOISE_DEG = 0.5


@dataclass(frozen=True)
class Part:
    """A primitive of a tool or object: ``box`` (size = full extents x, y, z) or ``cylinder``
    (size = (radius, length), axis along the part's z), placed at ``T_body_part``."""

    shape: str
    size: tuple[float, ...]
    T_body_part: np.ndarray = field(default_factory=lambda: np.eye(4))
    rgba: tuple[float, float, float, float] = (0.8, 0.5, 0.2, 1.0)

    def mesh(self) -> trimesh.Trimesh:
        """The part as a trimesh in the body frame."""
        import trimesh

        if self.shape == "box":
            m = trimesh.creation.box(self.size)
        else:
            m = trimesh.creation.cylinder(radius=self.size[0], height=self.size[1], sections=24)
        m.apply_transform(self.T_body_part)
        return m


@dataclass(frozen=True)
class ToolModel:
    """A rigid body made of parts, with its mass (kg) and friction."""

    name: str
    parts: tuple[Part, ...]
    mass: float = 0.2
    friction: float = 0.5

    def mesh(self) -> trimesh.Trimesh:
        """All parts as one trimesh (body frame), e.g. for reports or export."""
        import trimesh

        return trimesh.util.concatenate([pt.mesh() for pt in self.parts])

    def add_to(self, world: Any, T_world_body: np.ndarray, name: str, mass: float | None = None) -> int:
        """Add the body to a ``tooluse.core.sim.World`` at ``T_world_body``; its frame is the body frame
        (the inertial frame is put at the body frame, so ``world.pose(name)`` is ``T_world_body``)."""
        c = world.client
        col, vis = shape_arrays(c, self.parts)
        pos, quat = se3.pq_from_transform(se3.check_transform(T_world_body))
        m = self.mass if mass is None else mass
        body = c.createMultiBody(m, col, vis, pos.tolist(), quat.tolist(), baseInertialFramePosition=[0, 0, 0])
        c.changeDynamics(body, -1, lateralFriction=self.friction)
        if name in world.bodies:
            raise ValueError(f"a body named {name!r} already exists")
        world.bodies[name] = body
        return body


def shape_arrays(client: Any, parts: list[Part]) -> tuple[int, int]:
    """pybullet collision and visual shape arrays (their ids in ``client``) of ``parts``, each placed at
    its ``T_body_part`` and coloured by its ``rgba``: the shapes of one body or link."""
    import pybullet as p

    kw_c: dict[str, list] = {"shapeTypes": [], "halfExtents": [], "radii": [], "lengths": [],
                             "collisionFramePositions": [], "collisionFrameOrientations": []}
    kw_v: dict[str, list] = {"shapeTypes": [], "halfExtents": [], "radii": [], "lengths": [], "rgbaColors": [],
                             "visualFramePositions": [], "visualFrameOrientations": []}
    for pt in parts:
        pos, quat = se3.pq_from_transform(pt.T_body_part)
        if pt.shape == "box":
            st, he, r, ln = p.GEOM_BOX, [s / 2 for s in pt.size], 0.0, 0.0
        else:
            st, he, r, ln = p.GEOM_CYLINDER, [0.0, 0.0, 0.0], pt.size[0], pt.size[1]
        for kw in (kw_c, kw_v):
            kw["shapeTypes"].append(st)
            kw["halfExtents"].append(he)
            kw["radii"].append(r)
            kw["lengths"].append(ln)
        kw_c["collisionFramePositions"].append(pos.tolist())
        kw_c["collisionFrameOrientations"].append(quat.tolist())
        kw_v["visualFramePositions"].append(pos.tolist())
        kw_v["visualFrameOrientations"].append(quat.tolist())
        kw_v["rgbaColors"].append(list(pt.rgba))
    return client.createCollisionShapeArray(**kw_c), client.createVisualShapeArray(**kw_v)


def grasp(along_m: float, yaw_deg: float, side_m: float = 0.0, T_tool_ref: np.ndarray | None = None) -> np.ndarray:
    """``T_flange_tool`` (4x4): the flange's z axis (down) along the tool's, the tool origin
    ``along_m`` below the flange, turned ``yaw_deg`` about the axis and shifted ``side_m`` along the
    flange x axis; ``T_tool_ref`` moves the held point along the tool (e.g. along a handle)."""
    G = Tr(side_m, 0.0, along_m) @ Rz(np.deg2rad(yaw_deg))
    return G if T_tool_ref is None else G @ se3.inv(T_tool_ref)


def noisy_demo(rng: np.random.Generator, start: np.ndarray, goal: np.ndarray, keys: list[np.ndarray],
               noise_m: float = NOISE_M, noise_deg: float = NOISE_DEG) -> Demonstration:
    """One demonstration with teaching noise on every pose (manipulandum poses too, as perceived)."""
    def noisy(T: np.ndarray) -> Pose:
        return Pose.from_matrix(add_noise(T, rng, noise_m, noise_deg))

    return Demonstration(manipulandum_start=noisy(start), manipulandum_goal=noisy(goal),
                         tool_keyframes=[noisy(K) for K in keys])


def flange_box(workspace: Any | None, default: tuple[tuple[float, float], tuple[float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) x-y corners of the workspace box, or ``default`` ((x0, x1), (y0, y1))."""
    if workspace is None:
        return np.array([default[0][0], default[1][0]]), np.array([default[0][1], default[1][1]])
    return np.array(workspace.lower[:2], dtype=float), np.array(workspace.upper[:2], dtype=float)


#: the top of ``World.add_table()``'s default table: (x, y) of its lower and upper corners (m)
TABLE_XY = ((0.25, -0.6), (0.95, 0.6))


def on_table(points_xy: np.ndarray, table_xy: tuple = TABLE_XY) -> bool:
    """Whether every x-y point (N, 2) lies on the table's top (an object whose footprint has a
    point off it overhangs the edge, and one whose centre does falls off)."""
    P = np.asarray(points_xy, dtype=float).reshape(-1, 2)
    lo, hi = np.asarray(table_xy[0]), np.asarray(table_xy[1])
    return bool(np.all(P >= lo) and np.all(P <= hi))


def sample_xy(rng: np.random.Generator, lower: np.ndarray, upper: np.ndarray, margin: float) -> np.ndarray:
    """A uniform point of the box shrunk by ``margin`` (m) on every side (its centre when too small)."""
    lo, hi = lower + margin, upper - margin
    mid = (lower + upper) / 2
    lo, hi = np.where(lo < hi, lo, mid), np.where(lo < hi, hi, mid)
    return rng.uniform(lo, hi)


def contact_points(world: Any, a: str, b: str) -> list[tuple]:
    """pybullet contact points between bodies ``a`` and ``b`` (after the last step)."""
    return world.client.getContactPoints(world.body(a), world.body(b))


def goal_square(T_world_goal: np.ndarray, size_m: float = 0.03) -> np.ndarray:
    """The closed square outline (5, 3), half-size ``size_m``, of a goal frame in its x-y plane (world points)."""
    s = size_m
    sq = np.array([[s, s, 0], [-s, s, 0], [-s, -s, 0], [s, -s, 0], [s, s, 0]])
    return (T_world_goal[:3, :3] @ sq.T).T + T_world_goal[:3, 3]


def default_goal_geometry(config: Any) -> list[Any]:
    """The goal of a task configuration that moves its manipulandum: the goal pose (axes) with its
    square outline (:func:`goal_square`); ``[]`` when goal equals start (or there is none)."""
    from .interfaces import GoalShape

    g, s = config.manipulandum_goal, config.manipulandum_start
    if g is None or np.allclose(g.matrix(), s.matrix(), atol=1e-6):
        return []
    return [GoalShape("pose", "target", pose=g.matrix(), points=goal_square(g.matrix()), size_m=0.06)]


class TaskBase:
    """Defaults shared by the built-in tasks: object references, grasps, the tool body."""

    name = ""
    metric = ""
    unit = ""
    higher_is_better = False
    tool_model: ToolModel
    manipulandum_name = ""
    #: grasps (T_flange_tool); the first is the training grasp
    _grasps: tuple[np.ndarray, ...] = ()

    @property
    def tool(self) -> ObjectRef:
        """The tool's reference (name)."""
        return ObjectRef(name=self.tool_model.name)

    @property
    def manipulandum(self) -> ObjectRef:
        """The manipulandum's reference (name)."""
        return ObjectRef(name=self.manipulandum_name)

    def training_grasp(self) -> np.ndarray:
        """The grasp the demonstrations were taught with (``T_flange_tool``)."""
        return self._grasps[0].copy()

    def grasps(self) -> list[np.ndarray]:
        """Three or more grasps; trial i uses ``grasps()[i % n]``."""
        return [g.copy() for g in self._grasps]

    def add_tool(self, world: Any, T_world_tool: np.ndarray, name: str = "tool") -> None:
        """Add the tool body at ``T_world_tool``."""
        self.tool_model.add_to(world, T_world_tool, name)

    def tool_mesh(self) -> trimesh.Trimesh:
        """The tool's model (tool frame) for perceiving the grasp (``Task.tool_mesh``)."""
        return self.tool_model.mesh()

    def goal_geometry(self, config: Any) -> list[Any]:
        """The goal in world coordinates (:class:`~tooluse.core.interfaces.GoalShape` list), for the
        trial's pictures and recordings. Default (:func:`default_goal_geometry`): the manipulandum's goal
        pose when it differs from its start, else nothing; tasks add their lines (a cut line, a letter)."""
        return default_goal_geometry(config)

    def _document(self, demos: list[Demonstration]) -> Demonstrations:
        return Demonstrations(task=self.name, tool=self.tool, manipulandum=self.manipulandum, demonstrations=demos)

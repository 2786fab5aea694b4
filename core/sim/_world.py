"""The world: a pybullet client in DIRECT mode with a table, objects and robots."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pybullet as p
from numpy.typing import ArrayLike
from pybullet_utils.bullet_client import BulletClient

from .. import se3
from ..errors import ToolUseError
from ..quiet import quiet_fd


class SimError(ToolUseError):
    """Bad input to the simulation (unknown body, joints outside limits, unreadable mesh)."""


def _pq(T: ArrayLike) -> tuple[list[float], list[float]]:
    pos, quat = se3.pq_from_transform(se3.check_transform(T))
    return pos.tolist(), quat.tolist()


#: the floor's height (m) under the table top at z = 0: a 0.75 m table, the common height of a
#: work or dining table (EN 1729/1730 size classes put adult tables at 0.71-0.76 m)
FLOOR_Z = -0.75


class World:
    """A pybullet world. ``kinematic=True`` disables physics: bodies stay where they are put and
    robots move by setting joints, which is fast and deterministic (for planning and checks).
    With physics, :meth:`step` advances ``time_step`` seconds under ``gravity`` (m/s^2, along z).
    """

    def __init__(self, kinematic: bool = False, time_step: float = 1.0 / 240.0, gravity: float = -9.81) -> None:
        with quiet_fd(1):  # pybullet prints "argv[0]=" from C on every connection
            self.client = BulletClient(connection_mode=p.DIRECT)
        self.kinematic = kinematic
        self.time_step = time_step
        self.client.setTimeStep(time_step)
        self.client.setGravity(0.0, 0.0, 0.0 if kinematic else gravity)
        self.bodies: dict[str, int] = {}
        self.robots: dict[str, Any] = {}
        self._T_com_frame: dict[int, np.ndarray] = {}
        #: body id -> (vertices (V, 3), faces (F, 3)) of bodies made from triangles (pybullet cannot
        #: give them back), for recordings (:mod:`tooluse.core.recording`)
        self.visual_meshes: dict[int, tuple[np.ndarray, np.ndarray]] = {}

    # ------------------------------------------------------------------ bodies
    def _register(self, name: str, body: int) -> int:
        if name in self.bodies:
            raise SimError(f"a body named {name!r} already exists")
        self.bodies[name] = body
        return body

    def body(self, name: str) -> int:
        """pybullet id of a body by name; :class:`SimError` listing the names otherwise."""
        if name not in self.bodies:
            raise SimError(f"no body named {name!r} (have: {', '.join(sorted(self.bodies)) or 'none'})")
        return self.bodies[name]

    def add_table(self, size: tuple[float, float, float] = (0.7, 1.2, 0.05), center_xy: tuple[float, float] = (0.6, 0.0),
                  top_z: float = 0.0, name: str = "table") -> int:
        """A static box table with its top face at ``top_z``; default spans x in [0.25, 0.95], y in [-0.6, 0.6]."""
        T = se3.transform_from(p=[center_xy[0], center_xy[1], top_z - size[2] / 2])
        return self.add_box(name, tuple(s / 2 for s in size), T, mass=0.0, rgba=(0.75, 0.6, 0.45, 1.0))

    def add_floor(self, z: float | None = None, name: str = "floor", half_side_m: float = 3.0) -> int:
        """A static floor: a 2 cm slab, ``2 * half_side_m`` square, its top at ``z`` (default
        :data:`FLOOR_Z`, a 0.75 m table's floor under ``add_table``'s top at 0). Things pushed or
        knocked off the table land on it instead of falling without end."""
        z = FLOOR_Z if z is None else float(z)
        T = se3.transform_from(p=[0.5, 0.0, z - 0.01])
        return self.add_box(name, (half_side_m, half_side_m, 0.01), T, mass=0.0, rgba=(0.55, 0.55, 0.58, 1.0))

    def add_box(self, name: str, half_extents: tuple[float, float, float], T_world_body: ArrayLike,
                mass: float = 0.1, rgba: tuple[float, ...] = (0.2, 0.4, 0.9, 1.0), friction: float = 0.6) -> int:
        """A box (half extents in m) centred on its frame; ``mass=0`` makes it static."""
        c = self.client
        col = c.createCollisionShape(p.GEOM_BOX, halfExtents=list(half_extents))
        vis = c.createVisualShape(p.GEOM_BOX, halfExtents=list(half_extents), rgbaColor=list(rgba))
        pos, quat = _pq(T_world_body)
        body = c.createMultiBody(mass, col, vis, pos, quat)
        c.changeDynamics(body, -1, lateralFriction=friction)
        return self._register(name, body)

    def add_mesh(self, name: str, mesh: Any, T_world_body: ArrayLike, mass: float = 0.1,
                 rgba: tuple[float, ...] = (0.9, 0.5, 0.2, 1.0), friction: float = 0.6) -> int:
        """A body from a ``trimesh.Trimesh`` (or a mesh file trimesh can load), in its own frame.

        Moving bodies collide as the mesh's convex hull (pybullet's rule); static ones
        (``mass=0``) use the triangles themselves.
        """
        import trimesh

        if isinstance(mesh, (str, Path)):
            try:
                mesh = trimesh.load(str(mesh), force="mesh")
            except Exception as exc:  # trimesh raises many types for bad files
                raise SimError(f"cannot load mesh: {exc}", file=str(mesh)) from None
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise SimError(f"{name}: expected a non-empty trimesh.Trimesh")
        v = np.asarray(mesh.vertices, dtype=float).tolist()
        f = np.asarray(mesh.faces, dtype=int).reshape(-1).tolist()
        c = self.client
        flags = p.GEOM_FORCE_CONCAVE_TRIMESH if mass == 0 else 0
        col = c.createCollisionShape(p.GEOM_MESH, vertices=v, indices=f, flags=flags)
        vis = c.createVisualShape(p.GEOM_MESH, vertices=v, indices=f, rgbaColor=list(rgba))
        pos, quat = _pq(T_world_body)
        body = c.createMultiBody(mass, col, vis, pos, quat)
        c.changeDynamics(body, -1, lateralFriction=friction)
        # pybullet keeps a dynamic body's base at its centre of mass: remember the offset
        info = c.getDynamicsInfo(body, -1)
        self._T_com_frame[body] = se3.inv(se3.transform_from_pq(info[3], info[4]))
        self._set_frame(body, se3.check_transform(T_world_body))
        self.visual_meshes[body] = (np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=int))
        return self._register(name, body)

    def _set_frame(self, body: int, T_world_body: np.ndarray) -> None:
        T = T_world_body @ se3.inv(self._T_com_frame.get(body, np.eye(4)))
        pos, quat = _pq(T)
        self.client.resetBasePositionAndOrientation(body, pos, quat)

    def pose(self, name: str) -> np.ndarray:
        """``T_world_body`` (4, 4) of a body (its own frame, not pybullet's centre of mass)."""
        body = self.body(name)
        pos, quat = self.client.getBasePositionAndOrientation(body)
        return se3.transform_from_pq(pos, quat) @ self._T_com_frame.get(body, np.eye(4))

    def set_pose(self, name: str, T_world_body: ArrayLike) -> None:
        """Put a body at ``T_world_body`` (4, 4) and stop it."""
        body = self.body(name)
        self._set_frame(body, se3.check_transform(T_world_body))
        self.client.resetBaseVelocity(body, [0, 0, 0], [0, 0, 0])

    def remove(self, name: str) -> None:
        """Remove a body."""
        body = self.body(name)
        del self.bodies[name]
        self.client.removeBody(body)

    # ------------------------------------------------------------------ simulation
    def add_robot(self, robot: Any, name: str | None = None) -> Any:
        """Load ``robot`` (a :class:`tooluse.core.robot.Robot` with ``urdf_path``) at its ``T_world_base``."""
        from ._robot import SimRobot

        sim = SimRobot(self, robot, name or robot.name)
        self.robots[sim.name] = sim
        return sim

    def step(self, n: int = 1) -> None:
        """Advance physics ``n`` steps (does nothing but keep attached tools in place when kinematic)."""
        for _ in range(n):
            if not self.kinematic:
                self.client.stepSimulation()
        for r in self.robots.values():
            r._follow()

    def distance(self, a: str, b: str, max_distance: float = 0.05) -> float:
        """Smallest distance (m, negative when penetrating) between two bodies, up to ``max_distance``."""
        pts = self.client.getClosestPoints(self.body(a), self.body(b), max_distance)
        return min((pt[8] for pt in pts), default=float(max_distance))

    def render(self, width: int = 320, height: int = 240, eye: ArrayLike = (1.4, -0.9, 0.9),
               target: ArrayLike = (0.45, 0.0, 0.05), fov_deg: float = 50.0) -> np.ndarray:
        """An RGB image (height, width, 3) uint8 from TinyRenderer (no GPU or display needed)."""
        c = self.client
        view = c.computeViewMatrix(list(eye), list(target), [0, 0, 1])
        proj = c.computeProjectionMatrixFOV(fov_deg, width / height, 0.05, 10.0)
        img = c.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER)
        return np.reshape(np.asarray(img[2], dtype=np.uint8), (height, width, 4))[:, :, :3]

    def render_png(self, path: str | Path, **kw: Any) -> Path:
        """Render (see :meth:`render`) and write a PNG file; returns its path."""
        from PIL import Image

        out = Path(path)
        Image.fromarray(self.render(**kw)).save(out)
        return out

    def close(self) -> None:
        """Disconnect this world's client."""
        try:
            self.client.disconnect()
        except Exception:  # already disconnected
            pass

    def __enter__(self) -> "World":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

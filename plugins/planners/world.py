"""A scene in a pybullet world (``tooluse.core.sim.World``, kinematic), its robot, and probes.

Every thing is one compound body of boxes (so an L stays an L, not its convex hull). Each movable
thing also gets a *probe*: a second copy, away from the scene, that affordance planning moves along
candidate paths to ask what the environment alone allows, without disturbing the scene.
"""

from __future__ import annotations

import os

import numpy as np
import pybullet as p
import pybullet_data

from tooluse.core import se3
from tooluse.core.plugins import get_plugin_manager
from tooluse.core.sim import World

from .scenes import Scene, Thing

IIWA_HOME = np.array([0.0, 0.6, 0.0, -1.3, 0.0, 1.2, 0.0])
PARK = se3.transform_from(p=[0.0, 0.0, -5.0])


def quat_xyzw(R: np.ndarray) -> list[float]:
    """Quaternion ``[x, y, z, w]`` of a rotation matrix (3x3), by Shepperd's method.

    The probes are moved thousands of times per affordance query; scipy's conversion costs more
    than the collision query itself.
    """
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0.0:
        s = 2.0 * np.sqrt(tr + 1.0)
        q = [(R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s]
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2])
        q = [0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s]
    elif R[1, 1] > R[2, 2]:
        s = 2.0 * np.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2])
        q = [(R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s]
    else:
        s = 2.0 * np.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1])
        q = [(R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s, (R[1, 0] - R[0, 1]) / s]
    return [float(x) for x in q]


def make_robot(name: str, seed: int = 0):
    """The planner's robots through the robot plugins: ``iiwa`` (pybullet_data's Kuka LBR iiwa, via
    the generic ``urdf`` backend) or ``youbot``."""
    pm = get_plugin_manager()
    if name == "iiwa":
        path = os.path.join(pybullet_data.getDataPath(), "kuka_iiwa", "model.urdf")
        return pm.get("robots", "urdf").create(path=path, flange_link="lbr_iiwa_link_7", name="iiwa",
                                               home=IIWA_HOME, seed=seed)
    if name == "youbot":
        return pm.get("robots", "youbot").create(seed=seed)
    raise ValueError(f"robot: expected iiwa or youbot, got {name!r}")


def _body(client, thing: Thing, T: np.ndarray, collide: bool = True) -> int:
    pos, quat = se3.pq_from_transform(T)
    if thing.shape == "cylinder":
        (r, _, hz), c = thing.parts[0]
        col = client.createCollisionShape(p.GEOM_CYLINDER, radius=r, height=2 * hz, collisionFramePosition=list(c)) if collide else -1
        vis = client.createVisualShape(p.GEOM_CYLINDER, radius=r, length=2 * hz, visualFramePosition=list(c), rgbaColor=list(thing.rgba))
        return client.createMultiBody(0.0, col, vis, pos.tolist(), quat.tolist())
    halves = [list(h) for h, _ in thing.parts]
    centres = [list(c) for _, c in thing.parts]
    col = client.createCollisionShapeArray([p.GEOM_BOX] * len(halves), halfExtents=halves,
                                           collisionFramePositions=centres) if collide else -1
    vis = client.createVisualShapeArray([p.GEOM_BOX] * len(halves), halfExtents=halves,
                                        visualFramePositions=centres, rgbaColors=[list(thing.rgba)] * len(halves))
    return client.createMultiBody(0.0, col, vis, pos.tolist(), quat.tolist())


class SceneWorld:
    """A scene loaded into a kinematic :class:`World` with its robot (``arm``) and probes.

    ``world.bodies`` names every thing (and the table and the robot); probes are kept apart in
    :attr:`probes` so robot collision checks never see them.
    """

    def __init__(self, scene: Scene, robot=None, with_robot: bool = True) -> None:
        self.scene = scene
        self.world = World(kinematic=True)
        c = self.world.client
        s = scene.s
        if scene.floor is not None:  # the original layout: a floor around the base
            (hx, hy), (cx, cy) = scene.floor
            self.world.add_table(size=(2 * hx, 2 * hy, 0.1), center_xy=(cx, cy))
        else:
            lo_x = scene.layout.centre[0] - 0.32 * s
            self.world.add_table(size=(0.95 * s, 0.9 * s, 0.04), center_xy=(lo_x + 0.475 * s, scene.layout.centre[1]))
        for r in scene.regions:
            if r.rgba is not None:
                half = [(r.hi[0] - r.lo[0]) / 2, (r.hi[1] - r.lo[1]) / 2, 0.0008]
                vis = c.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=list(r.rgba))
                c.createMultiBody(0.0, -1, vis, [(r.lo[0] + r.hi[0]) / 2, (r.lo[1] + r.hi[1]) / 2, r.z + 0.0008])
        for t in scene.things.values():
            self.world.bodies[t.name] = _body(c, t, t.T_world)
        self.probes = {t.name: _body(c, t, PARK) for t in scene.things.values() if t.movable}
        self.static = [n for n, t in scene.things.items() if not t.movable] + ["table"]
        # bound once: the client looks each function up per call, which costs about as much as a query
        self._reset, self._closest = c.resetBasePositionAndOrientation, c.getClosestPoints
        self.arm = None
        if with_robot:
            self.robot = robot if robot is not None else make_robot(scene.layout.robot)
            self.arm = self.world.add_robot(self.robot)

    # ------------------------------------------------------------------ state
    def set_poses(self, poses: dict[str, np.ndarray]) -> None:
        """Put things at ``T_world`` poses (name -> 4x4)."""
        for n, T in poses.items():
            self.world.set_pose(n, T)

    def env_names(self, exclude: set[str], movables: bool = True) -> list[str]:
        """Bodies an object is checked against: things and the table, not the robot nor ``exclude``."""
        out = []
        for n in self.world.bodies:
            if n in exclude or (self.arm is not None and n == self.arm.name):
                continue
            if not movables and n in self.scene.things and self.scene.things[n].movable:
                continue
            out.append(n)
        return out

    def probe_clearance(self, name: str, T: np.ndarray, env: list[str], max_d: float = 0.3) -> float:
        """Smallest distance (m, negative when penetrating) of thing ``name`` at pose ``T`` to ``env``."""
        pb, bodies, closest = self.probes[name], self.world.bodies, self._closest
        self._reset(pb, T[:3, 3].tolist(), quat_xyzw(T[:3, :3]))
        d = max_d
        for n in env:
            for pt in closest(pb, bodies[n], max_d):
                d = min(d, pt[8])
        return d

    def probe_collides(self, name: str, T: np.ndarray, env: list[str]) -> bool:
        """True when thing ``name`` at ``T`` penetrates anything in ``env``."""
        return self.probe_clearance(name, T, env, max_d=0.0) < 0.0

    def colliders(self, name: str, T: np.ndarray, env: list[str]) -> set[str]:
        """Names in ``env`` that thing ``name`` at ``T`` penetrates."""
        pb = self.probes[name]
        self._reset(pb, T[:3, 3].tolist(), quat_xyzw(T[:3, :3]))
        return {n for n in env if any(pt[8] < 0.0 for pt in self._closest(pb, self.world.bodies[n], 0.0))}

    def close(self) -> None:
        """Disconnect the world."""
        self.world.close()

"""Substitute objects: convex parts (collision), a mesh (alignment, pictures), grasps, ground truth.

Tools are built in the frame convention of the task's source tool (see each task module), then
stored in a fixed random frame (``T_conv_obj``), as a scanned model would arrive: the alignment
must not profit from a shared convention. Grasps are given in the convention frame and carried
over (``T_flange_obj = T_flange_conv @ T_conv_obj``). The catalogue's manipulanda stay in the task's
convention (their frame is where the task puts them: on the table at the configuration's start pose);
generated ones (``random_frame=True``) are stored in a random frame too, and the task puts their
convention frame at the start (the body at ``start @ T_conv_obj``).

Real meshes come from ``pybullet_data``: the mug (``objects/mug.obj`` with its convex
decomposition ``mug_col.obj``), the duck (``duck_vhacd.obj``), the toy cube (``toys/``) and
the football (``soccerball.obj``).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from tooluse.core import se3


def Tr(x: float, y: float, z: float) -> np.ndarray:
    """A translation as a 4x4 transform."""
    return se3.transform_from(p=[x, y, z])


def Rot(axis: str, deg: float) -> np.ndarray:
    """A rotation about a coordinate axis (degrees) as a 4x4 transform."""
    w = {"x": [1.0, 0, 0], "y": [0, 1.0, 0], "z": [0, 0, 1.0]}[axis]
    return se3.transform_from(se3.so3_exp(np.deg2rad(deg) * np.array(w)))


def grasp(along_m: float, yaw_deg: float, side_m: float = 0.0) -> np.ndarray:
    """``T_flange_conv``: flange z (down) along the tool's z, the tool origin ``along_m`` below the
    flange, turned ``yaw_deg`` about it and shifted ``side_m`` along the flange's x."""
    return Tr(side_m, 0.0, along_m) @ Rot("z", yaw_deg)


def box(size: tuple[float, float, float], T: np.ndarray | None = None) -> trimesh.Trimesh:
    """A box of full ``size`` at ``T``."""
    m = trimesh.creation.box(size)
    return m.apply_transform(T) if T is not None else m


def cyl(r: float, h: float, T: np.ndarray | None = None, sections: int = 20) -> trimesh.Trimesh:
    """A cylinder (axis z, centred) at ``T``."""
    m = trimesh.creation.cylinder(radius=r, height=h, sections=sections)
    return m.apply_transform(T) if T is not None else m


def ellipsoid(radii: tuple[float, float, float], T: np.ndarray | None = None) -> trimesh.Trimesh:
    """An ellipsoid with semi-axes ``radii`` at ``T``."""
    m = trimesh.creation.icosphere(2, 1.0)
    m.apply_scale(radii)
    return m.apply_transform(T) if T is not None else m


def container(inner: float, height: float, wall: float, floor: float, round_: bool = True, n: int = 16) -> list[trimesh.Trimesh]:
    """Convex parts of an open container (base at z = 0): a floor and ``n`` wall pieces (round)
    or four walls (square, ``inner`` = half the inner side)."""
    parts = [cyl(inner + wall, floor, Tr(0, 0, floor / 2), 32) if round_ else
             box((2 * (inner + wall),) * 2 + (floor,), Tr(0, 0, floor / 2))]
    if round_:
        seg = 2 * (inner + wall) * np.tan(np.pi / n) + 0.002
        for k in range(n):
            a = 2 * np.pi * k / n
            parts.append(box((wall, seg, height), Rot("z", np.rad2deg(a)) @ Tr(inner + wall / 2, 0, height / 2)))
    else:
        for a in (0, 90, 180, 270):
            parts.append(box((wall, 2 * (inner + wall), height), Rot("z", a) @ Tr(inner + wall / 2, 0, height / 2)))
    return parts


def container_mesh(inner: float, height: float, wall: float, floor: float, round_: bool = True) -> trimesh.Trimesh:
    """A clean surface of the container (a revolved profile, or a square one), for alignment."""
    prof = np.array([(0, 0), (inner + wall, 0), (inner + wall, height), (inner, height), (inner, floor), (0, floor)])
    if round_:
        return trimesh.creation.revolve(prof, sections=40)
    m = trimesh.creation.revolve(prof * [np.sqrt(2), 1], sections=4)
    return m.apply_transform(Rot("z", 45))


@dataclass
class SubObject:
    """A substitute tool or manipulandum (see the module docstring)."""

    name: str
    task: str
    role: str  # "tool" or "manipulandum"
    parts: list[trimesh.Trimesh]
    similar: bool
    source: str = "built with trimesh"
    visual: trimesh.Trimesh | None = None
    grasps: list[np.ndarray] = field(default_factory=list)
    mass: float = 0.2
    #: ground truth for the evaluators, in the convention frame (e.g. the striking region)
    truth: dict = field(default_factory=dict)
    #: T_conv_obj: the stored frame in the convention frame (identity for manipulanda by default)
    T_conv_obj: np.ndarray = field(default_factory=lambda: np.eye(4))
    #: the seed of a tool's random stored frame (default: from its name, the catalogue's)
    frame_seed: int | None = None
    #: store the object in a random frame (default: tools only; a manipulandum with it arrives as a
    #: scanned model would: the adapters place and judge it through ``T_conv_obj``, the method estimates it)
    random_frame: bool | None = None

    def __post_init__(self) -> None:
        if self.random_frame if self.random_frame is not None else self.role == "tool":
            rng = np.random.default_rng(sum(map(ord, self.name)) if self.frame_seed is None else self.frame_seed)
            R = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
            self.T_conv_obj = se3.transform_from(R, rng.uniform(-0.05, 0.05, 3))
        inv = se3.inv(self.T_conv_obj)
        self.parts = [m.copy().apply_transform(inv) for m in self.parts]
        if self.visual is not None:
            self.visual = self.visual.copy().apply_transform(inv)
        self.grasps = [g @ self.T_conv_obj for g in self.grasps]

    def mesh(self) -> trimesh.Trimesh:
        """The surface used for alignment and pictures (object frame)."""
        return self.visual if self.visual is not None else trimesh.util.concatenate(self.parts)

    def to_obj(self, T_obj_conv_point: np.ndarray) -> np.ndarray:
        """Points (K, 3) given in the convention frame, in the object frame."""
        P = np.atleast_2d(T_obj_conv_point)
        inv = se3.inv(self.T_conv_obj)
        return P @ inv[:3, :3].T + inv[:3, 3]

    def export(self, path: str) -> str:
        """Write the mesh (object frame) to ``path`` (any format trimesh writes); returns the path."""
        self.mesh().export(path)
        return path


def _data(rel: str) -> str:
    import pybullet_data

    return os.path.join(pybullet_data.getDataPath(), rel)


@lru_cache(maxsize=None)
def _load_parts(rel: str) -> tuple[trimesh.Trimesh, ...]:
    """The ``o`` groups of a convex decomposition shipped with pybullet_data (OBJ indices are global)."""
    verts, groups = [], [[]]
    for line in open(_data(rel)):
        if line.startswith("v "):
            verts.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("o ") or line.startswith("g "):
            groups.append([])
        elif line.startswith("f "):
            groups[-1].append([int(t.split("/")[0]) - 1 for t in line.split()[1:4]])
    V = np.array(verts)
    out = []
    for faces in groups:
        if len(faces) >= 4:
            idx = np.unique(np.array(faces))
            out.append(trimesh.Trimesh(V[idx]).convex_hull)
    return tuple(out)


def real_mesh(rel: str, T: np.ndarray, scale: float = 1.0, parts_rel: str | None = None) -> tuple[trimesh.Trimesh, list[trimesh.Trimesh]]:
    """A pybullet_data mesh (visual) and its convex parts, scaled then moved by ``T``."""
    vis = trimesh.load(_data(rel), force="mesh")
    parts = [p.copy() for p in _load_parts(parts_rel)] if parts_rel else [vis.convex_hull]
    out = []
    for m in [vis] + parts:
        m = m.copy()
        m.apply_scale(scale)
        out.append(m.apply_transform(T))
    return out[0], out[1:]


def recentre(rel: str, scale: float, bottom_to_origin_m: float, rot: np.ndarray | None = None) -> np.ndarray:
    """The transform that puts a scaled pybullet_data mesh (turned by ``rot``) with its x-y centre
    on the z axis and its bottom ``bottom_to_origin_m`` below the origin."""
    m = trimesh.load(_data(rel), force="mesh")
    m.apply_scale(scale)
    R = rot if rot is not None else np.eye(4)
    m.apply_transform(R)
    lo, hi = m.bounds
    c = (lo + hi) / 2
    return Tr(-c[0], -c[1], -lo[2] - bottom_to_origin_m) @ R


__all__ = ["SubObject", "Rot", "Tr", "box", "container", "container_mesh", "cyl", "ellipsoid", "grasp", "real_mesh",
           "recentre"]

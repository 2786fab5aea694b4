"""Test objects for perception (tests, benchmark, ``tooluse scan`` defaults) and random placements.

Each object is a mesh in its own frame with the rotations that map it onto itself (its
symmetries), so a pose error is measured up to what no sensor can tell apart.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import trimesh

from tooluse.core import se3


@dataclass(frozen=True)
class TestObject:
    """A named mesh (object frame, m) and its proper symmetry rotations (each 3x3, identity first)."""

    name: str
    mesh: trimesh.Trimesh
    symmetries: tuple[np.ndarray, ...] = field(default_factory=lambda: (np.eye(3),))


def _flip(axis: int) -> np.ndarray:
    R = -np.eye(3)
    R[axis, axis] = 1.0
    return R


def block() -> TestObject:
    """A 8 x 5 x 4 cm box (the pushed block): symmetric under half turns about its axes."""
    return TestObject("block", trimesh.creation.box((0.08, 0.05, 0.04)), (np.eye(3), _flip(0), _flip(1), _flip(2)))


def hook() -> TestObject:
    """An L-shaped hook tool: a 20 cm handle (x) with a 7 cm tine (y) at one end; no symmetry."""
    handle = trimesh.creation.box((0.20, 0.02, 0.02))
    tine = trimesh.creation.box((0.02, 0.07, 0.02))
    tine.apply_translation([0.09, 0.035, 0.0])
    m = trimesh.util.concatenate([handle, tine])
    return TestObject("hook", m)


def bunny(size_m: float = 0.10) -> TestObject:
    """pybullet_data's Stanford bunny scaled to ``size_m`` across, centred on its bounding box."""
    import pybullet_data

    m = trimesh.load(f"{pybullet_data.getDataPath()}/bunny.obj", force="mesh")
    m.apply_translation(-m.bounds.mean(axis=0))
    m.apply_scale(size_m / float(np.max(m.extents)))
    return TestObject("bunny", m)


def all_objects() -> list[TestObject]:
    """The benchmark's objects."""
    return [block(), hook(), bunny()]


def stable_poses(mesh: trimesh.Trimesh, n: int = 4) -> list[np.ndarray]:
    """Up to ``n`` most probable resting poses (4, 4) of ``mesh`` on the plane z = 0."""
    T, prob = trimesh.poses.compute_stable_poses(mesh, n_samples=1)
    order = np.argsort(-np.asarray(prob))[:n]
    return [np.asarray(T[i]) for i in order]


def random_placement(rng: np.random.Generator, mesh: trimesh.Trimesh, rests: list[np.ndarray],
                     x: tuple[float, float] = (0.4, 0.7), y: tuple[float, float] = (-0.2, 0.2)) -> np.ndarray:
    """``T_world_obj``: one of the resting poses ``rests``, turned by a random yaw and put at a random
    (x, y) on the table top (z = 0)."""
    R0 = rests[int(rng.integers(len(rests)))]
    yaw = rng.uniform(-np.pi, np.pi)
    Rz = se3.transform_from(np.array([[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]))
    T = Rz @ R0
    T[0, 3] += rng.uniform(*x)
    T[1, 3] += rng.uniform(*y)
    return T


def pose_error(T_est: np.ndarray, T_true: np.ndarray, symmetries: tuple[np.ndarray, ...] = (np.eye(3),)) -> tuple[float, float]:
    """(position error m, rotation error rad) of an estimate, the least over the object's symmetries
    (a symmetry S maps the object onto itself, so ``T_true @ S`` is as true as ``T_true``)."""
    best = (np.inf, np.inf)
    for S in symmetries:
        T = T_true.copy()
        T[:3, :3] = T_true[:3, :3] @ S
        dp, dr = se3.pose_distance(T_est, T)
        if dr < best[1]:
            best = (dp, dr)
    return best


def direction_error(T_est: np.ndarray, T_true: np.ndarray, d_obj: np.ndarray) -> float:
    """The angle (rad) between an object-frame direction ``d_obj`` (3,) as posed by an estimate and
    by the truth (e.g. a mug's upright axis, or the side its handle is on)."""
    d = np.asarray(d_obj, dtype=float) / np.linalg.norm(d_obj)
    return float(np.arccos(np.clip((T_est[:3, :3] @ d) @ (T_true[:3, :3] @ d), -1.0, 1.0)))


def add_object(world: Any, obj: TestObject, T_world_obj: np.ndarray, name: str | None = None) -> str:
    """Add ``obj`` to a ``World`` (static) at ``T_world_obj``; returns the body name."""
    n = name or obj.name
    world.add_mesh(n, obj.mesh, T_world_obj, mass=0.0)
    return n

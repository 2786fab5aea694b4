"""The frame of a substitute manipulandum that arrives in an arbitrary frame (a scan, a generated mesh).

A skill is learned with the source manipulandum in its task's convention frame (the frame the task's
configurations give the start and goal of, e.g. a block's centre with its bottom 2 cm below). A
substitute mesh arrives in any frame, as a scanner writes it. :func:`estimate_frame` finds
``T_conv_obj`` (the mesh's frame in the convention frame) the way Star 2 aligns a substitute object to
the learned one, on geometry, with the one thing a robot sees of it besides its shape: which way is up
when it rests on the table (the world's +z in the object frame, from any perceived pose of it there).

Steps, deterministic given the meshes and ``up``:

1. turn the mesh so that ``up`` is +z (the shortest rotation);
2. yaw: the principal axes of the footprint (the x-y spread of surface samples) put on the source's,
   in the four ways that keep them on axes; each candidate is set on the source's support plane (its
   lowest point at the source's) with its footprint's box centre on the source's, and scored by the
   symmetric mean distance between the two surfaces (sampled); the least wins, ties (within 0.5 mm)
   going to the first.

Where the substitute is symmetric the candidates tie and any of them is the same object in the same
place. The estimate is only a starting frame: :func:`~.skill.substitute_skill` still aligns the
substitute to the source in it (which absorbs a yaw or centre the footprint could not tell); the
estimate decides the up direction (the upright alignment needs it) and, for a task with a goal, which
point of the substitute is taken for the frame the goal is given for.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from .. import se3

#: surface samples per mesh, and the score tie (m) within which the first candidate is kept
SAMPLES, TIE_M = 1500, 5e-4


def rotation_to_up(up: np.ndarray) -> np.ndarray:
    """The shortest rotation (3x3) taking the unit vector ``up`` (3,) to +z."""
    a = np.asarray(up, dtype=float)
    n = float(np.linalg.norm(a))
    if not np.isfinite(n) or n < 1e-9:
        raise ValueError(f"up must be a nonzero finite 3-vector, got {up!r}")
    a = a / n
    z = np.array([0.0, 0.0, 1.0])
    axis = np.cross(a, z)
    s, c = float(np.linalg.norm(axis)), float(a @ z)
    if s < 1e-12:
        return np.eye(3) if c > 0 else np.diag([1.0, -1.0, -1.0])
    return se3.so3_exp(axis / s * np.arctan2(s, c))


def _footprint_angle(P: np.ndarray) -> tuple[float, float]:
    """The angle of the major principal axis of points' x-y spread, and the ratio of the two spreads."""
    xy = P[:, :2] - P[:, :2].mean(axis=0)
    w, v = np.linalg.eigh(xy.T @ xy / len(xy))
    major = v[:, 1]
    return float(np.arctan2(major[1], major[0])), float(np.sqrt(w[1] / max(w[0], 1e-12)))


def _placed(P: np.ndarray, yaw: float, src_lo: np.ndarray, src_hi: np.ndarray) -> np.ndarray:
    """``P`` (K, 3) turned by ``yaw`` about z, its footprint's box centre on the source's, its lowest
    point at the source's: the translation that does it (3,)."""
    Rz = se3.so3_exp(np.array([0.0, 0.0, yaw]))
    Q = P @ Rz.T
    lo, hi = Q.min(axis=0), Q.max(axis=0)
    t = np.zeros(3)
    t[:2] = (src_lo[:2] + src_hi[:2]) / 2 - (lo[:2] + hi[:2]) / 2
    t[2] = src_lo[2] - lo[2]
    return t


def estimate_frame(src_man: trimesh.Trimesh, sub_man: trimesh.Trimesh, up: np.ndarray) -> tuple[np.ndarray, dict]:
    """``(T_conv_obj, record)``: the frame of ``sub_man`` (its own, arbitrary) in the convention frame of
    ``src_man`` (the source manipulandum, in the frame its skill was learned in), given ``up`` (3,):
    the world's +z in ``sub_man``'s frame as it rests on the table (e.g. ``R_world_obj.T @ [0, 0, 1]``
    of a perceived pose). ``record``: the chosen yaw (degrees), the candidates' scores (mm) and the
    footprints' elongations. See the module docstring."""
    R_up = rotation_to_up(up)
    P = np.asarray(trimesh.sample.sample_surface_even(sub_man, SAMPLES, seed=0)[0]) @ R_up.T
    S = np.asarray(trimesh.sample.sample_surface_even(src_man, SAMPLES, seed=0)[0])
    src_lo, src_hi = S.min(axis=0), S.max(axis=0)
    a_sub, e_sub = _footprint_angle(P)
    a_src, e_src = _footprint_angle(S)
    tree_s = cKDTree(S)
    cands = []
    for k in range(4):
        yaw = a_src - a_sub + k * np.pi / 2
        t = _placed(P, yaw, src_lo, src_hi)
        Q = P @ se3.so3_exp(np.array([0.0, 0.0, yaw])).T + t
        score = float(tree_s.query(Q)[0].mean() + cKDTree(Q).query(S)[0].mean()) / 2
        cands.append((score, yaw, t))
    best = min(cands, key=lambda c: c[0])
    score, yaw, t = next(c for c in cands if c[0] <= best[0] + TIE_M)
    T = se3.transform_from(se3.so3_exp(np.array([0.0, 0.0, yaw])) @ R_up, t)
    rec = {"yaw_deg": float(np.degrees(yaw)), "scores_mm": [round(c[0] * 1000, 2) for c in cands],
           "elongation_sub": round(e_sub, 3), "elongation_src": round(e_src, 3)}
    return T, rec


def up_as_seen(task: Any, config: Any, perception: Any = None) -> np.ndarray:
    """The world's +z (3,) in the manipulandum's own frame as it rests at ``config``'s start, seen by
    ``perception`` (a back-end, estimating the body with the task's model of it) in a kinematic copy of
    ``task``'s scene, levelled onto the resting pose of its mesh nearest it when within 5 degrees
    (:func:`~tooluse.core.evaluation.perception.level_on_table`: the sensor's tilt is not the object's);
    without one, the body's true pose (ideal perception). This is what a robot knows
    of a substitute's frame before aligning it: how it stands on the table."""
    from ..evaluation.perception import level_on_table, manipulandum_body
    from ..evaluation.physics import _quiet_stdout
    from ..sim import World

    with _quiet_stdout():
        world = World(kinematic=True)
    try:
        scene = task.build_scene(world, config) or {}
        name, mesh = manipulandum_body(task, scene)
        if perception is None:
            T = world.pose(name)
        else:  # gravity's prior, as every trial's perceived start (perceive_trial): it rests on one of its faces
            T = perception.estimate_object_pose(world, name, mesh).T_world_obj
            if "table" in world.bodies and mesh is not None:
                T = level_on_table(T, mesh, 0.0)[0]
    finally:
        world.close()
    return np.asarray(T, dtype=float)[:3, :3].T @ np.array([0.0, 0.0, 1.0])


__all__ = ["estimate_frame", "rotation_to_up", "up_as_seen"]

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


def surface_points(obj: Any) -> np.ndarray:
    """(K, 3) surface samples of a mesh (:data:`SAMPLES`, evenly spread, seed 0), or the points of a
    point cloud (anything with ``points``, e.g. a scanned source; at most :data:`SAMPLES`, every n-th)."""
    if isinstance(obj, trimesh.Trimesh):
        return np.asarray(trimesh.sample.sample_surface_even(obj, SAMPLES, seed=0)[0])
    P = np.asarray(obj.points, dtype=float)
    return P[:: max(1, len(P) // SAMPLES)]


def estimate_frame(src_man: Any, sub_man: trimesh.Trimesh, up: np.ndarray) -> tuple[np.ndarray, dict]:
    """``(T_conv_obj, record)``: the frame of ``sub_man`` (its own, arbitrary) in the convention frame of
    ``src_man`` (the source manipulandum, in the frame its skill was learned in: a mesh, or a scanned
    cloud of it), given ``up`` (3,):
    the world's +z in ``sub_man``'s frame as it rests on the table (e.g. ``R_world_obj.T @ [0, 0, 1]``
    of a perceived pose). ``record``: the chosen yaw (degrees), the candidates' scores (mm) and the
    footprints' elongations. See the module docstring."""
    R_up = rotation_to_up(up)
    P = surface_points(sub_man) @ R_up.T
    S = surface_points(src_man)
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


def parts_centre_of_mass(parts: list) -> np.ndarray:
    """The centre of mass (3,) of a body of convex ``parts`` of one density (volume-weighted centres;
    the one :func:`~.evaluate.add_compound` gives pybullet)."""
    vols = np.array([abs(m.volume) if m.is_volume else 0.0 for m in parts])
    if vols.sum() <= 0:
        return np.asarray(trimesh.util.concatenate(parts).centroid, dtype=float)
    return np.array([m.center_mass if v > 0 else m.centroid for m, v in zip(parts, vols)]).T @ vols / vols.sum()


#: stable poses within this probability of the most probable one tie (a bowl on its base or its rim)
POSE_TIE = 0.02


def resting_rotation(parts: list, mesh: trimesh.Trimesh | None = None) -> tuple[np.ndarray, float]:
    """How a body of convex ``parts`` (its own frame) comes to rest on a table: the rotation (3x3, own
    frame -> a frame whose +z is up) of its most probable stable pose (trimesh's
    ``compute_stable_poses`` on the parts' hull about their centre of mass: the hull face whose basin
    of attraction, as the body tips, is the widest), and that pose's probability. Poses within
    :data:`POSE_TIE` of it tie (the hull cannot tell a bowl's base from its rim); with the body's
    ``mesh``, a container is then set down open side up (the pose whose up is nearest the opening of
    its cavity, :func:`~.cavity.cavity`); otherwise, and for a body without a cavity, the first."""
    hull = trimesh.util.concatenate(parts).convex_hull
    Ts, probs = hull.compute_stable_poses(center_mass=parts_centre_of_mass(parts))
    if not len(Ts):
        raise ValueError("no stable pose: the body has no volume")
    best = 0
    tied = [i for i in range(len(Ts)) if probs[i] >= probs[0] - POSE_TIE]
    if mesh is not None and len(tied) > 1:
        from .cavity import cavity

        cav = cavity(mesh)
        if cav.share > 0.05 and cav.openness > 0.3:
            best = max(tied, key=lambda i: float(np.asarray(Ts[i])[2, :3] @ cav.opening))
    return np.asarray(Ts[best], dtype=float)[:3, :3], float(probs[best])


def _canonical_yaw(mesh: trimesh.Trimesh, R: np.ndarray) -> np.ndarray:
    """``R`` (a resting rotation) followed by the turn about the vertical that puts the major horizontal
    principal axis of the body's hull (its volume's second moments, exact in any frame, whatever way the
    hull's faces are triangulated) along +x, pointing where the surface's third moment along it is
    positive: the same turn of the body in the world whatever frame its mesh is written in."""
    hull = mesh.convex_hull
    C = R @ (np.trace(hull.moment_inertia) / 2 * np.eye(3) - hull.moment_inertia) @ R.T  # its volume's spread
    w, v = np.linalg.eigh(C[:2, :2])
    a = float(np.arctan2(v[1, 1], v[0, 1]))
    P = surface_points(mesh) @ R.T
    Rz = se3.so3_exp(np.array([0.0, 0.0, -a]))
    x = (P @ Rz.T)[:, 0]
    if np.mean((x - x.mean()) ** 3) < 0:
        Rz = se3.so3_exp(np.array([0.0, 0.0, np.pi])) @ Rz
    return Rz @ R


def resting_frame(src_man: Any, parts: list, mesh: trimesh.Trimesh | None = None) -> tuple[np.ndarray, dict]:
    """``(T_conv_obj, record)``: where a manipulandum given in a frame of its own (a scan) is put at a
    task's start, as it would be set down: in its most probable stable pose (:func:`resting_rotation`),
    turned about the vertical by its own shape (:func:`_canonical_yaw`: as one would set it down square
    to the task, the same way in the world whatever frame the mesh is written in), its lowest point on
    the source's (the table, in the convention frame) and its centre of mass above the source's. The truth the physics places and judges the body by (``SubstituteTask(T_conv_man=)``);
    the method never reads it (it sees the body resting and estimates the frame: :func:`estimate_frame`).
    ``mesh``: the body's own surface (for a tie between poses, :func:`resting_rotation`). ``record``: the
    pose's probability and up (the world's +z in the body's frame)."""
    R, prob = resting_rotation(parts, mesh)
    R = _canonical_yaw(trimesh.util.concatenate(parts), R)
    S = surface_points(src_man)
    com_src = (np.asarray(src_man.center_mass if src_man.is_volume else src_man.centroid, dtype=float)
               if isinstance(src_man, trimesh.Trimesh) else S.mean(axis=0))
    V = np.vstack([m.vertices for m in parts]) @ R.T
    c = R @ parts_centre_of_mass(parts)
    t = np.array([com_src[0] - c[0], com_src[1] - c[1], S[:, 2].min() - V[:, 2].min()])
    rec = {"stable_probability": round(prob, 3), "up": [round(float(x), 4) for x in R.T @ np.array([0.0, 0.0, 1.0])]}
    return se3.transform_from(R, t), rec


__all__ = ["POSE_TIE", "estimate_frame", "parts_centre_of_mass", "resting_frame", "resting_rotation", "rotation_to_up", "surface_points",
           "up_as_seen"]

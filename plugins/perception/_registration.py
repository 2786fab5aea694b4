"""Point-cloud steps of the pose pipeline (open3d): segment an object, register it to its model.

Every threshold is in :class:`Settings`. Clouds are ``(N, 3)`` float arrays in the world frame
unless named otherwise; open3d objects stay inside this module.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.spatial import cKDTree

from tooluse.core import se3
from tooluse.core.optional import open3d


@dataclass(frozen=True)
class Settings:
    """Thresholds of segmentation and registration (metres unless named otherwise)."""

    #: voxel of the clouds features are computed on; finer ICP runs at half of it
    voxel_m: float = 0.005
    #: RANSAC plane fit: inlier distance of the table plane, iterations
    plane_threshold_m: float = 0.005
    plane_iterations: int = 300
    #: foreground points closer than this to a background point are background
    background_radius_m: float = 0.007
    #: DBSCAN neighbourhood of the object cluster and its minimum size
    cluster_eps_m: float = 0.012
    min_points: int = 40
    #: feature matching RANSAC: iterations, confidence, hypotheses (restarts with other seeds)
    ransac_iterations: int = 30000
    ransac_confidence: float = 0.999
    hypotheses: int = 3
    #: a point within this distance of the posed model is an inlier (the score is their share)
    inlier_m: float = 0.004
    #: below this score the object counts as not found
    min_score: float = 0.6
    #: two cameras whose scores differ by at most this much (and whose poses agree) are averaged
    similar_score: float = 0.05
    agree_m: float = 0.01
    agree_deg: float = 10.0
    #: a hypothesis sinking deeper than this into the support plane is rejected
    max_penetration_m: float = 0.008
    #: after choosing, refine by ICP on the merged cloud of all cameras that saw the object
    refine_merged: bool = True
    #: headings tried per resting pose of the model on the table, and hypotheses given a fine ICP
    yaw_steps: int = 8
    refine_top: int = 3
    #: resting poses of the model on a plane, most probable first
    rests: int = 4
    #: model points sampled from the mesh surface
    model_points: int = 4000


SETTINGS = Settings()


def _pcd(points: np.ndarray) -> Any:
    o3d = open3d()
    pc = o3d.geometry.PointCloud()
    pc.points = o3d.utility.Vector3dVector(np.asarray(points, dtype=float))
    return pc


def remove_plane(points: np.ndarray, s: Settings = SETTINGS, seed: int = 0) -> np.ndarray:
    """The points (N, 3) off the dominant plane (the table), found by RANSAC; kept as they are
    when the plane is not roughly horizontal (then it is no table)."""
    if len(points) < 50:
        return points
    o3d = open3d()
    o3d.utility.random.seed(seed)
    model, inliers = _pcd(points).segment_plane(s.plane_threshold_m, 3, s.plane_iterations)
    normal = np.asarray(model[:3]) / np.linalg.norm(model[:3])
    if abs(normal[2]) < 0.9:
        return points
    keep = np.ones(len(points), dtype=bool)
    keep[np.asarray(inliers, dtype=int)] = False
    return points[keep]


def subtract(foreground: np.ndarray, background: np.ndarray, radius_m: float) -> np.ndarray:
    """Foreground points (N, 3) farther than ``radius_m`` from every background point."""
    if len(background) == 0 or len(foreground) == 0:
        return foreground
    d, _ = cKDTree(background).query(foreground, distance_upper_bound=radius_m)
    return foreground[~np.isfinite(d)]


def largest_cluster(points: np.ndarray, s: Settings = SETTINGS) -> np.ndarray:
    """The largest DBSCAN cluster of ``points`` (N, 3); empty when none has ``s.min_points``."""
    if len(points) < s.min_points:
        return points[:0]
    labels = np.asarray(_pcd(points).cluster_dbscan(s.cluster_eps_m, 8))
    if labels.max(initial=-1) < 0:
        return points[:0]
    best = np.bincount(labels[labels >= 0]).argmax()
    out = points[labels == best]
    return out if len(out) >= s.min_points else points[:0]


def segment(foreground: np.ndarray, background: np.ndarray, s: Settings = SETTINGS,
            plane: bool = True, seed: int = 0) -> np.ndarray:
    """The object's partial cloud: table plane removed (``plane``), background subtracted, largest
    cluster kept. Both inputs are already cropped to the workspace."""
    pts = remove_plane(foreground, s, seed) if plane else foreground
    pts = subtract(pts, background, s.background_radius_m)
    return largest_cluster(pts, s)


@dataclass
class Model:
    """An object model ready for registration: surface samples with outward normals (object frame)."""

    points: np.ndarray
    normals: np.ndarray
    pcd: Any
    down: Any
    fpfh: Any
    tree: cKDTree
    rests: list[np.ndarray]
    #: the model's axis of nearest symmetry, ``(direction (3,), point (3,), residual m)`` in the object
    #: frame, filled on first use by :func:`near_symmetry_axis`
    axis: tuple[np.ndarray, np.ndarray, float] | None = None


def prepare_model(mesh: Any, s: Settings = SETTINGS, seed: int = 0) -> Model:
    """Sample a ``trimesh.Trimesh`` (object frame) and compute its features."""
    import trimesh

    o3d = open3d()
    pts, faces = trimesh.sample.sample_surface_even(mesh, s.model_points, seed=seed)
    if len(pts) < s.model_points // 2:
        pts, faces = trimesh.sample.sample_surface(mesh, s.model_points, seed=seed)
    normals = np.asarray(mesh.face_normals)[faces]
    pc = _pcd(pts)
    pc.normals = o3d.utility.Vector3dVector(normals)
    down = pc.voxel_down_sample(s.voxel_m)
    fpfh = _fpfh(down, s)
    T_rest, prob = trimesh.poses.compute_stable_poses(mesh, n_samples=1)
    rests = [np.asarray(T_rest[i]) for i in np.argsort(-np.asarray(prob))[:s.rests]]
    return Model(np.asarray(pts), normals, pc, down, fpfh, cKDTree(pts), rests)


def _fpfh(pc: Any, s: Settings) -> Any:
    o3d = open3d()
    return o3d.pipelines.registration.compute_fpfh_feature(
        pc, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * s.voxel_m, max_nn=100))


def _scene_cloud(clouds: list[tuple[np.ndarray, np.ndarray]], voxel: float) -> Any:
    """One open3d cloud of several cameras' ``(points (N, 3), eye (3,))``, each camera's normals
    turned towards it, downsampled to ``voxel``."""
    o3d = open3d()
    out = o3d.geometry.PointCloud()
    for points, eye in clouds:
        pc = _pcd(points).voxel_down_sample(voxel)
        pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2.5 * voxel, max_nn=30))
        eye = np.asarray(eye, dtype=float)
        if np.all(np.isfinite(eye)):
            pc.orient_normals_towards_camera_location(eye)
        else:  # an all-round cloud (a scan): normals away from its centre
            pc.orient_normals_towards_camera_location(np.asarray(points).mean(axis=0))
            pc.normals = o3d.utility.Vector3dVector(-np.asarray(pc.normals))
        out += pc
    return out


def score(points: np.ndarray, model: Model, T_world_obj: np.ndarray, inlier_m: float) -> float:
    """Share of observed points (N, 3, world) within ``inlier_m`` of the model posed at ``T_world_obj``."""
    if len(points) == 0:
        return 0.0
    local = (points - T_world_obj[:3, 3]) @ T_world_obj[:3, :3]
    d, _ = model.tree.query(local, distance_upper_bound=inlier_m)
    return float(np.mean(np.isfinite(d)))


Clouds = list[tuple[np.ndarray, np.ndarray]]


def register(clouds: Clouds, model: Model, s: Settings = SETTINGS, seed: int = 0,
             support_z: float | None = None, init: list[np.ndarray] | None = None,
             resting: bool = True) -> tuple[np.ndarray, float, float]:
    """``(T_world_obj, score, coverage)``: the model posed on partial clouds, each given as
    ``(points (N, 3), eye (3,))`` (one camera, or several merged; an eye of NaN marks an all-round
    cloud, whose normals point away from its centre); ``score`` is the share of the
    points it explains, ``coverage`` see :func:`coverage`.

    Hypotheses: any ``init`` poses, ``s.hypotheses`` global registrations (FPFH features matched
    by RANSAC, one seed each), principal axes laid on principal axes and, with a support plane
    z = ``support_z`` (and ``resting``), the model's resting poses on it at ``s.yaw_steps``
    headings under the cloud's centre. Each is refined by coarse point-to-plane ICP and ranked by score times
    coverage; the best few get a fine ICP and the best of those is kept. Hypotheses sinking into
    the support are rejected.
    """
    o3d = open3d()
    reg = o3d.pipelines.registration
    points = np.concatenate([c[0] for c in clouds])
    eyes = np.array([c[1] for c in clouds], dtype=float)
    src = _scene_cloud(clouds, s.voxel_m)
    src_fine = _scene_cloud(clouds, s.voxel_m / 2)
    src_fpfh = _fpfh(src, s)
    guesses = [se3.inv(T) for T in (init or [])]  # world -> object
    for k in range(s.hypotheses):
        o3d.utility.random.seed(seed * 101 + k)
        res = reg.registration_ransac_based_on_feature_matching(
            src, model.down, src_fpfh, model.fpfh, False, 1.5 * s.voxel_m,
            reg.TransformationEstimationPointToPoint(False), 3,
            [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(1.5 * s.voxel_m)],
            reg.RANSACConvergenceCriteria(s.ransac_iterations, s.ransac_confidence))
        guesses.append(np.asarray(res.transformation))
    guesses += [se3.inv(T) for T in axes_hypotheses(points, model)]
    if support_z is not None and resting:
        guesses += [se3.inv(T) for T in resting_hypotheses(points, model, support_z, s.yaw_steps)]
    tree = cKDTree(points)

    def rank(T_obj_world: np.ndarray) -> tuple[float, float] | None:
        T_world_obj = se3.inv(T_obj_world)
        if support_z is not None and _penetration(model, T_world_obj, support_z) > s.max_penetration_m:
            return None
        sc = score(points, model, T_world_obj, s.inlier_m)
        return round(sc * coverage(tree, model, T_world_obj, eyes, s, support_z), 3), -_rmse(points, model, T_world_obj)

    coarse = []
    for T0 in guesses:
        T = _icp(src, model, T0, coarse_stages(s))
        key = rank(T)
        if key is not None:
            coarse.append((key, T))
    coarse.sort(key=lambda kt: kt[0], reverse=True)
    best, best_key = None, (-1.0, 0.0)
    for _, T0 in coarse[:s.refine_top]:
        T = _icp(src_fine, model, T0, fine_stages(s))
        key = rank(T)
        if key is not None and key > best_key:
            best, best_key = se3.inv(T), key
    if best is None:
        return np.eye(4), 0.0, 0.0
    return best, score(points, model, best, s.inlier_m), coverage(tree, model, best, eyes, s, support_z)


def coarse_stages(s: Settings = SETTINGS) -> tuple[tuple[float, int], ...]:
    """The coarse ICP's (correspondence distance m, iterations) stages, on the ``s.voxel_m`` cloud."""
    return ((3 * s.voxel_m, 30), (1.5 * s.voxel_m, 20))


def fine_stages(s: Settings = SETTINGS) -> tuple[tuple[float, int], ...]:
    """The fine ICP's stages, on the ``s.voxel_m / 2`` cloud."""
    return ((1.2 * s.voxel_m, 40), (0.5 * s.voxel_m, 30))


def icp(pc: Any, model: Model, T_world_obj: np.ndarray, stages: tuple[tuple[float, int], ...]) -> np.ndarray:
    """``T_world_obj`` refined by point-to-plane ICP of the scene cloud ``pc`` (from :func:`scene_cloud`)."""
    return se3.inv(_icp(pc, model, se3.inv(T_world_obj), stages))


def scene_cloud(clouds: Clouds, voxel_m: float) -> Any:
    """One open3d cloud with normals of several cameras' ``(points (N, 3), eye (3,))`` (see :func:`register`)."""
    return _scene_cloud(clouds, voxel_m)


def on_support(model: Model, T_world_obj: np.ndarray, support_z: float) -> np.ndarray:
    """``T_world_obj`` lowered so the posed model's lowest points (1st percentile) are on z = ``support_z``;
    a pose already touching or sinking into it is kept. An object on the table does not float."""
    z = model.points @ T_world_obj[2, :3] + T_world_obj[2, 3]
    T = np.array(T_world_obj, dtype=float)
    T[2, 3] -= max(0.0, float(np.percentile(z, 1)) - support_z)
    return T


def _turned(axis: np.ndarray, point: np.ndarray, angle: float) -> np.ndarray:
    """The turn by ``angle`` (rad) about the line through ``point`` along unit ``axis`` (4, 4)."""
    R = se3.so3_exp(angle * axis)
    return se3.transform_from(R, point - R @ point)


def _asymmetry(points: np.ndarray, tree: cKDTree, axis: np.ndarray, point: np.ndarray) -> float:
    """Mean distance (m, each capped at 1 cm) from ``points`` turned a third, two thirds and a half
    turn about the line (``axis``, ``point``) to the surface samples in ``tree``."""
    out = 0.0
    for angle in (2 * np.pi / 3, 4 * np.pi / 3, np.pi):
        T = _turned(axis, point, angle)
        d, _ = tree.query(points @ T[:3, :3].T + T[:3, 3], distance_upper_bound=0.01)
        out += float(np.mean(np.minimum(d, 0.01)))
    return out / 3


def near_symmetry_axis(model: Model, samples: int = 500) -> tuple[np.ndarray, np.ndarray, float]:
    """``(direction, point, residual)``: the line (object frame) about which the model turns most
    nearly onto itself, and the mean distance (m) left (:func:`_asymmetry`). Starts from each
    of the two principal axes through the centroid it suits best; Nelder-Mead moves the line (two tilts, two shifts). A mug's
    is its cup's axis (its handle tilts the principal axes and moves the centroid off it); a solid of
    revolution's residual is about zero. Cached on the model."""
    from scipy.optimize import minimize

    if model.axis is not None:
        return model.axis
    pts = model.points[np.random.default_rng(0).choice(len(model.points), min(samples, len(model.points)), replace=False)]
    c, Rm = _axes(model.points)
    best = (np.inf, Rm[:, 0], c)
    start = [_asymmetry(pts, model.tree, Rm[:, k], c) for k in range(3)]
    for k in np.argsort(start)[:2]:  # the worst principal axis is not worth moving
        u, v, w = Rm[:, k], Rm[:, (k + 1) % 3], Rm[:, (k + 2) % 3]

        def line(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            d = u + x[0] * v + x[1] * w
            return d / np.linalg.norm(d), c + x[2] * v + x[3] * w

        res = minimize(lambda x: _asymmetry(pts, model.tree, *line(x)), np.zeros(4), method="Nelder-Mead",
                       options={"initial_simplex": np.vstack([np.zeros(4), np.diag([0.1, 0.1, 0.01, 0.01])]),
                                "xatol": 1e-4, "fatol": 1e-5, "maxiter": 300})
        if res.fun < best[0]:
            best = (float(res.fun), *line(res.x))
    model.axis = (best[1], best[2], best[0])
    return model.axis


def on_rest(model: Model, T_world_obj: np.ndarray, support_z: float, max_tilt: float = np.deg2rad(10.0)) -> np.ndarray | None:
    """``T_world_obj`` tilted onto the nearest of the model's resting poses (the least turn that
    makes its down direction a rest's, about its centroid) and put on the support, or None when
    no rest is within ``max_tilt`` (rad). An object lying on the table lies on a face it can rest on."""
    down = T_world_obj[:3, :3].T @ np.array([0.0, 0.0, -1.0])  # object frame
    best, best_a = None, max_tilt
    for T_rest in model.rests:
        d = T_rest[:3, :3].T @ np.array([0.0, 0.0, -1.0])
        a = float(np.arccos(np.clip(d @ down, -1.0, 1.0)))
        if a <= best_a:
            best, best_a = d, a
    if best is None:
        return None
    axis = np.cross(best, down)  # the object-frame turn taking ``best`` onto ``down`` is undone
    n = np.linalg.norm(axis)
    R = np.eye(3) if n < 1e-9 else se3.so3_exp(best_a * axis / n)
    c = model.points.mean(axis=0)
    return on_support(model, T_world_obj @ se3.transform_from(R, c - R @ c), support_z)


def turn_hypotheses(model: Model, T_world_obj: np.ndarray, support_z: float, steps: int) -> list[np.ndarray]:
    """``T_world_obj`` guesses near a fit of an object on the support z = ``support_z``, each put on
    the support (:func:`on_support`): the fit turned about the model's axis of nearest symmetry
    (:func:`near_symmetry_axis`) in ``steps`` equal steps, the fit itself first (a near-symmetric
    object, a mug whose handle is its only cue, standing or lying); and its half turns about the
    model's principal axes through the centroid (upside down, end over end)."""
    d, q, _ = near_symmetry_axis(model)
    out = [T_world_obj @ _turned(d, q, 2 * np.pi * k / steps) for k in range(steps)]
    c, Rm = _axes(model.points)
    for axis in range(3):
        Rf = Rm @ se3.so3_exp(np.pi * np.eye(3)[axis]) @ Rm.T
        out.append(T_world_obj @ se3.transform_from(Rf, c - Rf @ c))
    return [on_support(model, T, support_z) for T in out]


def penetration(model: Model, T_world_obj: np.ndarray, support_z: float) -> float:
    """How deep (m) the posed model's lowest points (1st percentile) sink below z = ``support_z``."""
    return _penetration(model, T_world_obj, support_z)


def resting_hypotheses(points: np.ndarray, model: Model, support_z: float, yaw_steps: int) -> list[np.ndarray]:
    """``T_world_obj`` guesses: each of the model's resting poses on the plane z = ``support_z``,
    turned to ``yaw_steps`` headings, its footprint's centre under the centre of ``points``."""
    cx, cy = np.median(points[:, 0]), np.median(points[:, 1])
    out = []
    for T_rest in model.rests:
        for yaw in np.arange(yaw_steps) * 2 * np.pi / yaw_steps:
            c, sn = np.cos(yaw), np.sin(yaw)
            T = se3.transform_from(np.array([[c, -sn, 0], [sn, c, 0], [0, 0, 1]])) @ T_rest
            foot = model.points @ T[:3, :3].T + T[:3, 3]
            T[:3, 3] += [cx - foot[:, 0].mean(), cy - foot[:, 1].mean(), support_z]
            out.append(T)
    return out


def _axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    c = points.mean(axis=0)
    _, _, Vt = np.linalg.svd(points - c, full_matrices=False)
    R = Vt.T
    if np.linalg.det(R) < 0:
        R[:, 2] *= -1
    return c, R


def axes_hypotheses(points: np.ndarray, model: Model) -> list[np.ndarray]:
    """``T_world_obj`` guesses: the model's principal axes laid on the cloud's, in the four proper
    sign combinations, centroid on centroid (a partial view biases both; ICP takes it from there)."""
    c_m, R_m = _axes(model.points)
    c_p, R_p = _axes(points)
    out = []
    for flip in ((1, 1, 1), (1, -1, -1), (-1, 1, -1), (-1, -1, 1)):
        R = R_p @ np.diag(flip) @ R_m.T
        out.append(se3.transform_from(R, c_p - R @ c_m))
    return out


def _icp(pc: Any, model: Model, T0: np.ndarray, stages: tuple[tuple[float, int], ...]) -> np.ndarray:
    o3d = open3d()
    reg = o3d.pipelines.registration
    T = np.asarray(T0, dtype=float)
    for dist, it in stages:
        r = reg.registration_icp(pc, model.pcd, dist, T, reg.TransformationEstimationPointToPlane(),
                                 reg.ICPConvergenceCriteria(max_iteration=it))
        T = np.asarray(r.transformation)
    return T


def coverage(tree: cKDTree, model: Model, T_world_obj: np.ndarray, eyes: np.ndarray, s: Settings = SETTINGS,
             support_z: float | None = None) -> float:
    """Share of the model points the cameras at ``eyes`` (k, 3) should see (facing one of them, not
    grazing, clear of the support plane) with an observed point (``tree`` of the cloud) within
    ``2 * s.inlier_m``. A hypothesis explaining every observed point yet predicting surfaces
    nobody saw scores low. Occlusion is ignored: it lowers every hypothesis alike."""
    R, t = T_world_obj[:3, :3], T_world_obj[:3, 3]
    p = model.points @ R.T + t
    n = model.normals @ R.T
    eyes = np.asarray(eyes, dtype=float).reshape(-1, 3)
    facing = np.zeros(len(p), dtype=bool) if np.all(np.isfinite(eyes)) else np.ones(len(p), dtype=bool)
    for eye in eyes[np.all(np.isfinite(eyes), axis=1)]:
        ray = eye - p
        facing |= np.sum(n * ray, axis=1) > 0.3 * np.linalg.norm(ray, axis=1)
    if support_z is not None:
        facing &= p[:, 2] > support_z + s.plane_threshold_m + 0.003
    if not np.any(facing):
        return 0.0
    d, _ = tree.query(p[facing], distance_upper_bound=2 * s.inlier_m)
    return float(np.mean(np.isfinite(d)))


def refine(clouds: Clouds, model: Model, T_world_obj: np.ndarray, s: Settings = SETTINGS) -> tuple[np.ndarray, float]:
    """``(T_world_obj, score)`` refined by fine ICP on the merged cloud of several cameras, each
    given as ``(points (N, 3), eye (3,))`` so its normals face its own camera."""
    o3d = open3d()
    reg = o3d.pipelines.registration
    merged = _scene_cloud(clouds, s.voxel_m / 2)
    T = se3.inv(T_world_obj)
    for dist in (1.2 * s.voxel_m, 0.5 * s.voxel_m):
        r = reg.registration_icp(merged, model.pcd, dist, T, reg.TransformationEstimationPointToPlane(),
                                 reg.ICPConvergenceCriteria(max_iteration=40))
        T = np.asarray(r.transformation)
    T_world_obj = se3.inv(T)
    allpts = np.concatenate([c[0] for c in clouds])
    return T_world_obj, score(allpts, model, T_world_obj, s.inlier_m)


def _penetration(model: Model, T_world_obj: np.ndarray, support_z: float) -> float:
    z = model.points @ T_world_obj[2, :3] + T_world_obj[2, 3]
    return float(max(0.0, support_z - np.percentile(z, 1)))


def _rmse(points: np.ndarray, model: Model, T_world_obj: np.ndarray) -> float:
    local = (points - T_world_obj[:3, 3]) @ T_world_obj[:3, :3]
    d, _ = model.tree.query(local)
    return float(np.sqrt(np.mean(np.minimum(d, 0.01) ** 2)))

"""Model scanning by the robot (section 3.2.2): turn a held object before a camera, merge, mesh.

One scan: the robot holds the object at a grasp and turns its flange in ``steps`` steps of a full
turn about the flange z axis before one depth camera. Each view's points (the robot removed by
the self-filter) are taken back to the first pose with the *modelled* motion
``T_world_flange_k = T_world_flange_0 @ exp([S] theta_k)`` (S a body screw (omega, v) in the
flange frame). The robot does not turn about exactly the nominal axis (``axis_error_deg`` and
``axis_offset_m`` tilt and shift the true one, as an unmodelled wrist offset would), so S is
refined with BFGS minimising the summed distances between each view's bounding box and the
merged cloud's (both in the first pose's flange frame), when asked (``refine_axis``; off by default:
on the benchmark's objects and seeds the refined axis measured worse against the true mesh than the
nominal one, see docs/perception.md). Two scans with different grasps (the
second turned a quarter about the flange x axis) are registered to each other (FPFH + RANSAC,
ICP) to fill what the gripper hid, and :mod:`._mesh` turns the cloud into a smooth mesh.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.optimize import minimize

from tooluse.core import se3
from tooluse.core.sim import World

from . import _registration as R
from ._camera import DepthCamera, DepthNoise
from ._shapes import hidden

#: nominal turning axis in the flange frame: the flange z axis through the flange origin
S_NOMINAL = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])


@dataclass
class ScanResult:
    """The merged cloud (N, 3) in the first scan's flange frame, the mesh (a ``trimesh.Trimesh``,
    centred and aligned to its minimum bounding box), ``T_model_flange`` (4, 4) from that
    flange frame to the mesh's frame, and figures (``details``: axis refinement, point counts)."""

    cloud: np.ndarray
    mesh: Any
    T_model_flange: np.ndarray
    details: dict[str, float]


def screw_from_params(x: np.ndarray) -> np.ndarray:
    """Body screw (omega, v) from 4 parameters: the axis tilted by (x0, x1) rad about flange x, y
    and passing through the flange-frame point (x2, x3, 0) m."""
    omega = se3.so3_exp([x[0], x[1], 0.0]) @ np.array([0.0, 0.0, 1.0])
    q = np.array([x[2], x[3], 0.0])
    return np.concatenate([omega, -np.cross(omega, q)])


def merge(views: list[np.ndarray], thetas: np.ndarray, S: np.ndarray) -> list[np.ndarray]:
    """Each view (N_k, 3, in the first flange frame, the object turned by ``exp([S] theta_k)``)
    turned back: ``exp(-[S] theta_k) @ p``, so all land where the object was at the first step."""
    out = []
    for v, th in zip(views, thetas):
        T = se3.se3_exp(S, -th)
        out.append(v @ T[:3, :3].T + T[:3, 3])
    return out


def bbox_mismatch(x: np.ndarray, views: list[np.ndarray], thetas: np.ndarray) -> float:
    """The objective: summed distances between each merged view's axis-aligned box corners (min
    and max, robust 2/98 percentiles) and the whole merged cloud's."""
    moved = merge(views, thetas, screw_from_params(x))
    allp = np.concatenate(moved)
    lo, hi = np.percentile(allp, 2, axis=0), np.percentile(allp, 98, axis=0)
    return float(sum(np.linalg.norm(np.percentile(m, 2, axis=0) - lo) + np.linalg.norm(np.percentile(m, 98, axis=0) - hi)
                     for m in moved))


def scan_once(mesh: Any, robot: Any, T_flange_obj: np.ndarray, steps: int = 12, noise: DepthNoise | None = None,
              axis_error_deg: float = 1.5, axis_offset_m: float = 0.002, rng: np.random.Generator | None = None,
              refine_axis: bool = False, recorder: Any = None, label: str = "scan") -> tuple[np.ndarray, dict[str, float]]:
    """One scan with grasp ``T_flange_obj``: the merged cloud (N, 3) in the first flange frame and figures.
    ``recorder`` (a ``tooluse.core.recording.Recorder``): every view recorded (the arm turning the
    object, the camera, its colour image and the object's points it kept, 0.5 s a view, ``label``)."""
    rng = rng or np.random.default_rng(0)
    noise = noise or DepthNoise()
    tilt = rng.normal(size=2)
    tilt *= np.deg2rad(axis_error_deg) / np.linalg.norm(tilt)
    off = rng.normal(size=2)
    off *= axis_offset_m / np.linalg.norm(off)
    S_true = screw_from_params(np.concatenate([tilt, off]))
    thetas = np.arange(steps) * 2 * np.pi / steps
    views: list[np.ndarray] = []
    with World(kinematic=True) as world:
        arm = world.add_robot(robot)
        world.add_mesh("object", mesh, np.eye(4), mass=0.0)
        arm.attach_tool("object", T_flange_obj)
        T0 = arm.flange_pose()
        center = (T0 @ T_flange_obj)[:3, :3] @ mesh.bounding_box.centroid + (T0 @ T_flange_obj)[:3, 3]
        cam = DepthCamera("scan", tuple(center + [0.05, -0.42, 0.12]), tuple(center), width=320, height=240,
                          fov_deg=45.0)
        q = arm.joints()
        if recorder is not None:
            recorder.marker(f"{label}/camera", "camera", cam.T_world_cam, 0.05)
        for k, th in enumerate(thetas):
            ik = robot.ik_world(T0 @ se3.se3_exp(S_true, th), q)
            q = ik.q
            arm.set_joints(q)
            pts = cam.capture(world, noise, rng)
            with hidden(world, ["object"]):
                expected = cam.capture(world, DepthNoise(enabled=False), rng)
            pts = pts[np.linalg.norm(pts - center, axis=1) < 0.25]
            pts = R.largest_cluster(R.subtract(pts, expected, 0.008))
            views.append((pts - T0[:3, 3]) @ T0[:3, :3])  # in the first flange frame
            if recorder is not None:
                t = 0.5 * k
                recorder.sample(world, t, label, force=True)
                recorder.cloud(f"{label}/view", t, pts)
                recorder.image(f"{label}/camera", t, world.render(width=cam.width, height=cam.height, eye=cam.eye,
                                                                  target=cam.target, fov_deg=cam.fov_deg))
    views_k = views
    x0 = np.zeros(4)
    f0 = bbox_mismatch(x0, views_k, thetas)
    x = x0
    if refine_axis:
        res = minimize(bbox_mismatch, x0, args=(views_k, thetas), method="BFGS",
                       options={"eps": 1e-4, "gtol": 1e-6, "maxiter": 60})
        x = res.x if res.fun < f0 else x0
    cloud = np.concatenate(merge(views_k, thetas, screw_from_params(x)))
    axis_err = float(np.rad2deg(np.arccos(np.clip(screw_from_params(x)[:3] @ S_true[:3], -1, 1))))
    axis_err0 = float(np.rad2deg(np.arccos(np.clip(S_NOMINAL[:3] @ S_true[:3], -1, 1))))
    return cloud, {"objective_before_m": f0, "objective_after_m": bbox_mismatch(x, views_k, thetas),
                   "axis_error_before_deg": axis_err0, "axis_error_after_deg": axis_err, "points": float(len(cloud))}


def register_clouds(src: np.ndarray, tgt: np.ndarray, s: R.Settings = R.SETTINGS, seed: int = 0) -> np.ndarray:
    """``T_tgt_src`` (4, 4) aligning the all-round cloud ``src`` (N, 3) onto ``tgt`` (M, 3): the
    hypotheses and ICP of :func:`._registration.register` with ``tgt`` as the model."""
    from scipy.spatial import cKDTree

    o3d = R.open3d()
    around = np.full(3, np.nan)
    pc = R._scene_cloud([(tgt, around)], s.voxel_m / 2)
    down = pc.voxel_down_sample(s.voxel_m)
    pts = np.asarray(pc.points)
    model = R.Model(pts, np.asarray(pc.normals), pc, down, R._fpfh(down, s), cKDTree(pts), [])
    o3d.utility.random.seed(seed)
    T_src_tgt, _, _ = R.register([(src, around)], model, R.Settings(hypotheses=6), seed)
    return se3.inv(T_src_tgt)


def scan_object(mesh: Any, robot: Any, grasps: tuple[np.ndarray, np.ndarray] | None = None, steps: int = 12,
                seed: int = 0, noise: DepthNoise | None = None, refine_axis: bool = False, recorder: Any = None) -> ScanResult:
    """Two scans of ``mesh`` held by ``robot`` (a core ``Robot``) with two grasps, registered, meshed;
    ``recorder``: both scans recorded one after the other (see :func:`scan_once`)."""
    from ._mesh import mesh_from_cloud

    rng = np.random.default_rng(seed)
    if grasps is None:
        grasps = default_grasps(mesh)
    c1, d1 = scan_once(mesh, robot, grasps[0], steps, noise, rng=rng, refine_axis=refine_axis, recorder=recorder,
                       label="scan 1")
    if recorder is not None:
        recorder.new_phase()
    c2, d2 = scan_once(mesh, robot, grasps[1], steps, noise, rng=rng, refine_axis=refine_axis, recorder=recorder,
                       label="scan 2")
    T_1_2 = register_clouds(c2, c1, seed=seed)
    cloud = np.concatenate([c1, c2 @ T_1_2[:3, :3].T + T_1_2[:3, 3]])
    out, T_model_flange = mesh_from_cloud(cloud)
    details = {f"scan1_{k}": v for k, v in d1.items()} | {f"scan2_{k}": v for k, v in d2.items()}
    true_1_2 = grasps[0] @ se3.inv(grasps[1])
    dp, dr = se3.pose_distance(T_1_2, true_1_2)
    details |= {"registration_error_mm": dp * 1000, "registration_error_deg": float(np.rad2deg(dr))}
    return ScanResult(cloud, out, T_model_flange, details)


def default_grasps(mesh: Any, gap_m: float = 0.004) -> tuple[np.ndarray, np.ndarray]:
    """Two grasps ``T_flange_obj``: the object hanging below the flange (along flange +z), its
    bounding box centred on the axis ``gap_m`` below the flange face, and the same after a
    quarter turn about the flange x axis (a regrasp showing what the first hid)."""
    out = []
    for R0 in (np.eye(3), se3.so3_exp([np.pi / 2, 0.0, 0.0])):
        v = mesh.vertices @ R0.T
        lo, hi = v.min(axis=0), v.max(axis=0)
        out.append(se3.transform_from(R0, [-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, gap_m - lo[2]]))
    return out[0], out[1]

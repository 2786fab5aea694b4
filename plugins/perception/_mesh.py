"""A scanned cloud to a smooth triangle mesh (open3d), re-centred on its minimum bounding box.

The steps of section 3.2.2's MeshLab script, with open3d: an even resampling of the cloud to
``samples`` points (farthest-point sampling, which spaces points like Poisson-disk sampling),
normals pointing outwards, ball pivoting at radii of 1, 2 and 4 times the mean spacing, Taubin
smoothing, hole filling (open3d's tensor mesh ``fill_holes``), and the result moved to the frame
of its oriented minimum bounding box (trimesh's ``oriented_bounds``).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from tooluse.core.optional import open3d


def mesh_from_cloud(points: np.ndarray, samples: int = 5000, taubin_iterations: int = 10,
                    hole_size_m: float = 0.03) -> tuple[Any, np.ndarray]:
    """``(mesh, T_model_cloud)``: a ``trimesh.Trimesh`` in its bounding-box frame from a cloud
    (N, 3), and the transform taking the cloud's coordinates to the mesh's."""
    import trimesh

    o3d = open3d()
    pc = o3d.geometry.PointCloud()
    pc.points = o3d.utility.Vector3dVector(np.asarray(points, dtype=float))
    pc, _ = pc.remove_statistical_outlier(20, 2.5)
    if len(pc.points) > samples:
        pc = pc.farthest_point_down_sample(samples)
    pts = np.asarray(pc.points)
    spacing = float(np.mean(pc.compute_nearest_neighbor_distance()))
    pc.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=4 * spacing, max_nn=30))
    pc.orient_normals_consistent_tangent_plane(15)
    outward = np.sum((pts - pts.mean(axis=0)) * np.asarray(pc.normals), axis=1)
    if np.mean(outward > 0) < 0.5:
        pc.normals = o3d.utility.Vector3dVector(-np.asarray(pc.normals))
    radii = o3d.utility.DoubleVector([spacing, 2 * spacing, 4 * spacing])
    m = o3d.geometry.TriangleMesh.create_from_point_cloud_ball_pivoting(pc, radii)
    m.remove_duplicated_vertices()
    m.remove_degenerate_triangles()
    m = m.filter_smooth_taubin(number_of_iterations=taubin_iterations)
    tm = o3d.t.geometry.TriangleMesh.from_legacy(m).fill_holes(hole_size=hole_size_m).to_legacy()
    v = np.asarray(tm.vertices)
    lo, hi = pts.min(axis=0) - 0.01, pts.max(axis=0) + 0.01
    if not (np.all(np.isfinite(v)) and np.all(v >= lo) and np.all(v <= hi)):
        tm = m  # hole filling went wrong (stray or non-finite vertices): keep the mesh with its holes
    mesh = trimesh.Trimesh(np.asarray(tm.vertices), np.asarray(tm.triangles), process=True)
    mesh.fix_normals()
    T_model_cloud, _ = trimesh.bounds.oriented_bounds(mesh)
    mesh.apply_transform(T_model_cloud)
    return mesh, np.asarray(T_model_cloud)


def surface_distances_mm(a: Any, b: Any, n: int = 20000, seed: int = 0) -> tuple[float, float]:
    """``(Chamfer, Hausdorff)`` distances (mm) between two meshes in the same frame, from ``n``
    surface samples of each: Chamfer is the mean of the two mean nearest-neighbour distances,
    Hausdorff the larger of the two largest."""
    from scipy.spatial import cKDTree
    import trimesh

    pa, _ = trimesh.sample.sample_surface(a, n, seed=seed)
    pb, _ = trimesh.sample.sample_surface(b, n, seed=seed + 1)
    d_ab, _ = cKDTree(pb).query(pa)
    d_ba, _ = cKDTree(pa).query(pb)
    return float((d_ab.mean() + d_ba.mean()) / 2 * 1000), float(max(d_ab.max(), d_ba.max()) * 1000)


def chamfer_mm(a: Any, b: Any, n: int = 20000, seed: int = 0) -> float:
    """Chamfer distance (mm) between two meshes in the same frame (see :func:`surface_distances_mm`)."""
    return surface_distances_mm(a, b, n, seed)[0]

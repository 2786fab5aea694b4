"""Where a tool's cavity opens: the cue that tells a cup lying on its side from a standing one.

Shape alone cannot say which way a container-like substitute must face: a mug fits a scoop's box
about as well lying with its opening to the front as standing with it up, and only the first
can scoop. What can: the cavity itself. From points spread over the surface, rays are cast into
the half-space their outward normal faces; a point most of whose rays hit the object again lies
in a cavity (the inside of a cup, a scoop's floor), and the rays that escape from such points
leave through the opening. Their mean is the opening's direction (object frame); the share of
surface points in a cavity says whether there is a cavity at all.

Rays are cast as the segmentation casts its own (:func:`.segment.cast_rays`, open3d).

:func:`container` measures the inside of a container standing open side up (a bowl, a square box, a
mug; its mesh in the frame it stands in, z up): its floor, its rim and its inner wall all round, so a
task can put things on its floor and judge what is inside it by the container's own geometry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import trimesh

from ._geometry import sample
from .segment import about_normals, cast_rays


@dataclass(frozen=True)
class Cavity:
    """``share``: the share of the surface lying in a cavity (0..1); ``opening``: the unit mean
    direction in which rays leave the cavity (object frame), zero when there is none; ``openness``:
    the length of that mean before normalising (1: every escaping ray leaves the same way)."""

    share: float
    opening: np.ndarray
    openness: float

    def rotated(self, R: np.ndarray) -> np.ndarray:
        """The opening direction after the rotation ``R`` (3, 3)."""
        return np.asarray(R, dtype=float) @ self.opening


def _hemisphere(n: int) -> np.ndarray:
    """``n`` unit directions over the half-sphere about +z, cosine-spread (a golden spiral)."""
    i = np.arange(n) + 0.5
    z = np.sqrt(1 - i / n)  # cosine-weighted: as many rays per unit of projected area
    phi = i * np.pi * (3 - np.sqrt(5))
    r = np.sqrt(1 - z * z)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


def cavity(mesh: trimesh.Trimesh, points: int = 500, rays: int = 32, enclosed: float = 0.5, seed: int = 0) -> Cavity:
    """The :class:`Cavity` of ``mesh`` (see the module docstring): ``points`` surface points,
    ``rays`` rays each; a point is in a cavity when at least ``enclosed`` of its rays hit."""
    pts, faces = sample(mesh, points, seed)
    n = mesh.face_normals[faces]
    dirs = about_normals(_hemisphere(rays), n)
    eps = 1e-4 * float(np.max(mesh.extents))
    origins = np.repeat((pts + n * eps)[:, None], rays, axis=1)
    ans = cast_rays(mesh, origins, dirs)
    hit = np.isfinite(ans["t_hit"].numpy().reshape(len(pts), rays))
    frac = hit.mean(axis=1)
    inside = (frac >= enclosed) & (frac < 1.0)  # every ray hitting: a face inside the solid
    if not inside.any():
        return Cavity(0.0, np.zeros(3), 0.0)
    esc = np.where(~hit[inside][:, :, None], dirs[inside], 0.0).sum(axis=(0, 1))
    count = max(int((~hit[inside]).sum()), 1)
    mean = esc / count
    norm = float(np.linalg.norm(mean))
    return Cavity(float(inside.mean()), mean / norm if norm > 1e-9 else np.zeros(3), norm)


#: directions (about the vertical) and heights (shares of floor to rim) at which :func:`container`
#: measures the inner wall
WALL_RAYS, WALL_LEVELS = 72, (0.05, 0.25, 0.5, 0.75, 0.95)


@dataclass(frozen=True)
class Container:
    """The inside of a container standing open side up, in its mesh's frame (z up): ``centre`` (2,),
    the x-y of its vertical axis; ``floor`` and ``rim`` (m), the heights of its floor's top and of
    its highest point; ``radii`` (L, K), the inner wall's distance from the axis at the heights
    ``levels`` (L,) and the angles ``2 pi k / K`` (0 where a ray leaves without meeting a wall)."""

    centre: np.ndarray
    floor: float
    rim: float
    levels: np.ndarray
    radii: np.ndarray

    def wall_radius(self, angle: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The inner wall's distance (m) from the axis at ``angle`` (rad, about the vertical from +x)
        and height ``z`` (m): linear between the measured directions, the nearer of the two measured
        heights about ``z`` (the lowest below them, the highest above) taken where the wall comes
        closer (a faceted or bumpy wall: never wider than measured)."""
        angle, z = np.broadcast_arrays(np.asarray(angle, dtype=float), np.asarray(z, dtype=float))
        L, K = self.radii.shape
        grid = np.arange(K + 1) * 2 * np.pi / K
        at = np.array([np.interp(np.mod(angle, 2 * np.pi), grid, np.r_[r, r[:1]]) for r in self.radii])  # (L, ...)
        hi = np.clip(np.searchsorted(self.levels, z), 0, L - 1)
        lo = np.clip(hi - 1, 0, L - 1)
        pick = np.take_along_axis
        return np.minimum(pick(at, lo[None], 0)[0], pick(at, hi[None], 0)[0])

    def inside(self, P: np.ndarray, below_floor_m: float = 0.0) -> np.ndarray:
        """Whether points ``P`` (N, 3; this frame) are inside: closer to the axis than the inner wall
        at their height, below the rim, and above the floor less ``below_floor_m``."""
        P = np.asarray(P, dtype=float).reshape(-1, 3)
        d = P[:, :2] - self.centre
        r, a = np.hypot(d[:, 0], d[:, 1]), np.arctan2(d[:, 1], d[:, 0])
        return (r < self.wall_radius(a, P[:, 2])) & (P[:, 2] < self.rim) & (P[:, 2] > self.floor - below_floor_m)

    @property
    def has_inside(self) -> bool:
        """Whether a floor was found below the rim and the wall met all round at every measured height."""
        return bool(self.rim - self.floor > 1e-3 and np.all(self.radii > 0.0))

    def inner_radius(self) -> float:
        """The size of the inside just above the floor (m): the radius of the circle with the area of its
        cross-section at the lowest measured height, ``sqrt(mean(r**2))`` over the evenly spread directions
        (a round bowl's inner radius; 1.128 times a square box's half side; 0 without an inside)."""
        return float(np.sqrt(np.mean(self.radii[0] ** 2))) if self.has_inside else 0.0

    @classmethod
    def cylinder(cls, radius: float, floor: float, rim: float) -> "Container":
        """A round container of inner ``radius`` about the frame's z axis (a task's own bowl)."""
        return cls(np.zeros(2), float(floor), float(rim), np.array([float(floor), float(rim)]),
                   np.full((2, WALL_RAYS), float(radius)))


def _wall(mesh: trimesh.Trimesh, c: np.ndarray, z: float) -> tuple[np.ndarray, np.ndarray]:
    """Distances (:data:`WALL_RAYS`,) to the first wall met by horizontal rays from ``(c, z)`` (inf
    where none), and the points met. Each direction casts three rays, 0.25 degrees apart, and keeps the
    nearest hit: a ray along the seam of two convex parts (V-HACD's walls meet on the axes) slips
    between them."""
    from .segment import cast_rays

    a = 2 * np.pi * np.arange(WALL_RAYS) / WALL_RAYS
    spread = np.deg2rad(np.array([0.0, 0.25, -0.25]))
    aa = (a[:, None] + spread[None]).reshape(-1)
    dirs = np.stack([np.cos(aa), np.sin(aa), np.zeros_like(aa)], axis=1)
    origin = np.repeat(np.r_[c, z][None], len(aa), axis=0)
    t = cast_rays(mesh, origin, dirs)["t_hit"].numpy().astype(float).reshape(WALL_RAYS, len(spread)).min(axis=1)
    u = np.stack([np.cos(a), np.sin(a), np.zeros_like(a)], axis=1)
    return t, origin[:: len(spread)] + u * np.where(np.isfinite(t), t, 0.0)[:, None]


def container(mesh: trimesh.Trimesh) -> Container:
    """The :class:`Container` of ``mesh`` standing open side up (its frame z up): from above the rim
    at its centre of mass, a ray down finds the floor; horizontal rays at five heights between floor
    and rim (:data:`WALL_LEVELS`) find the inner wall all round, the axis being moved (six times) to the middle of what the rays
    met at mid-height (a mug's handle pulls its centre of mass off the axis). A mesh whose floor the
    ray does not meet (no cavity there) has no inside: every radius 0."""
    from .segment import cast_rays

    lo, hi = np.asarray(mesh.bounds, dtype=float)
    com = np.asarray(mesh.center_mass if mesh.is_volume else mesh.convex_hull.center_mass, dtype=float)
    c, rim = com[:2].copy(), float(hi[2])

    def floor_at(c: np.ndarray) -> float:
        t = float(cast_rays(mesh, np.r_[c, rim + 0.01][None], np.array([[0.0, 0.0, -1.0]]))["t_hit"].numpy()[0])
        return rim + 0.01 - t if np.isfinite(t) else np.inf

    floor = floor_at(c)
    if not np.isfinite(floor) or floor >= rim - 1e-3:
        return Container(c, float(lo[2]), rim, np.array([lo[2], rim]), np.zeros((2, WALL_RAYS)))
    for _ in range(6):
        t, hits = _wall(mesh, c, (floor + rim) / 2)
        if not np.isfinite(t).all():
            break
        c = hits[:, :2].mean(axis=0)
        floor = floor_at(c)
        if not np.isfinite(floor):
            return Container(c, float(lo[2]), rim, np.array([lo[2], rim]), np.zeros((2, WALL_RAYS)))
    levels = floor + np.asarray(WALL_LEVELS) * (rim - floor)
    radii = np.array([np.where(np.isfinite(t), t, 0.0) for t, _ in (_wall(mesh, c, z) for z in levels)])
    return Container(c, float(floor), rim, levels, radii)


__all__ = ["Cavity", "Container", "WALL_LEVELS", "WALL_RAYS", "cavity", "container"]

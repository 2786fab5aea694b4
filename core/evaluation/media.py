"""Trial media: a strip of four frames of a trial (approach, contact, middle, end) with the goal drawn.

The frames are taken while the trial runs (:func:`strip_moments` says after which waypoints); the
goal is drawn over each: the task's ``goal_geometry(config)`` (:func:`goal_shapes`): the manipulandum's
goal pose when it differs from its start (push: the target pose, its outline and axes projected) and
the task's lines (the intended cut line, the target R ...).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from ..documents import TaskConfig

#: the four moments of a strip, in order
MOMENTS = ("approach", "contact", "middle", "end")


def strip_moments(labels: list[str]) -> dict[int, str]:
    """Waypoint index -> moment for the labels of a trial's waypoints: *approach* the middle of the
    preparation (or the first waypoint), *contact* the first contact waypoint (or the first
    functional one), *middle* the middle of the functional part; *end* is taken after settling
    (not a waypoint, so not in the map)."""
    n = len(labels)
    prep = [i for i, lb in enumerate(labels) if lb == "preparation"]
    func = [i for i, lb in enumerate(labels) if lb == "functional"]
    cont = [i for i, lb in enumerate(labels) if lb == "contact"] or func[:1]
    out: dict[int, str] = {}
    out[prep[len(prep) // 2] if prep else 0] = "approach"
    if cont:
        out.setdefault(cont[0], "contact")
    mid = func[len(func) // 2] if func else n // 2
    out.setdefault(mid, "middle")
    return out


def camera_matrices(client: Any, cam: dict[str, Any]) -> tuple[np.ndarray, np.ndarray, int, int]:
    """``(view, projection, width, height)`` of a :meth:`~tooluse.core.sim.World.render` camera
    (OpenGL column-major matrices as (4, 4) arrays acting on column vectors)."""
    w, h = int(cam.get("width", 320)), int(cam.get("height", 240))
    view = client.computeViewMatrix(list(cam.get("eye", (1.4, -0.9, 0.9))), list(cam.get("target", (0.45, 0, 0.05))), [0, 0, 1])
    proj = client.computeProjectionMatrixFOV(float(cam.get("fov_deg", 50.0)), w / h, 0.05, 10.0)
    return np.asarray(view).reshape(4, 4).T, np.asarray(proj).reshape(4, 4).T, w, h


def project(points: np.ndarray, view: np.ndarray, proj: np.ndarray, width: int, height: int) -> np.ndarray:
    """World points (N, 3) to pixel coordinates (N, 2) (x right, y down); NaN behind the camera."""
    pts = np.c_[np.asarray(points, dtype=float).reshape(-1, 3), np.ones(len(points))]
    clip = (proj @ view @ pts.T).T
    with np.errstate(divide="ignore", invalid="ignore"):
        ndc = clip[:, :3] / clip[:, 3:4]
    px = np.c_[(ndc[:, 0] + 1) / 2 * width, (1 - ndc[:, 1]) / 2 * height]
    px[clip[:, 3] <= 0] = np.nan
    return px


def goal_shapes(task: Any, config: TaskConfig) -> list[Any]:
    """The task's goal in world coordinates: its ``goal_geometry(config)``
    (:class:`~tooluse.core.interfaces.GoalShape` list; default
    :func:`~tooluse.core.taskkit.default_goal_geometry`) and, for older plugins, the polylines of its
    ``goal_lines(config)`` as lines."""
    from ..interfaces import GoalShape
    from ..taskkit import default_goal_geometry

    own = getattr(task, "goal_geometry", None)
    shapes = list(own(config) or []) if callable(own) else default_goal_geometry(config)
    legacy = getattr(task, "goal_lines", None)
    if callable(legacy):
        shapes += [GoalShape("line", f"line {i}", points=ln) for i, ln in enumerate(legacy(config) or [])]
    return shapes


def goal_polylines(task: Any, config: TaskConfig, size_m: float | None = None) -> list[tuple[np.ndarray, tuple[int, int, int]]]:
    """What to draw as the goal: ``[(points (N, 3), RGB colour)]`` in the world frame, from
    :func:`goal_shapes`: a goal pose's outline (yellow) and its x (red) and y (green) axes (``size_m``,
    default the shape's), lines, regions (closed) and points (small crosses) in magenta."""
    out: list[tuple[np.ndarray, tuple[int, int, int]]] = []
    for g in goal_shapes(task, config):
        if g.pose is not None:
            T, s = g.pose, (size_m if size_m is not None else g.size_m)
            if g.points is not None:
                out.append((g.points, (255, 200, 0)))
            out.append((np.array([T[:3, 3], T[:3, 3] + s * T[:3, 0]]), (230, 30, 30)))
            out.append((np.array([T[:3, 3], T[:3, 3] + s * T[:3, 1]]), (30, 180, 30)))
        elif g.kind == "points":
            for q in g.points:
                out.append((np.array([q - [0.004, 0, 0], q + [0.004, 0, 0]]), (220, 0, 220)))
                out.append((np.array([q - [0, 0.004, 0], q + [0, 0.004, 0]]), (220, 0, 220)))
        else:
            pts = np.vstack([g.points, g.points[:1]]) if g.kind == "region" else g.points
            out.append((pts, (220, 0, 220)))
    return out


def draw_goal(image: np.ndarray, lines: list[tuple[np.ndarray, tuple[int, int, int]]], client: Any,
              cam: dict[str, Any]) -> np.ndarray:
    """``image`` (H, W, 3) uint8 with the goal ``lines`` projected and drawn over it."""
    from PIL import Image, ImageDraw

    view, proj, w, h = camera_matrices(client, cam)
    im = Image.fromarray(np.asarray(image, dtype=np.uint8))
    d = ImageDraw.Draw(im)
    for pts, colour in lines:
        px = project(pts, view, proj, w, h)
        ok = ~np.isnan(px).any(axis=1)
        seq = [tuple(map(float, q)) for q in px[ok]]
        if len(seq) >= 2:
            d.line(seq, fill=colour, width=2)
    return np.asarray(im)


def write_strip(frames: dict[str, np.ndarray], path: str | Path, title: str = "") -> Path:
    """The frames (moment -> (H, W, 3)) side by side in :data:`MOMENTS` order, each labelled, as a PNG."""
    from PIL import Image, ImageDraw

    got = [(m, frames[m]) for m in MOMENTS if m in frames]
    h = max(f.shape[0] for _, f in got)
    w = sum(f.shape[1] for _, f in got)
    top = 14 if title else 0
    im = Image.new("RGB", (w, h + top), "white")
    d = ImageDraw.Draw(im)
    x = 0
    for m, f in got:
        im.paste(Image.fromarray(np.asarray(f, dtype=np.uint8)), (x, top))
        d.text((x + 4, top + 2), m, fill=(0, 0, 0))
        x += f.shape[1]
    if title:
        d.text((4, 1), title, fill=(0, 0, 0))
    out = Path(path)
    im.save(out)
    return out


__all__ = ["MOMENTS", "camera_matrices", "draw_goal", "goal_polylines", "goal_shapes", "project", "strip_moments", "write_strip"]

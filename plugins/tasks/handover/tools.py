"""The objects of the handover study: the built-in novel tools and the xylophone.

Both tools are new to the robot: no demonstration uses them. Their frames are their own (origin at
the handle's end, x along the tool towards the working end), unlike any task plugin's source tool,
so nothing downstream may assume a shared frame.

* ``spoon``: a flat 13 cm handle, a neck and a shallow 5 x 3.6 cm bowl 9 mm deep; 19 cm long. The bowl
  is a shell 1.5 mm thick, open at the top (:func:`spoon_bowl`), as a table spoon is stamped from sheet;
  its convex parts are built with it (:func:`spoon_parts`), its mass is the parts' volume in stainless steel.
* ``screwdriver``: a 10 cm handle (3 cm thick), a 9 cm shaft and a 7 mm flat blade; 20 cm long.
  Bigger than the screw task's slotted screwdriver, and lying along x instead of z.
* the xylophone (a manipulandum for level III): a 30 x 12 cm frame with eight bars across it.
  :func:`xylophone_pose` places it flat on the table or standing on its long side facing the
  receiver; :data:`T_XYLO_BAR` is the struck bar's top centre, z out of the bar.

A tool also carries what a typical handover system would know of it (the baseline): which end
of its primary axis is the conventional handle (``handle_sign``: -1 for the -x end).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import trimesh

from tooluse.core import se3
from tooluse.core.errors import DocumentError

__all__ = ["HandoverTool", "BUILTIN_TOOLS", "load_tool", "spoon_mesh", "spoon_bowl", "spoon_bowl_parts", "spoon_parts",
           "spoon_mass_kg", "STAINLESS_DENSITY", "screwdriver_mesh", "xylophone_mesh",
           "xylophone_pose", "T_XYLO_BAR", "XYLO_ORIENTATIONS"]


class ToolError(DocumentError):
    """A tool name or mesh file the handover cannot use."""


@dataclass(frozen=True)
class HandoverTool:
    """A tool to hand over: its mesh in its own frame (metres), a name, and the baseline's knowledge:
    ``handle_sign`` (+1 / -1) is the end of the primary axis holding the conventional handle, as a
    handover dataset would record it; None when unknown (a mesh file: the baseline then guesses)."""

    name: str
    mesh: trimesh.Trimesh
    handle_sign: int | None = None
    rgba: tuple[float, float, float, float] = (0.85, 0.55, 0.2, 1.0)
    #: convex pieces of the tool in its frame, for physics (None: the mesh's connected pieces, each
    #: taken as its hull); ``mass_kg``: None for the task's default mass
    parts: tuple[trimesh.Trimesh, ...] | None = None
    mass_kg: float | None = None

    def convex_parts(self) -> list[trimesh.Trimesh]:
        """The convex pieces physics simulates (copies), in the tool's frame."""
        if self.parts is not None:
            return [m.copy() for m in self.parts]
        return list(self.mesh.split(only_watertight=False))


def _cyl_x(radius: float, x0: float, x1: float, sections: int = 24) -> trimesh.Trimesh:
    """A cylinder along x from ``x0`` to ``x1``."""
    m = trimesh.creation.cylinder(radius=radius, height=x1 - x0, sections=sections)
    m.apply_transform(se3.transform_from(se3.so3_exp([0.0, np.pi / 2, 0.0]), [(x0 + x1) / 2, 0.0, 0.0]))
    return m


def _box(extents: tuple[float, float, float], centre: tuple[float, float, float]) -> trimesh.Trimesh:
    m = trimesh.creation.box(extents)
    m.apply_translation(centre)
    return m


#: the spoon's bowl (m): outer semi-axes along x, y (half the bowl's length and width) and its depth
#: below the rim; its centre (the rim plane's centre, at the handle's mid-plane) and the sheet's thickness
SPOON_BOWL = (0.025, 0.018, 0.009)
SPOON_BOWL_CENTRE = (0.165, 0.0, 0.0)
SPOON_SHEET_M = 0.0015
#: stainless steel (AISI 304, 18/8, the datasheet's 7.9 g/cm3), kg/m3
STAINLESS_DENSITY = 7900.0


def _bowl_grid(n_theta: int, n_phi: int, inner: bool) -> np.ndarray:
    """Points (n_phi + 1, n_theta, 3) of the bowl's outer (or inner) half-ellipsoid, spoon frame: row 0
    at the bottom (phi = 0), the last at the rim (phi = pi / 2); theta about z."""
    a, b, c = (np.array(SPOON_BOWL) - (SPOON_SHEET_M if inner else 0.0))
    phi = np.linspace(0.0, np.pi / 2, n_phi + 1)[:, None]
    th = np.linspace(0.0, 2 * np.pi, n_theta, endpoint=False)[None, :]
    pts = np.stack([a * np.sin(phi) * np.cos(th), b * np.sin(phi) * np.sin(th), -c * np.cos(phi) + 0 * th], axis=-1)
    return pts + np.array(SPOON_BOWL_CENTRE)


def spoon_bowl(n_theta: int = 48, n_phi: int = 12) -> trimesh.Trimesh:
    """The bowl's surface (watertight): the outer and inner half-ellipsoids (:data:`SPOON_BOWL`, the inner one
    :data:`SPOON_SHEET_M` smaller on each axis) joined by the rim, open at the top."""
    out, inn = _bowl_grid(n_theta, n_phi, False), _bowl_grid(n_theta, n_phi, True)
    m = n_phi + 1
    verts = np.vstack([out.reshape(-1, 3), inn.reshape(-1, 3)])
    o = lambda i, j: i * n_theta + j % n_theta            # noqa: E731
    q = lambda i, j: m * n_theta + i * n_theta + j % n_theta  # noqa: E731
    faces = []
    for i in range(n_phi):
        for j in range(n_theta):
            faces += [[o(i, j), o(i + 1, j + 1), o(i + 1, j)], [o(i, j), o(i, j + 1), o(i + 1, j + 1)]]   # outward: down
            faces += [[q(i, j), q(i + 1, j), q(i + 1, j + 1)], [q(i, j), q(i + 1, j + 1), q(i, j + 1)]]   # inward: up
    for j in range(n_theta):   # the rim, between the last rows
        faces += [[o(n_phi, j), o(n_phi, j + 1), q(n_phi, j + 1)], [o(n_phi, j), q(n_phi, j + 1), q(n_phi, j)]]
    mesh = trimesh.Trimesh(verts, np.array(faces), process=True)   # merges the poles' points
    mesh.update_faces(mesh.nondegenerate_faces())
    mesh.remove_unreferenced_vertices()
    trimesh.repair.fix_normals(mesh)
    return mesh


def spoon_bowl_parts(n_theta: int = 24, n_phi: int = 6) -> list[trimesh.Trimesh]:
    """The bowl cut into convex pieces by construction: each is the hull of one patch of the outer
    half-ellipsoid and the patch of the inner one behind it (a curved tile of the sheet, up to 1.5 mm
    thick; chords inside the outer surface by at most the patch's sagitta, about 0.4 mm)."""
    out, inn = _bowl_grid(n_theta, n_phi, False), _bowl_grid(n_theta, n_phi, True)
    parts = []
    for i in range(n_phi):
        for j in range(n_theta):
            idx = [(i, j), (i, (j + 1) % n_theta), (i + 1, j), (i + 1, (j + 1) % n_theta)]
            pts = np.array([g[k] for g in (out, inn) for k in idx])
            parts.append(trimesh.Trimesh(pts).convex_hull)
    return parts


def _spoon_handle() -> list[trimesh.Trimesh]:
    return [_box((0.13, 0.014, 0.005), (0.065, 0.0, 0.0)), _box((0.02, 0.008, 0.004), (0.14, 0.0, 0.0))]


def spoon_mesh() -> trimesh.Trimesh:
    """The spoon (see the module docstring): handle along +x from the origin, bowl at the far end; the
    handle, the neck and the bowl's shell (:func:`spoon_bowl`) as three pieces."""
    return trimesh.util.concatenate(_spoon_handle() + [spoon_bowl()])


def spoon_parts() -> list[trimesh.Trimesh]:
    """The spoon's convex pieces for physics: the handle, the neck and the bowl's tiles
    (:func:`spoon_bowl_parts`)."""
    return _spoon_handle() + spoon_bowl_parts()


def spoon_mass_kg() -> float:
    """The spoon's mass: its pieces' volume (the neck's few mm3 inside the bowl counted twice) in
    :data:`STAINLESS_DENSITY`."""
    return float(sum(m.volume for m in spoon_parts()) * STAINLESS_DENSITY)


def spoon() -> HandoverTool:
    """The built-in spoon with its convex parts and its steel mass."""
    return HandoverTool("spoon", spoon_mesh(), handle_sign=-1, rgba=(0.75, 0.75, 0.8, 1.0),
                        parts=tuple(spoon_parts()), mass_kg=spoon_mass_kg())


def screwdriver_mesh() -> trimesh.Trimesh:
    """The screwdriver (see the module docstring): handle from the origin along +x, blade at the end."""
    handle = _cyl_x(0.015, 0.0, 0.10)
    collar = _cyl_x(0.008, 0.10, 0.11)
    shaft = _cyl_x(0.0035, 0.11, 0.195)
    blade = _box((0.008, 0.0055, 0.001), (0.199, 0.0, 0.0))   # ISO 2380-1: 1.0 x 5.5 mm
    return trimesh.util.concatenate([handle, collar, shaft, blade])


BUILTIN_TOOLS = {
    "spoon": spoon,
    "screwdriver": lambda: HandoverTool("screwdriver", screwdriver_mesh(), handle_sign=-1, rgba=(0.9, 0.2, 0.15, 1.0)),
}

#: bar lengths (m) of the xylophone, longest first, and its frame
XYLO_BARS_M = (0.110, 0.104, 0.098, 0.092, 0.086, 0.080, 0.074, 0.068)
XYLO_FRAME = (0.30, 0.12, 0.025)
XYLO_BAR = (0.028, 0.012)  # width (along the frame's x), thickness
XYLO_STRUCK = 3
#: the struck bar's top centre in the xylophone frame (frame origin: bottom centre), z out of the bar
T_XYLO_BAR = se3.transform_from(p=[-XYLO_FRAME[0] / 2 + 0.03 + XYLO_STRUCK * 0.034, 0.0, XYLO_FRAME[2] + XYLO_BAR[1]])
#: the two orientations of level III
XYLO_ORIENTATIONS = ("flat", "upright")


def xylophone_mesh() -> trimesh.Trimesh:
    """Frame and bars; origin at the bottom centre, x along the frame, bars across it (along y)."""
    parts = [_box(XYLO_FRAME, (0.0, 0.0, XYLO_FRAME[2] / 2))]
    for i, length in enumerate(XYLO_BARS_M):
        x = -XYLO_FRAME[0] / 2 + 0.03 + i * 0.034
        parts.append(_box((XYLO_BAR[0], length, XYLO_BAR[1]), (x, 0.0, XYLO_FRAME[2] + XYLO_BAR[1] / 2)))
    return trimesh.util.concatenate(parts)


def xylophone_pose(orientation: str, xy: tuple[float, float] = (0.55, -0.25)) -> np.ndarray:
    """``T_world_xylophone``: ``flat`` on the table (bars up), or ``upright`` on its long side with
    the bars facing +x (the receiver); frame along world y in both."""
    R_flat = se3.so3_exp([0.0, 0.0, np.pi / 2])
    if orientation == "flat":
        return se3.transform_from(R_flat, [xy[0], xy[1], 0.0])
    if orientation == "upright":
        # turn about the frame's x axis (world y after the yaw) so that its z points to +x;
        # the frame is then XYLO_FRAME[1] / 2 high above the table at its centre
        R = se3.so3_exp([0.0, np.pi / 2, 0.0]) @ R_flat
        return se3.transform_from(R, [xy[0], xy[1], XYLO_FRAME[1] / 2])
    raise ToolError(f"xylophone orientation: expected one of {', '.join(XYLO_ORIENTATIONS)}, got {orientation!r}")


def load_tool(name_or_path: str | Path) -> HandoverTool:
    """A built-in tool by name (``spoon``, ``screwdriver``) or a mesh file trimesh can read
    (metres, its own frame); :class:`ToolError` with a one-line reason otherwise."""
    key = str(name_or_path)
    if key in BUILTIN_TOOLS:
        return BUILTIN_TOOLS[key]()
    path = Path(key)
    if not path.suffix:
        raise ToolError(f"unknown tool {key!r}: expected one of {', '.join(sorted(BUILTIN_TOOLS))} or a mesh file")
    if not path.is_file():
        raise ToolError("tool mesh file not found", file=key)
    try:
        mesh: Any = trimesh.load(str(path), force="mesh")
    except Exception as exc:  # trimesh raises many kinds for bad files
        raise ToolError(f"cannot read the tool mesh: {type(exc).__name__}: {exc}", file=key) from None
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ToolError("the tool mesh has no faces", file=key)
    if not np.all(np.isfinite(mesh.vertices)):
        raise ToolError("the tool mesh has non-finite vertices", file=key)
    ext = float(np.max(mesh.extents))
    if not 0.01 <= ext <= 2.0:
        raise ToolError(f"the tool mesh is {ext:.3g} m long; expected a hand tool of 1 cm to 2 m (metres?)", file=key)
    return HandoverTool(path.stem or "tool", mesh, handle_sign=None)

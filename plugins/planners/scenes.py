"""The eight kitchen scenes of section 4.3, laid out for a robot.

Every scene is written in *scene units* (metres for the Kuka iiwa) around a centre on the table and
scaled for the robot by its :class:`Layout`: the youBot's reach is a third of the iiwa's, so its
scenes are the same scenes at a third of the size. The table top is the plane z = 0; movable things
rest :data:`GAP_M` above it so that resting is not a collision. Regions are rectangles on the table
(the sink and the stove are drawn, not collided with).

Things: the celery (green) and the radish (cyan) are blocks; the L-tool pulls with its hook, the
T-tool pushes with its cross bar; the tunnel (orange) and the container (yellow) are immovable.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tooluse.core import se3

SCENES = ("unconstrained", "unconstrained-tool", "constrained1", "constrained1-tool",
          "constrained2", "constrained2-tool", "infeasible", "infeasible-tool")
GAP_M = 0.002
BLOCK = 0.02  # block half size (scene units)


@dataclass(frozen=True)
class Layout:
    """Where a robot's scenes go: ``centre`` (x, y) of the scene in the world, ``scale`` of scene
    units, and the gripper length ``grip_m`` (flange to the grasped point, metres)."""

    robot: str
    centre: tuple[float, float]
    scale: float
    grip_m: float


LAYOUTS = {
    "iiwa": Layout("iiwa", (0.62, 0.0), 1.0, 0.07),
    "youbot": Layout("youbot", (0.415, 0.0), 0.33, 0.045),
}


@dataclass
class Thing:
    """A rigid body made of boxes: ``parts`` are (half extents, centre) in its frame (metres).

    ``T_world`` is its pose; ``T_thing_grasp`` the frame a gripper grasps (movable things only).
    """

    name: str
    parts: list[tuple[tuple[float, float, float], tuple[float, float, float]]]
    T_world: np.ndarray
    movable: bool
    rgba: tuple[float, float, float, float]
    kind: str = "block"  # block, ltool, ttool, static
    T_thing_grasp: np.ndarray = field(default_factory=lambda: np.eye(4))
    #: height of its frame above the surface it rests on (None: as it was put in the scene, on the table)
    rest_h: float | None = None
    #: ``boxes`` (its parts) or ``cylinder`` (one part, the cylinder's bounding box: radius x, half height z)
    shape: str = "boxes"
    #: where a tool pushing this (non-block) thing touches it across the motion: the point (0, y) of
    #: its frame (the original's L-tool is pushed off its own axis, so that the push tool's head fits
    #: inside the tunnel); 0 touches it on its frame's line
    push_y: float = 0.0
    #: a tool the grasp stream grasps at other points of its handle too: offsets along the thing's x
    #: from ``T_thing_grasp``, one drawn per grasp (empty: at ``T_thing_grasp`` only)
    grasp_shifts: tuple[float, ...] = ()


@dataclass(frozen=True)
class Region:
    """An axis-aligned rectangle on the table, world frame: ``lo`` and ``hi`` corners (x, y),
    optionally cut to the ring ``r_lo <= |(x, y)| < r_hi`` around the robot's base (the original
    layout's reachable floor and the floor beyond it). ``z`` is the height of its surface (a sink
    or stove top), ``probe`` the point (x, y) at which the robot's reach of it is tested (the
    rectangle's centre when None)."""

    name: str
    lo: tuple[float, float]
    hi: tuple[float, float]
    rgba: tuple[float, float, float, float] | None = None
    r_lo: float = 0.0
    r_hi: float = float("inf")
    z: float = 0.0
    probe: tuple[float, float] | None = None

    def contains(self, p: np.ndarray, margin: float = 0.0) -> bool:
        """True when the point's (x, y) lies inside, shrunk by ``margin`` on every side."""
        r = float(np.hypot(p[0], p[1]))
        return bool(self.lo[0] + margin <= p[0] <= self.hi[0] - margin and self.lo[1] + margin <= p[1] <= self.hi[1] - margin
                    and self.r_lo + margin <= r < self.r_hi - margin)

    def inside(self, P: np.ndarray) -> np.ndarray:
        """:meth:`contains` (no margin) for points ``P`` (N, 2 or more)."""
        ok = (self.lo[0] <= P[:, 0]) & (P[:, 0] <= self.hi[0]) & (self.lo[1] <= P[:, 1]) & (P[:, 1] <= self.hi[1])
        if self.r_lo > 0.0 or np.isfinite(self.r_hi):
            r = np.hypot(P[:, 0], P[:, 1])
            ok &= (self.r_lo <= r) & (r < self.r_hi)
        return ok

    @property
    def probe_xy(self) -> tuple[float, float]:
        """Where the robot's reach of the region is tested."""
        return self.probe if self.probe is not None else ((self.lo[0] + self.hi[0]) / 2, (self.lo[1] + self.hi[1]) / 2)


@dataclass
class Scene:
    """A scene: things, regions (in priority order for naming where a thing is), the goal object."""

    name: str
    layout: Layout
    things: dict[str, Thing]
    regions: list[Region]
    goal_object: str = "celery"
    #: ``compact`` (everything in front of the arm, placements on a grid) or ``original`` (see
    #: :mod:`.original`: the published TAAMP scenes, placements sampled, the arm returning home)
    layout_kind: str = "compact"
    #: the goal also asks the arm to end at its home configuration
    return_home: bool = False
    #: ``grid`` (2 cm x 30 degrees over the region) or ``sampled`` (uniform, seeded)
    placements: str = "grid"
    #: the floor: (half x, half y) and centre (x, y); None builds the compact table from the layout
    floor: tuple[tuple[float, float], tuple[float, float]] | None = None
    #: half size (scene units) of the block the push and pull skills' contacts are learned for
    tool_block: float = BLOCK
    #: its half height (None: ``tool_block``, a cube); a tool pushing a thing that is not a block
    #: touches a virtual block of this size resting on the floor
    tool_block_h: float | None = None
    #: per tool action (``push``, ``pull``) the contact (block position in the tool frame, metres)
    #: of this scene's tools, when they are not the project's T and L (None: theirs)
    contacts: dict[str, tuple[float, float, float]] | None = None

    def region_of(self, p: np.ndarray) -> str | None:
        """The first region containing point ``p`` (x, y), or None."""
        for r in self.regions:
            if r.contains(p):
                return r.name
        return None

    def in_region(self, P: np.ndarray, target: str) -> np.ndarray:
        """For points ``P`` (N, 2 or 3): True where :meth:`region_of` would name ``target``."""
        P = np.asarray(P, dtype=float).reshape(-1, P.shape[-1])
        free = np.ones(len(P), dtype=bool)
        for r in self.regions:
            inside = r.inside(P)
            if r.name == target:
                return free & inside
            free &= ~inside
        return np.zeros(len(P), dtype=bool)

    def region(self, name: str) -> Region:
        """A region by name."""
        return next(r for r in self.regions if r.name == name)

    @property
    def s(self) -> float:
        """Scale of scene units."""
        return self.layout.scale


# ----------------------------------------------------------------------------- tool shapes (scene units)

L_HANDLE, L_HALF_W, L_HALF_T, L_HOOK_LEN, L_HOOK_HALF_W = 0.36, 0.012, 0.008, 0.06, 0.01
T_HANDLE, T_HALF_W, T_HALF_T, T_BAR_HALF, T_BAR_HALF_W = 0.30, 0.01, 0.008, 0.028, 0.008


def l_tool_parts(s: float) -> list:
    """The L-tool: a handle along +x from the grasp end, a hook at its far end along +y."""
    hook_x = L_HANDLE - L_HOOK_HALF_W
    return [((L_HANDLE / 2 * s, L_HALF_W * s, L_HALF_T * s), (L_HANDLE / 2 * s, 0.0, 0.0)),
            ((L_HOOK_HALF_W * s, L_HOOK_LEN / 2 * s, L_HALF_T * s), (hook_x * s, (L_HALF_W + L_HOOK_LEN / 2) * s, 0.0))]


def t_tool_parts(s: float) -> list:
    """The T-tool: a handle along +x from the grasp end, a cross bar at its far end along y."""
    return [((T_HANDLE / 2 * s, T_HALF_W * s, T_HALF_T * s), (T_HANDLE / 2 * s, 0.0, 0.0)),
            ((T_BAR_HALF_W * s, T_BAR_HALF * s, T_HALF_T * s), ((T_HANDLE + T_BAR_HALF_W) * s, 0.0, 0.0))]


def l_contact(s: float, block: float = BLOCK) -> np.ndarray:
    """``T_tool_man`` while pulling, in the frame (x against the motion, z up): the block (half
    size ``block``) sits beside the handle, against the inner face of the hook."""
    x = (L_HANDLE - 2 * L_HOOK_HALF_W - block - 0.003) * s
    y = (L_HALF_W + 0.006 + block) * s
    return se3.transform_from(p=[x, y, (block - L_HALF_T) * s])


def t_contact(s: float, block: float = BLOCK) -> np.ndarray:
    """``T_tool_man`` while pushing (x along the motion, z up): the block in front of the cross bar."""
    return se3.transform_from(p=[(T_HANDLE + 2 * T_BAR_HALF_W + block + 0.003) * s, 0.0, (block - T_HALF_T) * s])


def _Rz(a: float) -> np.ndarray:
    return se3.transform_from(se3.so3_exp([0.0, 0.0, a]))


class _Builder:
    def __init__(self, name: str, layout: Layout) -> None:
        self.name, self.L, self.s = name, layout, layout.scale
        self.things: dict[str, Thing] = {}

    def xy(self, u: float, v: float) -> tuple[float, float]:
        return self.L.centre[0] + self.s * u, self.L.centre[1] + self.s * v

    def rect(self, name: str, u0: float, v0: float, u1: float, v1: float, rgba=None) -> Region:
        a, b = self.xy(u0, v0), self.xy(u1, v1)
        return Region(name, a, b, rgba)

    def block(self, name: str, u: float, v: float, yaw: float, rgba) -> None:
        s = self.s
        x, y = self.xy(u, v)
        T = se3.transform_from(p=[x, y, BLOCK * s + GAP_M]) @ _Rz(yaw)
        self.things[name] = Thing(name, [((BLOCK * s,) * 3, (0.0, 0.0, 0.0))], T, True, rgba)

    def tool(self, name: str, u: float, v: float, yaw: float) -> None:
        s = self.s
        x, y = self.xy(u, v)
        if name == "ltool":
            parts, half_t, rgba, kind = l_tool_parts(s), L_HALF_T, (0.55, 0.3, 0.1, 1.0), "ltool"
        else:
            parts, half_t, rgba, kind = t_tool_parts(s), T_HALF_T, (0.5, 0.2, 0.6, 1.0), "ttool"
        T = se3.transform_from(p=[x, y, half_t * s + GAP_M]) @ _Rz(yaw)
        grasp = se3.transform_from(p=[0.03 * s, 0.0, half_t * s])
        self.things[name] = Thing(name, parts, T, True, rgba, kind, grasp)

    def static(self, name: str, u: float, v: float, parts_scene: list, rgba) -> None:
        s = self.s
        x, y = self.xy(u, v)
        parts = [(tuple(h * s for h in half), tuple(c * s for c in ctr)) for half, ctr in parts_scene]
        self.things[name] = Thing(name, parts, se3.transform_from(p=[x, y, 0.0]), False, rgba, "static")

    def tunnel(self, u: float, v: float) -> None:
        """Open along y: inner half width 0.036, inner height 0.05, half length 0.09."""
        wall, half_len, inner, h = 0.01, 0.09, 0.036, 0.05
        parts = [((wall, half_len, h / 2), (-(inner + wall), 0.0, h / 2)),
                 ((wall, half_len, h / 2), (inner + wall, 0.0, h / 2)),
                 ((inner + 2 * wall, half_len, wall), (0.0, 0.0, h + wall))]
        self.static("tunnel", u, v, parts, (1.0, 0.55, 0.1, 1.0))

    def container(self, u: float, v: float) -> None:
        """Closed on every side but the bottom (which stands on the table)."""
        wall, inner, h = 0.01, 0.04, 0.06
        parts = [((wall, inner + 2 * wall, h / 2), (-(inner + wall), 0.0, h / 2)),
                 ((wall, inner + 2 * wall, h / 2), (inner + wall, 0.0, h / 2)),
                 ((inner, wall, h / 2), (0.0, -(inner + wall), h / 2)),
                 ((inner, wall, h / 2), (0.0, inner + wall, h / 2)),
                 ((inner + 2 * wall, inner + 2 * wall, wall), (0.0, 0.0, h + wall))]
        self.static("container", u, v, parts, (0.95, 0.85, 0.1, 1.0))


GREEN, CYAN = (0.1, 0.8, 0.2, 1.0), (0.1, 0.8, 0.85, 1.0)


LAYOUT_KINDS = ("compact", "original")


def make_scene(name: str, robot: str = "iiwa", layout: str = "compact") -> Scene:
    """Scene ``name`` (one of :data:`SCENES`) laid out for ``robot`` (``iiwa`` or ``youbot``);
    ``layout`` ``compact`` (this module) or ``original`` (:mod:`.original`, the iiwa only)."""
    if layout not in LAYOUT_KINDS:
        raise ValueError(f"layout: expected one of {', '.join(LAYOUT_KINDS)}, got {layout!r}")
    if layout == "original":
        from .original import make_original_scene

        return make_original_scene(name, robot)
    if name not in SCENES:
        raise ValueError(f"scene: expected one of {', '.join(SCENES)}, got {name!r}")
    if robot not in LAYOUTS:
        raise ValueError(f"robot: expected one of {', '.join(LAYOUTS)}, got {robot!r}")
    b = _Builder(name, LAYOUTS[robot])
    regions = [b.rect("sink", -0.08, 0.17, 0.08, 0.33, (0.2, 0.35, 0.95, 1.0)),
               b.rect("stove", -0.08, -0.33, 0.08, -0.17, (0.9, 0.15, 0.1, 1.0))]
    celery = (0.0, 0.0)
    if name == "unconstrained-tool":
        celery = (0.44, 0.0)
    if name == "constrained2-tool":
        celery = (0.44, 0.14)  # pulled in beside the tunnel, not through it
    if name == "constrained1-tool":
        b.tunnel(0.08, 0.0)
        celery = (0.08, 0.0)
    if name == "constrained2-tool":
        b.tunnel(0.08, -0.02)
        b.tool("ltool", 0.08, -0.05, np.pi / 2)  # grasp end under the tunnel, hook out of its far end
    if name.startswith("infeasible"):
        b.container(0.05, 0.0)
        celery = (0.05, 0.0)
    b.block("celery", *celery, 0.3 if name != "constrained1-tool" else 0.0, GREEN)
    if name == "constrained2":
        b.block("radish", 0.03, 0.29, 0.0, CYAN)  # in the one free spot
    elif name == "infeasible-tool":
        b.block("radish", -0.12, -0.06, 0.5, CYAN)
    else:
        b.block("radish", -0.16, 0.1, 0.5, CYAN)
    if name in ("constrained1", "constrained2"):  # a crowded sink: dishes and a cup leave room for one block
        dish = [((0.04, 0.04, 0.02), (0.0, 0.0, 0.02))]
        for k, (u, v) in enumerate([(-0.04, 0.21), (-0.04, 0.295), (0.04, 0.215)]):
            b.static(f"dish{k}", u, v, dish, (0.85, 0.85, 0.9, 1.0))
        b.static("cup", 0.08, 0.29, [((0.015, 0.04, 0.02), (0.0, 0.0, 0.02))], (0.85, 0.85, 0.9, 1.0))
    if name == "unconstrained-tool":
        b.tool("ltool", -0.05, -0.09, 0.0)
    if name in ("constrained1-tool", "constrained2-tool", "infeasible-tool"):
        b.tool("ttool", -0.2, -0.14, 0.0)
    if name == "infeasible-tool":
        b.tool("ltool", -0.2, 0.09, 0.0)
    tu = b.things.get("tunnel")
    tv = (tu.T_world[1, 3] - b.L.centre[1]) / b.s if tu is not None else 0.0
    regions += [b.rect("tunnel", 0.03, tv - 0.145, 0.13, tv + 0.145) if tu is not None else None,
                b.rect("container", -0.01, -0.06, 0.11, 0.06) if "container" in b.things else None,
                b.rect("far", 0.3, -0.3, 0.6, 0.3),
                b.rect("table", -0.2, -0.165, 0.17, 0.165)]
    return Scene(name, LAYOUTS[robot], b.things, [r for r in regions if r])


def thing_region(scene: Scene, name: str, T_world: np.ndarray) -> str:
    """The region a thing is in: the region of its block centre, or of its grasp for tools."""
    t = scene.things[name]
    p = (T_world @ t.T_thing_grasp)[:3, 3] if t.kind in ("ltool", "ttool") else T_world[:3, 3]
    return scene.region_of(p) or "table"

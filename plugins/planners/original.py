"""The eight kitchen scenes on the original TAAMP's layout (``tooluse plan SCENE --layout original``).

Positions and sizes are facts read from the published scenes (``bhomaidan1990/TAAMP``:
``examples/pybullet/meiying_tamp_{1..8}_test_learn/run.py`` and the models in
``examples/pybullet/utils/models/``), written down here as numbers; the code is this project's own.

* The Kuka iiwa stands at the world origin on a 2 x 2 m floor whose top is z = 0 (the original:
  Drake's iiwa14 on ``meiying_short_floor.urdf``; here pybullet_data's LBR iiwa 7, the arm the
  project's TAAMP uses).
* The sink and the stove are 0.25 x 0.25 x 0.05 m boxes standing on the floor, *with* collision
  bodies; things washed or cooked rest on their tops (z = 0.05).
* The celery is a 0.06 x 0.075 x 0.2 m block (``block_for_pick_and_place_mid_size``), the radish
  0.06 x 0.06 x 0.2 m (``block_for_pick_and_place``); in the tool scenes the celery is the "tool
  target", a cylinder 0.079 m across and 0.199 m tall (a pybullet cylinder); the crowded
  sink's dishes are ``block_for_pick_and_place_short`` blocks, 0.06 x 0.06 x 0.1 m.
* The occluder that shuts the celery in (infeasible scenes) is a cover 0.26 x 0.26 x 0.255 m with
  1 cm walls, open at the bottom.
* Everything is placed around the base, in every direction: sink and stove 0.5 m to either side.
* The goal also returns the arm home (the original's ``(AtConf conf0)``), and placements are drawn
  by a seeded uniform sampler over the target surface, not from a grid.

In scenes 2 and 8 the tool is the original's pull tool (``meiying_L_pull_tool.obj``, boxes measured
from its vertices) resting on the floor where the original puts it, grasped where the original grasps
it (``tool_grasp_pose`` (0.1, 0.1)); ``make_original_scene(..., project_ltool=True)`` puts the
project's L-tool (:mod:`.scenes`) there instead, as before. The two tunnel scenes (``constrained1-tool`` and ``constrained2-tool``, the original's
scenes 4 and 6) use the original's tools and tunnels, boxes measured from their meshes' vertices
(``meiying_T_push_tool.obj``, ``meiying_L_chain_pull_tool.obj``, ``meiying_tunnel.obj``,
``meiying_tunnel_chain_affordance.obj``):

* the T push tool: a 0.35 m handle (0.049 m square) and at its end a head 0.049 x 0.249 m, 0.049 m
  thick; grasped on the handle 0.19 m behind the head's front (the original's ``tool_grasp_pose``,
  at the handle's mid-height) or 3 cm from the handle's end (:data:`T_PUSH_SHIFTS`);
* the L pull tool: a 0.35 m arm and at its end a hook bar 0.049 x 0.249 m across it, reaching 0.2 m
  to one side; grasped on the arm 0.1 m from its free end (``tool_grasp_pose`` (0.1, 0.1)) or 3 cm
  from it (:data:`L_PULL_SHIFTS`): with the original's grasps alone the iiwa meets the tunnel's roof
  before the target (scene 4) or the L-tool (scene 6) is out;
* scene 4's tunnel: 0.2 m long (open along x), 0.31 m wide with 1 cm walls, 0.255 m high, over the
  target at (0.1, 0.5); scene 6's: the same plan, 0.105 m high, at (0.09, 0.4), with the L-tool
  under it (its hook out of the tunnel's -x end) and the target out of reach at (-0.66, 0.66).

The push and pull skills are learned (TRI-STAR, from demonstrations) for the tool target's size and
these tools' contacts (``learn(..., block=, contact=)``): the target touched by the T's head front,
or lying inside the L's hook, with both tools resting on the floor.

The task abstraction keeps the compact layout's: a ``table`` region (the floor the arm reaches,
``REACH_LO_M`` to ``REACH_M`` from the base) and a ``far`` region beyond it.
"""

from __future__ import annotations

import numpy as np

from tooluse.core import se3

from .scenes import GAP_M, L_HALF_T, SCENES, Layout, Region, Scene, Thing, l_tool_parts

#: the original layout's robot: pybullet_data's iiwa at the origin (scene units are metres)
ORIGINAL_LAYOUT = Layout("iiwa", (0.0, 0.0), 1.0, 0.07)

# ----------------------------------------------------------------------------- facts of the scene files
FLOOR_HALF = (1.0, 1.0)  # meiying_short_floor.urdf: box 2 x 2 x 0.1, top at z = 0
SURFACE_HALF = (0.125, 0.125, 0.025)  # meiying_sink.urdf, meiying_stove.urdf: box 0.25 x 0.25 x 0.05
CELERY_HALF = (0.03, 0.0375, 0.1)  # meiying_block_for_pick_and_place_mid_size.urdf: 0.06 x 0.075 x 0.2
RADISH_HALF = (0.03, 0.03, 0.1)  # meiying_block_for_pick_and_place.urdf: 0.06 x 0.06 x 0.2
CYAN_HALF = (0.03, 0.0375, 0.1)  # ..._mid_size_cyan.urdf (the radish in the crowded sink): 0.06 x 0.075 x 0.2
DISH_HALF = (0.03, 0.03, 0.05)  # meiying_block_for_pick_and_place_short.urdf: 0.06 x 0.06 x 0.1
TARGET_HALF = (0.0395, 0.0395, 0.0995)  # meiying_tool_target.obj: cylinder radius 0.0395, z +-0.0995
OCCLUDER_HALF, OCCLUDER_WALL, OCCLUDER_H = 0.13, 0.01, 0.255  # meiying_occluder.obj: x, y +-0.13 (inner +-0.12), z -0.125..0.13
PULL_GRASP_OFFSET = (0.1, 0.1)  # run.py of scenes 6 and 8: tool_grasp_pose of the pull tool
CROWD_SPACE = 0.1 - 0.02  # run.py of scenes 3 and 5: the dishes' spacing in the sink

#: per scene: (run.py number, sink (x, y), stove (x, y), celery (x, y), radish (x, y), L-tool (x, y) or None)
POSITIONS = {
    "unconstrained": (1, (-0.5, 0.0), (0.5, 0.0), (0.0, 0.5), (0.0, -0.5), None),
    "unconstrained-tool": (2, (-0.5, -0.3), (0.5, -0.3), (-0.66, 0.66), (0.0, -0.5), (0.0, 0.3)),
    "constrained1": (3, (-0.5, 0.0), (0.5, 0.0), (0.0, 0.5), None, None),
    "constrained2": (5, (-0.5, 0.0), (0.5, 0.0), (0.0, 0.5), (-0.5, 0.0), None),
    "infeasible": (7, (-0.5, 0.0), (0.5, 0.0), (0.0, 0.5), (0.0, -0.5), None),
    "infeasible-tool": (8, (-0.5, -0.3), (0.5, -0.3), (-0.66, 0.66), (0.0, -0.5), (0.0, 0.3)),
}
# the tunnel scenes (run.py of scenes 4 and 6); tools and tunnels in their mesh frames (x, y of the mesh origin)
TOOL_HALF_T = 0.0245  # both tools are 0.049 m thick: z -0.0245..0.0245 in their meshes
#: meiying_T_push_tool.obj: (half extents, centre) of the head (x -0.0495..-0.0005, y +-0.1245) and the handle (x -0.3745..-0.0255)
T_PUSH_PARTS = [((0.0245, 0.1245, TOOL_HALF_T), (-0.025, 0.0, 0.0)), ((0.1745, 0.0245, TOOL_HALF_T), (-0.2, 0.0, 0.0))]
T_PUSH_GRASP = (-0.19, 0.0)  # run.py of scene 6: tool_grasp_pose of the push tool
T_PUSH_FRONT = -0.0005  # the head's front face (x)
#: meiying_L_chain_pull_tool.obj: the hook bar (x -0.1995..-0.1505, y +-0.1245) and the arm (x -0.1495..0.1995, y 0.0755..0.1245)
L_PULL_PARTS = [((0.0245, 0.1245, TOOL_HALF_T), (-0.175, 0.0, 0.0)), ((0.1745, 0.0245, TOOL_HALF_T), (0.025, 0.1, 0.0))]
L_PULL_GRASP = (0.1, 0.1)  # run.py of scene 6: tool_grasp_pose of the pull tool
L_CHAIN_HOOK_INNER = -0.1505  # the chain tool's hook bar, its inner face (x)
#: meiying_L_pull_tool.obj (scenes 2 and 8): the same L 0.11 m further along x: the hook bar x -0.0895..-0.0405,
#: y +-0.1245; the arm x -0.0395..0.3095, y 0.0755..0.1245 (bb.json's boxes agree)
L_PULL_TOOL_PARTS = [((0.0245, 0.1245, TOOL_HALF_T), (-0.065, 0.0, 0.0)), ((0.1745, 0.0245, TOOL_HALF_T), (0.135, 0.1, 0.0))]
L_PULL_TOOL_HOOK_INNER = -0.0405
#: meiying_tunnel.obj (scene 4): walls at y +-0.145..0.155 from z 0 to 0.25, a 1 cm roof at z 0.245..0.255, x +-0.1
TUNNEL4_PARTS = [((0.1, 0.005, 0.125), (0.0, -0.15, 0.125)), ((0.1, 0.005, 0.125), (0.0, 0.15, 0.125)),
                 ((0.1, 0.15, 0.005), (0.0, 0.0, 0.25))]
#: meiying_tunnel_chain_affordance.obj (scene 6): the same walls 0.1 m high, the roof at z 0.095..0.105
TUNNEL6_PARTS = [((0.1, 0.005, 0.05), (0.0, -0.15, 0.05)), ((0.1, 0.005, 0.05), (0.0, 0.15, 0.05)),
                 ((0.1, 0.15, 0.005), (0.0, 0.0, 0.1))]
#: per tunnel scene: (run.py number, tunnel parts, tunnel (x, y), celery (x, y), T-tool (x, y), L-tool (x, y) or None)
TUNNEL_POSITIONS = {
    "constrained1-tool": (4, TUNNEL4_PARTS, (0.1, 0.5), (0.1, 0.5), (-0.1, 0.4), None),
    "constrained2-tool": (6, TUNNEL6_PARTS, (0.09, 0.4), (-0.66, 0.66), (-0.25, 0.0), (-0.05, 0.4)),
}
TUNNEL_SINK, TUNNEL_STOVE, TUNNEL_RADISH = (-0.5, -0.3), (0.5, -0.3), (0.0, -0.5)
#: the scenes built on this layout
ORIGINAL_SCENES = tuple(sc for sc in SCENES if sc in POSITIONS or sc in TUNNEL_POSITIONS)

# ----------------------------------------------------------------------------- this project's choices
REACH_M = 0.8  # the iiwa 7 reaches a top-down grasp out to about 0.8 m from its base axis
REACH_LO_M = 0.4  # and not nearer than about 0.35 m
#: the grasp stream grasps the tunnel scenes' tools where the original does or, as the project's own
#: tools are grasped, 3 cm from the handle's end (thing-frame x offsets from the original's grasp): the
#: T at x = -0.3445 of its mesh, the L 3 cm from its arm's free end. With the original's grasp alone the
#: iiwa's forearm or wrist meets the roof before the target (scene 4) or the L-tool (scene 6) is out
T_PUSH_SHIFTS, L_PULL_SHIFTS = (0.0, -0.1545), (0.0, -0.07)
#: scenes 2 and 8: the pull tool where the original grasps it (0.21 m from its arm's free end) or 3 cm
#: from that end: grasped only where the original does, the iiwa 7 pulled the target (0.93 m from the
#: base) in on no seed (scene 2, seed 0: timeout, "the robot found no way to do it")
L_PULL_TOOL_SHIFTS = (0.0, -0.18)
#: the tunnel region reaches this far out of each open end: the target's top grasp clears the roof from
#: 0.06 m past the end (measured: 0 of 12 picks at 0.045 m, 12 of 12 at 0.06 m)
TUNNEL_MOUTH_M = 0.06
GRASP_BELOW_TOP_M = 0.03  # a tall block is grasped 3 cm below its top
BLUE, RED = (0.2, 0.35, 0.95, 1.0), (0.9, 0.15, 0.1, 1.0)
GREEN, CYAN, WHITE = (0.1, 0.8, 0.2, 1.0), (0.1, 0.8, 0.85, 1.0), (0.85, 0.85, 0.9, 1.0)


def _pose(x: float, y: float, z: float, yaw: float = 0.0) -> np.ndarray:
    return se3.transform_from(se3.so3_exp([0.0, 0.0, yaw]), [x, y, z])


def _block(name: str, xy, half, on_z: float, rgba, kind: str = "block", movable: bool = True,
           below_top: float = GRASP_BELOW_TOP_M) -> Thing:
    """A box of half extents ``half`` resting on a surface at height ``on_z``, grasped ``below_top``
    under its top."""
    rest = half[2] + GAP_M
    grasp = se3.transform_from(p=[0.0, 0.0, half[2] - below_top])
    return Thing(name, [(tuple(half), (0.0, 0.0, 0.0))], _pose(xy[0], xy[1], on_z + rest), movable, rgba, kind,
                 grasp if movable else np.eye(4), rest if movable else None)


def _surface(name: str, xy, rgba) -> Thing:
    hx, hy, hz = SURFACE_HALF
    return Thing(name, [((hx, hy, hz), (0.0, 0.0, hz))], _pose(xy[0], xy[1], 0.0), False, rgba, "static")


def _occluder(xy) -> Thing:
    o, w, h = OCCLUDER_HALF, OCCLUDER_WALL, OCCLUDER_H
    wall_h = (h - w) / 2
    parts = [((w / 2, o, wall_h), (-(o - w / 2), 0.0, wall_h)), ((w / 2, o, wall_h), (o - w / 2, 0.0, wall_h)),
             ((o - w, w / 2, wall_h), (0.0, -(o - w / 2), wall_h)), ((o - w, w / 2, wall_h), (0.0, o - w / 2, wall_h)),
             ((o, o, w / 2), (0.0, 0.0, h - w / 2))]
    return Thing("container", parts, _pose(xy[0], xy[1], 0.0), False, (0.95, 0.85, 0.1, 1.0), "static")


def _ltool(xy) -> Thing:
    """The project's L-tool placed so that its grasp is where the original grasps its pull tool
    (``tool_grasp_pose``: (0.1, 0.1) from the tool's origin ``xy``); handle along +x, hook towards +y."""
    grasp = se3.transform_from(p=[0.03, 0.0, L_HALF_T])
    gx, gy = xy[0] + PULL_GRASP_OFFSET[0], xy[1] + PULL_GRASP_OFFSET[1]
    return Thing("ltool", l_tool_parts(1.0), _pose(gx - 0.03, gy, L_HALF_T + GAP_M), True,
                 (0.55, 0.3, 0.1, 1.0), "ltool", grasp, L_HALF_T + GAP_M)


def _mesh_tool(name: str, kind: str, xy, parts, grasp_xy, T_mesh_thing: np.ndarray, rgba, push_y: float = 0.0,
               shifts: tuple[float, ...] = ()) -> Thing:
    """A tool of the original resting on the floor with its mesh origin at ``xy`` (yaw 0), in the
    thing frame ``T_mesh_thing`` (mesh frame -> thing frame) that the project's tool contacts use:
    the motion of a push along +x, of a pull along -x."""
    inv = se3.inv(T_mesh_thing)
    out = []
    for half, c in parts:  # boxes about z, rotated by a multiple of 90 degrees: swap the half extents if needed
        R = inv[:3, :3]
        h = tuple(float(v) for v in np.abs(R) @ np.array(half))
        out.append((h, tuple(float(v) for v in (inv @ np.array([*c, 1.0]))[:3])))
    g = inv @ np.array([grasp_xy[0], grasp_xy[1], 0.0, 1.0])
    grasp = se3.transform_from(p=[g[0], g[1], 0.0])  # at the handle's mid-height, as the original's grasp pose
    T = _pose(xy[0], xy[1], TOOL_HALF_T + GAP_M) @ T_mesh_thing
    return Thing(name, out, T, True, rgba, kind, grasp, TOOL_HALF_T + GAP_M, push_y=push_y, grasp_shifts=shifts)


#: the L pull tools' thing frames in their meshes: at the arm's free end ((0.2, 0.1) for the chain
#: tool, (0.31, 0.1) for the pull tool), turned half a turn, so that the arm runs along +x to the hook
#: and the hook reaches towards +y (the project's L)
L_MESH_THING = se3.transform_from(se3.so3_exp([0.0, 0.0, np.pi]), [0.2, 0.1, 0.0])
L_PULL_TOOL_THING = se3.transform_from(se3.so3_exp([0.0, 0.0, np.pi]), [0.31, 0.1, 0.0])


def _pull_contact(T_mesh_thing: np.ndarray, hook_inner_x: float) -> tuple[float, float, float]:
    """Where an L pull tool touches the tool target (its centre in the tool's thing frame), the tool
    resting on the floor: inside the hook (3 mm from the hook bar's inner face at mesh x
    ``hook_inner_x``), 6 mm beside the arm, at the target's mid-height."""
    r, hz, clear = TARGET_HALF[0], TARGET_HALF[2], 0.003
    hook_inner = float((se3.inv(T_mesh_thing) @ np.array([hook_inner_x, 0.0, 0.0, 1.0]))[0])
    return (hook_inner - r - clear, TOOL_HALF_T + 0.006 + r, hz - TOOL_HALF_T)


def _tunnel_contacts() -> dict:
    """Where these tools touch the tool target (its centre in the tool's thing frame), both tools
    resting on the floor: in front of the T's head; inside the L's hook, beside its arm."""
    r, hz, clear = TARGET_HALF[0], TARGET_HALF[2], 0.003
    push = (T_PUSH_FRONT + r + clear, 0.0, hz - TOOL_HALF_T)
    return {"push": push, "pull": _pull_contact(L_MESH_THING, L_CHAIN_HOOK_INNER)}


def _tunnel_scene(name: str, sink_body: bool, tunnel_body: bool, shifts: bool) -> Scene:
    """Scenes 4 and 6 (see the module docstring)."""
    _, parts, tunnel, celery, ttool, ltool = TUNNEL_POSITIONS[name]
    things: dict[str, Thing] = {}
    if sink_body:
        things["sink_body"] = _surface("sink_body", TUNNEL_SINK, BLUE)
    things["stove_body"] = _surface("stove_body", TUNNEL_STOVE, RED)
    # the target is grasped at its top, as the original's top grasps are (pybullet_tools' GRASP_LENGTH 0):
    # just out of the tunnel the arm's wrist then stays above the roof
    things["celery"] = _block("celery", celery, TARGET_HALF, 0.0, GREEN, below_top=0.0)
    things["celery"].shape = "cylinder"
    things["radish"] = _block("radish", TUNNEL_RADISH, RADISH_HALF, 0.0, CYAN)
    if tunnel_body:
        things["tunnel"] = Thing("tunnel", [(tuple(h), tuple(c)) for h, c in parts], _pose(*tunnel, 0.0), False,
                                 (1.0, 0.55, 0.1, 1.0), "static")
    things["ttool"] = _mesh_tool("ttool", "ttool", ttool, T_PUSH_PARTS, T_PUSH_GRASP, np.eye(4), (0.5, 0.2, 0.6, 1.0),
                                 shifts=T_PUSH_SHIFTS if shifts else ())
    if ltool is not None:  # pushed at the middle of its hook's span, so that the T's head fits in the tunnel
        things["ltool"] = _mesh_tool("ltool", "ltool", ltool, L_PULL_PARTS, L_PULL_GRASP, L_MESH_THING,
                                     (0.55, 0.3, 0.1, 1.0), push_y=0.1, shifts=L_PULL_SHIFTS if shifts else ())
    hx, hy = SURFACE_HALF[:2]
    top = 2 * SURFACE_HALF[2]
    (lx, _, _), _ = parts[2]  # the roof: half length along the open axis x, half width to the walls' outside
    inner = parts[1][1][1] - parts[1][0][1]
    regions = [_rect("sink", TUNNEL_SINK, (hx, hy), BLUE, top), _rect("stove", TUNNEL_STOVE, (hx, hy), RED, top),
               Region("tunnel", (tunnel[0] - lx - TUNNEL_MOUTH_M, tunnel[1] - inner),
                      (tunnel[0] + lx + TUNNEL_MOUTH_M, tunnel[1] + inner), probe=tunnel)]
    floor = ((-FLOOR_HALF[0], -FLOOR_HALF[1]), FLOOR_HALF)
    regions += [Region("table", *floor, r_lo=REACH_LO_M, r_hi=REACH_M, probe=(0.0, 0.6)),
                Region("far", *floor, r_lo=REACH_M, probe=(-0.66, 0.66))]
    return Scene(name, ORIGINAL_LAYOUT, things, regions, layout_kind="original", return_home=True,
                 placements="sampled", floor=(FLOOR_HALF, (0.0, 0.0)), tool_block=TARGET_HALF[0],
                 tool_block_h=TARGET_HALF[2], contacts=_tunnel_contacts())


def _rect(name: str, xy, half, rgba=None, z: float = 0.0) -> Region:
    return Region(name, (xy[0] - half[0], xy[1] - half[1]), (xy[0] + half[0], xy[1] + half[1]), rgba, z=z)


def make_original_scene(name: str, robot: str = "iiwa", sink_body: bool = True, tunnel_body: bool = True,
                        grasp_shifts: bool = True, project_ltool: bool = False) -> Scene:
    """Scene ``name`` on the original's layout (the iiwa only). ``sink_body=False`` leaves the sink
    without its collision body (a region drawn on the floor, as the compact layout has it), and
    ``tunnel_body=False`` the tunnel scenes without their tunnel: the checks that the bodies matter.
    ``grasp_shifts=False`` grasps the tunnel scenes' tools only where the original does;
    ``project_ltool=True`` gives scenes 2 and 8 the project's L-tool instead of the original's."""
    if robot != "iiwa":
        raise ValueError(f"robot: the original layout is built for the iiwa only, got {robot!r}")
    if name not in SCENES:
        raise ValueError(f"scene: expected one of {', '.join(SCENES)}, got {name!r}")
    if name in TUNNEL_POSITIONS:
        return _tunnel_scene(name, sink_body, tunnel_body, grasp_shifts)
    _, sink, stove, celery, radish, ltool = POSITIONS[name]
    things: dict[str, Thing] = {}
    if sink_body:
        things["sink_body"] = _surface("sink_body", sink, BLUE)
    things["stove_body"] = _surface("stove_body", stove, RED)
    top = 2 * SURFACE_HALF[2]
    tool_scene = ltool is not None
    things["celery"] = _block("celery", celery, TARGET_HALF if tool_scene else CELERY_HALF, 0.0, GREEN)
    if tool_scene:
        things["celery"].shape = "cylinder"
    if name == "constrained2":
        things["radish"] = _block("radish", radish, CYAN_HALF, top, CYAN)
    elif radish is not None:
        things["radish"] = _block("radish", radish, RADISH_HALF, 0.0, CYAN)
    if name.startswith("constrained"):  # the crowded sink: eight short blocks around its middle
        s = CROWD_SPACE
        offsets = [(s, 0.0), (-s, 0.0), (0.0, s + 0.02), (s, s), (-s, s), (0.0, -s - 0.02), (s, -s), (-s, -s)]
        for k, (dx, dy) in enumerate(offsets):
            things[f"dish{k}"] = _block(f"dish{k}", (sink[0] + dx, sink[1] + dy), DISH_HALF, top, WHITE, "static", False)
    if name.startswith("infeasible"):
        things["container"] = _occluder(celery)
    if tool_scene and project_ltool:
        things["ltool"] = _ltool(ltool)
    elif tool_scene:
        things["ltool"] = _mesh_tool("ltool", "ltool", ltool, L_PULL_TOOL_PARTS, PULL_GRASP_OFFSET, L_PULL_TOOL_THING,
                                     (0.55, 0.3, 0.1, 1.0), shifts=L_PULL_TOOL_SHIFTS)
    hx, hy = SURFACE_HALF[:2]
    regions = [_rect("sink", sink, (hx, hy), BLUE, top), _rect("stove", stove, (hx, hy), RED, top)]
    if "container" in things:
        regions.append(_rect("container", celery, (OCCLUDER_HALF, OCCLUDER_HALF)))
    floor = ((-FLOOR_HALF[0], -FLOOR_HALF[1]), FLOOR_HALF)
    regions += [Region("table", *floor, r_lo=REACH_LO_M, r_hi=REACH_M, probe=(0.0, 0.6)),
                Region("far", *floor, r_lo=REACH_M, probe=(-0.66, 0.66))]
    mesh_tool = tool_scene and not project_ltool  # the pull skill learned for the original's tool resting on the floor
    return Scene(name, ORIGINAL_LAYOUT, things, regions, layout_kind="original", return_home=True,
                 placements="sampled", floor=(FLOOR_HALF, (0.0, 0.0)), tool_block=TARGET_HALF[0],
                 tool_block_h=TARGET_HALF[2] if mesh_tool else None,
                 contacts={"pull": _pull_contact(L_PULL_TOOL_THING, L_PULL_TOOL_HOOK_INNER)} if mesh_tool else None)

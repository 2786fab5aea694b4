"""The built-in tasks measured with substitute objects: scene, monitor and evaluator per task.

Each task's own evaluator knows its source objects' geometry (the hammer's face, the bowl's
radius); with a substitute the same criterion is applied to the substitute's ground truth from
:mod:`.catalog` (its striking region, its tip, its cup, its edge). The stir is judged by the source
task's own evaluator and thresholds on the substitute bowl's inside as measured on its convex parts
(:func:`stir_judge`; the CLI path judges it the same way). :func:`make_task` returns a
:class:`tooluse.core.substitution.evaluate.SubstituteTask`; :func:`source_meshes` the source
tool and manipulandum meshes, in the frames the skills are learned in.

A substitute manipulandum is stored in its own frame (``SubObject.T_conv_obj`` in the task's convention
frame: random for generated ones, as a scan arrives). Everything here is physics and judging: the body
is put at ``start @ T_conv_obj`` and measured in the convention frame (the truth: the cut's line and
material, the bowl's inside, the knock target's top, the push goal, the toy's lift). The method never
reads ``T_conv_obj``: it plans in the frame it estimates (``tooluse.core.substitution.frame``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import trimesh

from tooluse.core import se3
from tooluse.core.interfaces import TrialResult
from tooluse.core.substitution.evaluate import ConventionPoses, SubstituteTask, add_compound

from ._objects import SubObject

#: the cut's success threshold: the source task's (``cut.SUCCESS_PCT``; it was 80 % here before
#: issue 14, lower than the source's, and a test now pins them equal)
CUT_SUCCESS_PCT = 95.0


def _task(name: str) -> Any:
    from tooluse.core.plugins import get_plugin_manager

    return get_plugin_manager().objects("tasks")[name]


def source_meshes(task: str) -> tuple[trimesh.Trimesh, trimesh.Trimesh]:
    """The source tool and manipulandum of a built-in task as meshes (their body frames)."""
    from tooluse.plugins.tasks import cut, knock, push, scoop, stir

    if task == "knock":
        bell = trimesh.creation.cylinder(radius=knock.TARGET_R, height=knock.TARGET_H, sections=32)
        return knock.HAMMER.mesh(), bell.apply_translation([0, 0, knock.TARGET_H / 2])
    if task == "stir":
        return stir.SPATULA.mesh(), stir.bowl_mesh()
    if task == "push":
        return push.RAKE.mesh(), trimesh.creation.box((push.BLOCK_M,) * 3)
    if task == "scoop":
        return scoop.SCOOP.mesh(), scoop.TOY.mesh()
    if task == "cut":
        return cut.KNIFE.mesh(), trimesh.creation.box(cut.PUTTY)
    raise KeyError(f"no source meshes for task {task!r}")


def _to_conv(obj: SubObject, P: np.ndarray) -> np.ndarray:
    T = obj.T_conv_obj
    return np.atleast_2d(P) @ T[:3, :3].T + T[:3, 3]


def conv_parts(man: SubObject) -> list[trimesh.Trimesh]:
    """The manipulandum's convex parts in the task's convention frame (the truth; physics and judging)."""
    return [m.copy().apply_transform(man.T_conv_obj) for m in man.parts]


def conv_mesh(man: SubObject) -> trimesh.Trimesh:
    """The manipulandum's surface in the task's convention frame (the truth; physics and judging)."""
    return man.mesh().copy().apply_transform(man.T_conv_obj)


def conv_pose(world: Any, name: str, man: SubObject) -> np.ndarray:
    """``T_world_conv`` of the manipulandum's body ``name`` (its own frame) now: its convention frame."""
    return world.pose(name) @ se3.inv(man.T_conv_obj)


def _in(region: dict | list, P: np.ndarray) -> np.ndarray:
    """Points (K, 3) inside a region (``lo``/``hi`` box) or inside any of a list of them."""
    if isinstance(region, list):
        return np.any([_in(r, P) for r in region], axis=0)
    return np.all((P >= region["lo"]) & (P <= region["hi"]), axis=1)


def _regions(region: dict | list) -> list[dict]:
    return region if isinstance(region, list) else [region]


# ----------------------------------------------------------------------------- knock
def _knock_monitor(world: Any, log: dict, st: SubstituteTask) -> None:
    """Per step: the impulse of the substitute's striking region on the target's top, other contacts,
    and strikes with the source task's criterion (knock.py's module docstring): the region's downward
    speed the step before a new contact and the impulse within ``STRIKE_WINDOW_S``."""
    from tooluse.plugins.tasks import knock

    c = world.client
    ks = log.setdefault("knock", {"vn_prev": 0.0, "in_contact": False, "strikes": [], "window": None})
    T_world_tool = world.pose("tool")
    tool = st.info["tool"]
    pts = c.getContactPoints(world.body("tool"), world.body("bell"))
    face = other = 0.0
    if pts:
        T_tool_world = se3.inv(T_world_tool)
        top = conv_pose(world, "bell", st.info["man"])[2, 3] + st.info["man"].truth["top"]
        for pt in pts:
            a = _to_conv(tool, (T_tool_world @ np.append(pt[5], 1.0))[:3])
            if _in(tool.truth["strike"], a)[0] and pt[6][2] > top - 0.006 and pt[7][2] >= np.cos(np.deg2rad(knock.FACE_NORMAL_DEG)):
                face += pt[9]
            else:
                other += pt[9]
    dt = world.time_step
    log["peak_impulse"] = max(log.get("peak_impulse", 0.0), face * dt)
    log["other_impulse"] = max(log.get("other_impulse", 0.0), other * dt)
    log["face_steps"] = log.get("face_steps", 0) + (face > 0)
    if face > 0 and not ks["in_contact"]:
        ks["window"] = {"t0": log.get("t", 0.0), "speed": ks["vn_prev"], "impulse": 0.0}
        ks["strikes"].append(ks["window"])
    ks["in_contact"] = face > 0
    w = ks["window"]
    if w is not None and log.get("t", 0.0) - w["t0"] < knock.STRIKE_WINDOW_S - 1e-9:
        w["impulse"] += face * dt
    # the striking regions' fastest downward speed, for the next step
    v, om = c.getBaseVelocity(world.body("tool"))
    com = np.asarray(c.getBasePositionAndOrientation(world.body("tool"))[0])
    centres = tool.to_obj(np.array([(r["lo"] + r["hi"]) / 2 for r in _regions(tool.truth["strike"])]))
    P = centres @ T_world_tool[:3, :3].T + T_world_tool[:3, 3]
    ks["vn_prev"] = float(max(-(np.asarray(v) + np.cross(om, p - com))[2] for p in P))


def _knock_evaluate(world: Any, config: Any, log: dict, st: SubstituteTask) -> TrialResult:
    """Peak impulse of the striking region; success on a strike with the source's thresholds: run in at
    ``STRIKE_SPEED_M_S`` or faster, at least ``mass * STRIKE_SPEED_M_S`` within the window (the mass
    is the substitute's)."""
    from tooluse.plugins.tasks import knock

    peak = float(log.get("peak_impulse", 0.0))
    landed = log.get("face_steps", 0) > 0
    strikes = log.get("knock", {}).get("strikes", [])
    j_min = st.tool_mass * knock.STRIKE_SPEED_M_S
    good = [s for s in strikes if s["speed"] >= knock.STRIKE_SPEED_M_S and s["impulse"] >= j_min]
    best = max(strikes, key=lambda s: (s["speed"], s["impulse"]), default={"speed": 0.0, "impulse": 0.0})
    return TrialResult(peak, bool(landed and good), True,
                       {"landed": float(landed), "strikes": float(len(good)), "approach_speed_m_s": float(best["speed"]),
                        "strike_impulse_Ns": float(best["impulse"]), "other_impulse_Ns": float(log.get("other_impulse", 0.0))})


# ----------------------------------------------------------------------------- stir
# The stir is judged by the source task itself (``Stir.for_manipulandum``: the beads laid on the
# substitute's own floor, the tip, the beads and the circles judged against its own inside, with the
# source's thresholds: 100 % inside, the circles within 0.2, mixing index >= 0.6, every bead in), on the
# substitute's convex parts in the convention frame: what physics has, and the same criterion the CLI path
# (``tooluse eval --manipulandum``) uses. Only the tip the evaluator follows is the substitute tool's own.
def _stir_monitor(world: Any, log: dict, st: SubstituteTask) -> None:
    if log["component"] == "functional":
        tip = st.info["tool"].to_obj(st.info["tool"].truth["tip"])[0]
        log.setdefault("tips", []).append((world.pose("tool") @ np.append(tip, 1.0))[:3])


def stir_judge(man: SubObject) -> Any:
    """The source stir task judging ``man``'s own inside (its convex parts in the convention frame)."""
    return _task("stir").for_manipulandum(trimesh.util.concatenate(conv_parts(man)))


# ----------------------------------------------------------------------------- scoop
def _scoop_scene(world: Any, config: Any, st: SubstituteTask) -> dict:
    scene = st.task.build_scene(world, config) or {}
    world.remove("toy")
    man = st.info["man"]
    add_compound(world, "toy", man.parts, config.manipulandum_start.matrix() @ man.T_conv_obj, man.mass, (1.0, 0.85, 0.1, 1.0),
                 0.5, man.mesh())
    for _ in range(60):
        world.step()
    return scene


def _scoop_evaluate(world: Any, config: Any, log: dict, st: SubstituteTask) -> TrialResult:
    from tooluse.plugins.tasks import scoop

    T_tool = world.pose("tool")
    start_z = float(config.manipulandum_start.position[2])
    toy = conv_pose(world, "toy", st.info["man"])[:3, 3]
    tool = st.info["tool"]
    inside = lambda P: tool.truth["inside"](_to_conv(tool, (se3.inv(T_tool) @ np.c_[P, np.ones(len(P))].T).T[:, :3]))  # noqa: E731
    lifted = T_tool[2, 3] - scoop.lift_start(config.manipulandum_start.matrix())[2, 3] > 0.03
    toy_in = bool(lifted and inside(toy[None])[0] and toy[2] > start_z + 0.03)
    F = np.array([world.pose(n)[:3, 3] for n in log.get("scene", {}).get("filler", [])]).reshape(-1, 3)
    n_fill = int(np.sum(inside(F) & (F[:, 2] > scoop.TRAY_WALL_M + 0.005))) if lifted and len(F) else 0
    rating = 1.0 if toy_in else (0.5 if n_fill > 0 else 0.0)
    return TrialResult(rating, rating == 1.0, True, {"toy_lift_cm": (toy[2] - start_z) * 100.0, "filler_in_scoop": float(n_fill)})


# ----------------------------------------------------------------------------- cut
_LINES: dict[tuple[str, int], tuple[np.ndarray, np.ndarray]] = {}


def cut_line(man: SubObject, axis: int = 1, step: float = 0.001) -> tuple[np.ndarray, np.ndarray]:
    """The intended cut across the substitute's middle, along ``axis`` (1: the line x = 0 along y,
    the source's; 0: y = 0 along x): sample coordinates (K,) along it and the height of the top
    there (K,), found by casting rays down onto its mesh (open3d)."""
    if (man.name, axis) in _LINES:
        return _LINES[(man.name, axis)]
    from tooluse.core.substitution.segment import cast_rays

    m = conv_mesh(man)
    lo, hi = m.bounds
    u = np.arange(lo[axis] + step / 2, hi[axis], step)
    xy = np.zeros((len(u), 2))
    xy[:, axis] = u
    down = np.tile([0.0, 0.0, -1.0], (len(u), 1))
    t = cast_rays(m, np.c_[xy, np.full(len(u), hi[2] + 0.05)], down)["t_hit"].numpy()
    keep = np.isfinite(t)
    _LINES[(man.name, axis)] = u[keep], (hi[2] + 0.05 - t[keep]).astype(float)
    return _LINES[(man.name, axis)]


def cut_axes(man: SubObject) -> tuple[int, ...]:
    """The lines that cut the substitute in half: across its longer side; both on a square footprint."""
    ext = conv_mesh(man).extents
    if abs(ext[0] - ext[1]) <= 0.05 * max(ext[0], ext[1]):
        return (1, 0)
    return (1,) if ext[0] >= ext[1] else (0,)


def _edge_geometry(tool: SubObject) -> list[tuple[np.ndarray, np.ndarray, float, np.ndarray]]:
    """Each of the substitute blade's edges as the material needs it, in the tool's (object) frame:
    its ends, the blade's thickness there and the way the edge faces. The blade is the part whose
    surface is nearest the edge's middle; its thickness its least extent (the principal axes of its
    vertices), the edge faces away from the blade's centroid, across the edge and the thickness."""
    out = []
    parts = [m.copy().apply_transform(tool.T_conv_obj) for m in tool.parts]  # the convention frame, as the truth
    for a, b in tool.truth.get("edges", [tool.truth["edge"]]):
        a, b = np.asarray(a, float), np.asarray(b, float)
        mid = (a + b) / 2
        blade = min(parts, key=lambda m: float(np.min(np.linalg.norm(m.vertices - mid, axis=1))))
        V = np.asarray(blade.vertices) - blade.vertices.mean(axis=0)
        _, _, axes = np.linalg.svd(V, full_matrices=False)
        thin = axes[-1]
        ext = V @ thin
        u = (b - a) / np.linalg.norm(b - a)
        w = mid - np.asarray(blade.centroid)
        w = w - (w @ u) * u - (w @ thin) * thin
        outward = w / np.linalg.norm(w)
        R = tool.T_conv_obj[:3, :3].T  # convention -> object directions
        A, B = tool.to_obj(np.stack([a, b]))
        out.append((A, B, float(ext.max() - ext.min()), R @ outward))
    return out


def _beyond(V: np.ndarray, edges: np.ndarray, sign: float, h: float) -> np.ndarray:
    """The vertices of a convex piece cut by the plane ``sign * x = h`` on the side beyond it: the
    vertices there and where the edges cross the plane (their hull is the capped piece)."""
    d = sign * V[:, 0] - h
    i, j = edges[:, 0], edges[:, 1]
    cross = d[i] * d[j] < 0
    i, j = i[cross], j[cross]
    t = (d[i] / (d[i] - d[j]))[:, None]
    return np.vstack([V[d >= 0], V[i] + t * (V[j] - V[i])])


def _putty_of(man: SubObject) -> tuple[Any, tuple[Any, Any], np.ndarray, tuple[float, float, float]]:
    """The substitute manipulandum as the cut's material (:mod:`tooluse.plugins.tasks._putty`): the cells
    of its cross-section across the line x = 0 (the source's intended cut, along y), two convex end pieces
    of its own shape beyond the band. Returns the layout, the end pieces and the bounding box's centre
    and size (the layout's frame is the box centre, in the convention frame: the truth)."""
    from tooluse.plugins.tasks import _putty

    if 1 not in cut_axes(man):
        raise ValueError(f"{man.name}: the material's band runs across x; this object is longer along y")
    m = conv_mesh(man)
    lo, hi = m.bounds
    cb = (lo + hi) / 2
    cb[0] = 0.0  # the band is centred on the line x = 0 (the convention frame's), the box on it
    size = (2.0 * float(max(-lo[0], hi[0])), float(hi[1] - lo[1]), float(hi[2] - lo[2]))
    parts = conv_parts(man)

    def inside(yz: np.ndarray) -> np.ndarray:
        P = np.c_[np.zeros(len(yz)), yz] + cb
        P[:, 0] = 0.0
        return np.any([part.contains(P) for part in parts], axis=0)

    # the source's two columns of 5 mm cells across the line; where the cross-section needs more cells
    # than a pybullet body has links, cells larger by a millimetre at a time (the band never narrower
    # than the source's 10 mm, which the blade's kerf needs: one 5 mm column left a 1.5 mm play each
    # side of a 2 mm blade, and the blade's face then dragged the block along)
    for cell_m in np.arange(_putty.CELL_M, 0.0205, 0.001):
        lay = _putty.PuttyLayout(size, inside, _putty.BAND_COLS, float(cell_m))
        if len(lay.centres) + 1 <= _putty.MAX_LINKS:
            break
    h = lay.band_half_m
    ends = []
    for sign in (-1.0, 1.0):  # the pieces beyond x = -h and x = +h: the hull of the convex parts cut there
        verts = np.vstack([_beyond(q.vertices - cb, q.edges_unique, sign, h) for q in parts])
        ends.append(trimesh.convex.convex_hull(verts))
    return lay, (ends[0], ends[1]), cb, size


def _cut_scene(world: Any, config: Any, st: SubstituteTask) -> dict:
    """The table and the substitute manipulandum as the source cut's material: its own shape, the
    knife colliding with it, cells across the line that only the edge separates."""
    from tooluse.plugins.tasks import _putty, cut

    world.add_table()
    man = st.info["man"]
    if "putty_material" not in st.info:
        st.info["putty_material"] = _putty_of(man)
    lay, ends, cb, size = st.info["putty_material"]
    T = config.manipulandum_start.matrix()
    # the body's frame is the manipulandum's own (what perception estimates with its mesh), the layout
    # in the convention frame's box centre
    lay = _putty.build_putty(world, "putty", size, T @ se3.transform_from(p=cb), man.mass, friction=cut.PUTTY_FRICTION,
                             layout=lay, ends=ends, T_block_frame=se3.transform_from(p=-cb) @ man.T_conv_obj)
    return {"putty": "putty", "putty_layout": lay}


def _cut_monitor(world: Any, log: dict, st: SubstituteTask) -> None:
    """One step of the material (the substitute's edges separate cells where they are driven into
    them), then mark the line points an edge has reached 1 mm deep."""
    from tooluse.plugins.tasks import _putty

    state = log.get("cut_state")
    man, tool = st.info["man"], st.info["tool"]
    lay = log["scene"]["putty_layout"]
    if state is None:
        if "edges" not in st.info:
            st.info["edges"] = _edge_geometry(tool)
        edge = []
        for A, B, _, _ in st.info["edges"]:
            u = np.linspace(0.0, 1.0, int(np.linalg.norm(B - A) / 0.0005) + 1)
            edge.append(A[None] + u[:, None] * (B - A)[None])
        state = log["cut_state"] = {"done": np.zeros(len(cut_line(man, 1)[0]), bool), "edge": np.vstack(edge),
                                    "depth": 0.0, "material": _putty.CutState(np.zeros(len(lay.centres), bool))}
    _putty.cut_step_edges(world, "putty", "tool", lay, state["material"], st.info["edges"])
    T = se3.inv(conv_pose(world, "putty", man)) @ world.pose("tool")
    E = state["edge"] @ T[:3, :3].T + T[:3, 3]
    us, tops = cut_line(man, 1)
    P = E[np.abs(E[:, 0]) <= 0.0015]  # edge points on the line's plane
    if len(P):
        k = np.clip(np.searchsorted(us, P[:, 1]), 0, len(us) - 1)
        depth = tops[k] - P[:, 2]
        deep = (depth >= 0.001) & (np.abs(us[k] - P[:, 1]) <= 0.001)
        state["done"][k[deep]] = True
        state["depth"] = max(state["depth"], float(depth.max()))


def _cut_evaluate(world: Any, config: Any, log: dict, st: SubstituteTask) -> TrialResult:
    """The source cut's criteria on the substitute: the share of the line (x = 0, along y) reached 1 mm
    deep *and* parted under it (the top cell of that row separated), and success when the material is
    in two pieces, that share >= the source's threshold and the putty moved < 5 mm."""
    from tooluse.plugins.tasks import _putty

    man = st.info["man"]
    lay = log["scene"]["putty_layout"]
    state = log.get("cut_state") or {"done": np.zeros(len(cut_line(man, 1)[0]), bool), "depth": 0.0,
                                     "material": _putty.CutState(np.zeros(len(lay.centres), bool))}
    cb = st.info["putty_material"][2]
    us, tops = cut_line(man, 1)
    pts = np.c_[np.full(len(us), 1e-4), us - cb[1], tops - 0.001 - cb[2]]
    cut = state["done"] & _putty.parted_under(lay, state["material"].separated, pts)
    pct = 100.0 * float(np.mean(cut)) if len(cut) else 0.0
    two, details = _putty.material_details(lay, state["material"])
    moved = float(np.linalg.norm(conv_pose(world, "putty", man)[:3, 3] - config.manipulandum_start.position)) * 1000.0
    return TrialResult(pct, bool(two and pct >= CUT_SUCCESS_PCT and moved < 5.0), True,
                       {**details, "max_depth_mm": state["depth"] * 1000.0, "putty_moved_mm": moved})


ADAPTERS: dict[str, dict] = {
    "knock": {"monitor": _knock_monitor, "evaluate": _knock_evaluate, "man_body": "bell"},
    "stir": {"monitor": _stir_monitor, "judge": stir_judge},
    "push": {"man_body": "block", "evaluate": lambda world, config, log, st: st.task.evaluate(
        ConventionPoses(world, "block", st.info["man"].T_conv_obj), config, log)},
    "scoop": {"build_scene": _scoop_scene, "evaluate": _scoop_evaluate},
    "cut": {"build_scene": _cut_scene, "monitor": _cut_monitor, "evaluate": _cut_evaluate, "man_body": "putty"},
}


def held_points(task: str, tool: SubObject) -> tuple[np.ndarray, np.ndarray]:
    """The grasp cue of the tool alignment (``substitute_skill(..., held=)``): where the source tool is
    held (the flange origin of the task's first grasp, in the source tool's frame) and where the
    substitute is (the same of its own first grasp, in its frame). Both are known to whoever sets the
    robot to hold a tool; with them the alignment keeps the held end held (docs/star2.md)."""
    return se3.inv(_task(task).grasps()[0])[:3, 3], se3.inv(tool.grasps[0])[:3, 3]


def make_task(task: str, tool: SubObject, man: SubObject) -> SubstituteTask:
    """The built-in ``task`` with substitute ``tool`` and ``man`` in its scene and its measuring
    applied to their ground truth."""
    kw = ADAPTERS[task]
    judge = kw["judge"](man) if "judge" in kw else _task(task)
    return SubstituteTask(judge, tool.parts, tool.grasps, man.parts, kw.get("man_body"), None, tool.mass,
                          kw.get("build_scene"), kw.get("monitor"), kw.get("evaluate"), kw.get("add_tool"),
                          {"tool": tool, "man": man}, f"{task}: {tool.name} + {man.name}", man.T_conv_obj)


__all__ = ["ADAPTERS", "CUT_SUCCESS_PCT", "conv_mesh", "conv_parts", "conv_pose", "cut_axes", "cut_line", "held_points",
           "make_task", "source_meshes", "stir_judge"]

"""The substitute path of ``tooluse eval --tool MESH [--manipulandum MESH]`` (Star 2, issue 14).

The substitute is the body: physics simulates the substitute's own mesh (its convex parts; a
concave piece decomposed by CoACD, or V-HACD: :func:`convex_parts`), with a mass from its volume and a stated density
(:data:`TOOL_DENSITY_KG_M3`), held where the alignment puts it. Where a task's evaluator measures
a feature of the tool in the tool frame, the feature is taken from the substitute's geometry, not
the source's: the stir's tip (the substitute's point farthest along the source's tip direction),
the cut's edge (the substitute's points farthest along the edge's outward direction, as the
segment along the source edge's direction the material is cut by and the line mask follows) and
the knock's striking face (the substitute's highest points along the face normal across the
alignment's contact area on it) with the substitute's mass behind a strike. The task's own
thresholds judge it. Kept apart from ``eval.py`` so the substitute logic stays in one place.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Optional

from ..errors import DocumentError
from ..quiet import quiet_fd

#: the density a substitute tool given as a bare mesh is taken to have (kg/m3: hard wood or a
#: dense plastic); its mass is its volume times this
TOOL_DENSITY_KG_M3 = 700.0


#: how a concave piece of a substitute's mesh is cut into convex parts: ``"coacd"`` (CoACD, Wei et al.
#: 2022: cuts where the surface is concave and keeps a container's cavity open; the default) or
#: ``"vhacd"`` (pybullet's V-HACD, the default before issue 14's stop 19, used where coacd is not
#: installed). Measured on the generator's bowls, square boxes and mugs with
#: ``benchmarks/bench_container_parts.py`` (docs/status/i14.md, session 8)
DECOMPOSITION = "coacd"
#: CoACD's concavity threshold (its default) and seed (the same mesh gives the same parts)
COACD_THRESHOLD, COACD_SEED = 0.05, 0
#: a piece whose volume is at least this share of its hull's is taken as its hull
HULL_SHARE = 0.7

_PARTS: dict = {}


def _vhacd(mesh: Any) -> list:
    """pybullet's V-HACD parts of ``mesh`` (its default settings)."""
    import tempfile

    import pybullet as p
    import trimesh

    with tempfile.TemporaryDirectory() as tmp:
        src, dst = f"{tmp}/in.obj", f"{tmp}/out.obj"
        mesh.export(src)

        with quiet_fd(1):  # V-HACD prints its progress on descriptor 1 (also under a captured sys.stdout)
            cid = p.connect(p.DIRECT)
            try:
                p.vhacd(src, dst, f"{tmp}/log.txt", physicsClientId=cid)
            finally:
                p.disconnect(cid)
        out = trimesh.load(dst, force="scene", split_object=True, group_material=False)
        geoms = list(out.geometry.values()) if isinstance(out, trimesh.Scene) else [out]
        # V-HACD writes its hulls as one object: each is a connected piece of it
        return [c.convex_hull for g in geoms for c in g.split(only_watertight=False) if len(c.faces) >= 4]


def _coacd(mesh: Any) -> list:
    """CoACD's parts of ``mesh`` (:data:`COACD_THRESHOLD`, :data:`COACD_SEED`)."""
    import coacd
    import numpy as np
    import trimesh

    coacd.set_log_level("error")
    m = coacd.Mesh(np.asarray(mesh.vertices, dtype=float), np.asarray(mesh.faces, dtype=np.int64))
    with quiet_fd(1):
        out = coacd.run_coacd(m, threshold=COACD_THRESHOLD, seed=COACD_SEED)
    return [trimesh.Trimesh(v, f).convex_hull for v, f in out if len(f) >= 4]


def decomposition() -> str:
    """The decomposition :func:`convex_parts` uses: :data:`DECOMPOSITION`, or ``"vhacd"`` when coacd
    is not installed."""
    if DECOMPOSITION == "coacd":
        import importlib.util

        if importlib.util.find_spec("coacd") is None:
            return "vhacd"
    return DECOMPOSITION


def convex_parts(mesh: Any, method: str | None = None) -> list:
    """Convex pieces for pybullet. Each connected piece of ``mesh`` (a mug written as its cup and the
    three boxes of its handle has four) is its hull when that is nearly all of it (a volume at least
    :data:`HULL_SHARE` of its hull's), and otherwise cut into convex parts by ``method`` (default
    :func:`decomposition`): a concave piece's hull would fill it (before stop 19 a mug's cup, one of four
    pieces, was taken as its hull: a solid body, nothing to stir in). Of a mesh of several pieces, an
    open one (not a volume) is taken as its hull, as before. The same mesh gives the same parts; they
    are kept (by the mesh's vertices, faces and the method) for the next call."""
    import hashlib

    import numpy as np

    how = method or decomposition()
    if how not in ("coacd", "vhacd"):
        raise ValueError(f"convex_parts: method {how!r}: expected 'coacd' or 'vhacd'")
    key = (hashlib.sha256(np.ascontiguousarray(mesh.vertices, dtype=float).tobytes()
                          + np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes()).hexdigest(), how)
    if key not in _PARTS:
        pieces = [m for m in mesh.split(only_watertight=False) if len(m.faces) >= 4] or [mesh]
        out = []
        for m in pieces:
            hull = m.convex_hull
            if (m.is_volume and m.volume >= HULL_SHARE * hull.volume) or (not m.is_volume and len(pieces) > 1):
                out.append(hull)
            else:
                out += (_coacd(m) if how == "coacd" else _vhacd(m)) or [hull]
        _PARTS[key] = out
    return [m.copy() for m in _PARTS[key]]


def parts_volume(parts: list) -> float:
    """The volume of a union of convex parts (m3): the parts' volumes summed (their overlaps, a few
    mm3 where a handle meets a head, counted twice)."""
    return float(sum(abs(m.volume) for m in parts))


def substitute_edge(points: Any, edge: tuple, outward: Any, band_m: float = 0.0015) -> tuple:
    """The substitute's cutting edge in the tool frame: of ``points`` (K, 3), those within ``band_m``
    of the farthest along ``outward``, as a segment along the source ``edge``'s direction (its two
    extreme points there, at the band's mean height)."""
    import numpy as np

    P, n = np.asarray(points, float), np.asarray(outward, float)
    h = P @ n
    near = P[h >= h.max() - band_m]
    d = np.asarray(edge[1], float) - np.asarray(edge[0], float)
    d /= np.linalg.norm(d)
    u = near @ d
    base = near.mean(axis=0) - (near.mean(axis=0) @ d) * d
    return base + u.min() * d, base + u.max() * d


def substitute_thickness(points: Any, edge: tuple, outward: Any, band_m: float = 0.0015) -> float:
    """The substitute blade's thickness at its edge (m): the extent, across the blade (perpendicular to
    the edge and to ``outward``), of ``points`` within ``band_m`` of the farthest along ``outward``."""
    import numpy as np

    P, n = np.asarray(points, float), np.asarray(outward, float)
    h = P @ n
    near = P[h >= h.max() - band_m]
    d = np.asarray(edge[1], float) - np.asarray(edge[0], float)
    side = np.cross(n, d / np.linalg.norm(d))
    w = near @ (side / np.linalg.norm(side))
    return float(w.max() - w.min())


def substitute_face(points: Any, contact: Any, band_m: float = 0.004) -> tuple:
    """The substitute's striking face in the tool frame (its outward normal tool +z, the knock's):
    of ``points`` (K, 3) across the alignment's contact area ``contact`` (J, 3; its x-y extent, 5 mm
    around), those within ``band_m`` of the highest along +z. Returns its centre (3,) at that height
    and half its sides along tool x and y (2,)."""
    import numpy as np

    P, C = np.asarray(points, float), np.asarray(contact, float)
    lo, hi = C[:, :2].min(axis=0) - 0.005, C[:, :2].max(axis=0) + 0.005
    near = P[np.all((P[:, :2] >= lo) & (P[:, :2] <= hi), axis=1)]
    top = float(near[:, 2].max())
    f = near[near[:, 2] >= top - band_m, :2]
    a, b = f.min(axis=0), f.max(axis=0)
    return np.array([(a[0] + b[0]) / 2, (a[1] + b[1]) / 2, top]), (b - a) / 2


def substitute_tip(points: Any, tip: Any) -> Any:
    """The substitute's tip in the tool frame: its point farthest along the source tip's direction
    from the tool origin (the stir's spatula tip is on the tool's +z)."""
    import numpy as np

    P, t = np.asarray(points, float), np.asarray(tip, float)
    return P[int(np.argmax(P @ (t / np.linalg.norm(t))))]


def measured_task(task: Any, points: Any, contact: Any = None, mass: float | None = None) -> Any:
    """``task`` judging a substitute tool whose surface samples are ``points`` (tool frame): where its
    evaluator measures a feature of the tool, the substitute's own: the cut's edge and its thickness,
    the knock's striking face (from the alignment's ``contact`` area) and ``mass`` behind a strike. A
    copy of ``task``, or ``task`` itself when it measures no such feature (the stir's tip is followed
    by :class:`_SubstituteMeasure`'s monitor)."""
    import numpy as np

    if task.name == "cut" and hasattr(task, "edge"):  # the material and the line mask: the substitute's edge
        task = copy.copy(task)
        out = getattr(task, "edge_outward", np.array([0, 0, 1.0]))
        task.edge, task.edge_thickness_m = (substitute_edge(points, task.edge, out),
                                            substitute_thickness(points, task.edge, out))
    elif task.name == "knock" and hasattr(task, "face") and contact is not None and len(contact):
        # the substitute's own striking face, and its own mass behind a strike
        task = copy.copy(task)
        task.face, task.face_half_m = substitute_face(points, contact)
        task.strike_mass_kg = mass
    return task


class _SubstituteMeasure:
    """A wrapped task whose tool-frame features are the substitute's (see the module docstring)."""

    def __init__(self, task: Any, points: Any, contact: Any = None, mass: float | None = None) -> None:
        import numpy as np

        self.task = measured_task(task, points, contact, mass)
        self.tip = None
        if task.name == "stir":  # the tip the evaluator follows is the substitute's own
            task_mod = __import__(type(task).__module__, fromlist=["TIP_Z"])
            self.tip = substitute_tip(points, np.array([0.0, 0.0, float(task_mod.TIP_Z)]))

    def monitor(self, world: Any, log: dict, st: Any) -> None:
        if self.tip is None:
            return self.task.monitor(world, log)
        import numpy as np

        if log["component"] == "functional":
            log.setdefault("tips", []).append((world.pose("tool") @ np.append(self.tip, 1.0))[:3])
        return None


def own_frame(tk: Any, robot: Any, src_man: Any, sub_man: Any, man_parts: list, seed: int,
              perception: Any = None) -> tuple[Any, Any, dict]:
    """A manipulandum mesh in a frame of its own: ``(T_true, T_est, record)``. ``T_true``, the truth
    physics and the evaluators use: the body set down in its most probable stable pose at each start
    (:func:`~tooluse.core.substitution.frame.resting_frame`). ``T_est``, the method's: the up direction
    it sees the body resting in at trial 0's configuration (``perception``; without one, the body's
    pose in the simulator, ideal perception) and the two meshes
    (:func:`~tooluse.core.substitution.frame.estimate_frame`). ``record``: the estimate's yaw and
    scores, the stable pose's probability, and the estimate's error against the truth (for the report)."""
    import numpy as np

    from .. import se3
    from ..evaluation import trial_rng
    from ..substitution.evaluate import SubstituteTask
    from ..substitution.frame import estimate_frame, resting_frame, up_as_seen

    T_true, rec = resting_frame(src_man, man_parts, sub_man)
    look = SubstituteTask(tk, man_parts=man_parts, T_conv_man=T_true)
    cfg = look.sample_config(trial_rng(seed, tk.name, 0), robot.workspace)
    T_est, est = estimate_frame(src_man, sub_man, up_as_seen(look, cfg, perception))
    D = T_est @ se3.inv(T_true)
    rec.update(est, up_error_deg=float(np.degrees(np.arccos(np.clip(D[2, 2], -1.0, 1.0)))),
               origin_error_mm=float(np.linalg.norm(D[:3, 3]) * 1000.0))
    return T_true, T_est, rec


def substitute_runs(tk: Any, robot_name: str, trials: int, seed: int, baseline: bool, out: Path, given: Any,
                    tool: Path, manipulandum: Optional[Path], record: Any = None,
                    record_rate_hz: Optional[float] = 30.0, realism: Any = None,
                    perception: Any = None, man_frame: str = "own") -> tuple[list, Any, Any]:
    """The runs of ``tooluse eval --task T --tool MESH`` on one task plugin ``tk`` and robot: the
    method (the substitute skill) and, with ``baseline``, section 3.3.2's baseline (a random contact
    area and pose on the substitutes); returns the runs, the substitute result and the source skill.
    ``record(condition)``: trial index -> recording file for that condition (None: no recording).
    ``realism`` (a :class:`~tooluse.core.evaluation.realism.Realism`): the demonstrations taught with its
    noise; ``perception``: the back-end both conditions plan with (None: the true poses).

    ``man_frame``: the frame ``manipulandum``'s mesh is in. ``"own"`` (the default: a scan's, any
    origin and orientation): physics sets the body down at each start in its most probable stable pose
    (:func:`~tooluse.core.substitution.frame.resting_frame`: the truth the evaluator judges by), the
    method looks at it resting in trial 0's configuration (``up_as_seen``, with ``perception``), estimates
    its frame from that and the two meshes (``estimate_frame``), aligns and plans in the estimate; the
    record of both is ``res.manipulandum_frame``. ``"convention"``: the mesh is already in the task's
    convention frame (the source manipulandum's): placed and planned as given (before issue 14's stop 17).

    A task with ``for_manipulandum(mesh)`` (the stir's: the bowl's floor, rim and inner wall) judges
    the substitute manipulandum's body as physics has it (its convex parts: V-HACD puts a bowl's floor
    0.6-1.1 mm above the mesh's, and beads laid on the mesh's floor started inside it) where physics
    puts it in the convention frame (``T_true``); a task without it judges by its own source
    manipulandum's geometry."""
    import numpy as np

    from .. import se3
    from ..documents import ObjectRef, Skill
    from ..plugins import get_plugin_manager
    from ..substitution._geometry import load_mesh
    from ..substitution.evaluate import SubstituteTask, baseline_skill, evaluate_substitute
    from ..substitution.skill import substitute_skill, transform_skill
    from ..tristar import learn_skill
    from .substitute import MAN_FRAMES, _name, source_objects

    if tool is None:
        raise DocumentError("--manipulandum needs --tool (the substitute tool)")
    if man_frame not in MAN_FRAMES:
        raise DocumentError(f"--manipulandum-frame: expected one of {', '.join(MAN_FRAMES)}, got {man_frame!r}")
    sub_tool = load_mesh(tool, "--tool")
    sub_man = load_mesh(manipulandum, "--manipulandum") if manipulandum is not None else None
    from ..evaluation.realism import IDEAL, teach

    skill = given if given is not None else learn_skill(teach(tk.demonstrate(20, seed), realism or IDEAL, seed))
    src_tool, src_man = source_objects(skill, None, None)
    rb = get_plugin_manager().objects("robots")[robot_name].create()
    man_parts = convex_parts(sub_man) if sub_man is not None else None
    T_true, T_est, frame_rec = np.eye(4), None, None
    if sub_man is not None and man_frame == "own":
        T_true, T_est, frame_rec = own_frame(tk, rb, src_man, sub_man, man_parts, seed, perception)
    res = substitute_skill(skill, src_tool, sub_tool, src_man,
                           sub_man if T_est is None else sub_man.copy().apply_transform(T_est),
                           ObjectRef(name=_name(tool), mesh=str(tool)),
                           ObjectRef(name=_name(manipulandum), mesh=str(manipulandum)) if manipulandum else None, seed=seed)
    res.manipulandum_frame = frame_rec
    # the substitute's body is given the frame the alignment puts it in (the source tool's), so the
    # task's grasps apply there; its features are measured on its own geometry (_SubstituteMeasure)
    A = res.T_srctool_subtool
    parts = [m.copy().apply_transform(A) for m in convex_parts(sub_tool)]
    mass = parts_volume(parts) * TOOL_DENSITY_KG_M3
    import trimesh

    pts = trimesh.util.concatenate(parts).sample(4000) if len(parts) else np.zeros((0, 3))
    sub_contact = res.clouds["sub_tool"].points[res.tool.sub_contact] @ A[:3, :3].T + A[:3, 3]
    judge = tk
    own = getattr(tk, "for_manipulandum", None)  # the task judging the substitute manipulandum's own geometry
    if sub_man is not None and callable(own):  # its body as physics has it (the convex parts), where physics puts it
        judge = own(trimesh.util.concatenate([m.copy().apply_transform(T_true) for m in man_parts]))
    meas = _SubstituteMeasure(judge, np.vstack([pts] + [m.vertices for m in parts]), sub_contact, mass)
    wrapped = SubstituteTask(meas.task, parts, tk.grasps(), man_parts, tool_mass=mass,
                             monitor=meas.monitor if meas.tip is not None else None, T_conv_man=T_true)
    c_tool = res.clouds["src_tool"].points[res.src_tool_contact].mean(axis=0)
    method = transform_skill(skill, np.eye(4), res.T_srcman_subman, res.functional_scale, c_tool)
    method = res.skill.model_copy(update={"trajectory": method.trajectory, "contact": method.contact})

    def base(rng: np.random.Generator) -> Skill:
        sk = baseline_skill(res, rng)  # in the substitute's frame: bring it to the body's
        return transform_skill(sk, se3.inv(A), np.eye(4))

    task = tk.name
    rec = (lambda cond: None) if record is None else record
    runs = [evaluate_substitute(wrapped, rb, method, trials, seed, "method", image_dir=out / task / robot_name / "method",
                                record=rec("method"), record_rate_hz=record_rate_hz, perception=perception,
                                T_conv_man_est=T_est)]
    if baseline:
        runs.append(evaluate_substitute(wrapped, rb, method, trials, seed, "baseline", base,
                                        image_dir=out / task / robot_name / "baseline", record=rec("baseline"),
                                        record_rate_hz=record_rate_hz, perception=perception, T_conv_man_est=T_est))
    return runs, res, skill


__all__ = ["COACD_SEED", "COACD_THRESHOLD", "DECOMPOSITION", "HULL_SHARE", "TOOL_DENSITY_KG_M3", "convex_parts",
           "decomposition", "own_frame", "measured_task", "parts_volume", "substitute_edge", "substitute_face",
           "substitute_runs", "substitute_thickness", "substitute_tip"]

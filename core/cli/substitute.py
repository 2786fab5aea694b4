"""``tooluse substitute`` and ``tooluse show-alignment`` (Star 2), and the substitute path of
``tooluse eval``.

* ``tooluse substitute SKILL.json --tool MESH [--manipulandum MESH] -o SKILL2.json`` writes the
  skill adapted to the substitutes, with its alignment and contact area (``Skill.substitution``);
  ``--record FILE`` a recording of the alignment for ``tooluse view`` (the clouds and contact areas).
* ``tooluse show-alignment SKILL.json --tool MESH [--manipulandum MESH] -o OUT.png`` draws source
  and substitute point clouds, aligned (figure 3.9).

The source tool's and manipulandum's shapes come from ``--source-tool`` / ``--source-manipulandum``,
else from the skill's mesh paths, else from the task plugin named by the skill (its optional
``tool_mesh()`` / ``manipulandum_body()`` models, else a scan by simulated depth views of its bodies). ``--partial-view`` aligns the substitute tool from one simulated
depth view instead of its full model. A ``--manipulandum`` mesh is taken in a frame of its own (a
scan's) unless ``--manipulandum-frame convention``: its frame in the source's convention frame is
estimated (the up of its most probable stable pose and the two meshes,
:func:`~tooluse.core.substitution.frame.estimate_frame`) and ``substitute`` writes it in that frame beside
the skill (``SKILL2.manipulandum.obj``, the skill's manipulandum mesh). ``--held X,Y,Z`` tells the alignment where the robot will hold
the substitute (the grasp cue: orientations that put the held point away from where the source is held,
``--source-held`` or the task plugin's first grasp, are not considered). Exit 0 ok, 2 bad input (one
line on stderr, nothing written).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any, Optional

import typer

from ..errors import DocumentError, PluginError
from .tools import guarded

if TYPE_CHECKING:  # numpy and the document models load where a command runs, not for its --help
    from ..documents import Skill


def _skill(path: Path) -> Skill:
    from ..documents import Skill, load_document

    sk = load_document(path, Skill)
    if sk.content_hash is not None and not sk.verify_hash():
        raise DocumentError("content hash does not match the skill's content", file=str(path))
    return sk


def scanned_sources(task: Any, seed: int = 0) -> tuple[Any, Any]:
    """The source tool and manipulandum of a task plugin in their frames: the models the task
    offers (its optional ``tool_mesh()`` and ``manipulandum_body(scene)``), else point clouds
    (:class:`~tooluse.core.substitution.align.Cloud`) from simulated depth views of its bodies."""
    import numpy as np

    from .. import se3
    from ..evaluation import manipulandum_body
    from ..sim import World
    from ..substitution.align import Cloud
    from ..substitution.partial import scan_body

    tool_model = getattr(task, "tool_mesh", lambda: None)()
    world = World(kinematic=True)
    try:
        cfg = task.sample_config(np.random.default_rng(seed))
        scene = task.build_scene(world, cfg) or {}
        start = cfg.manipulandum_start.matrix()
        man, man_model = manipulandum_body(task, scene)
        if man not in world.bodies:
            man = min((n for n in world.bodies if n != "table"),
                      key=lambda n: np.linalg.norm(world.pose(n)[:3, 3] - start[:3, 3]))
        if man_model is None:
            # the scene puts the manipulandum at the start pose: its frame is where the task says it is
            D = np.linalg.inv(start) @ world.pose(man)
            pts = scan_body(world, man)
            man_model = Cloud.from_points((pts @ D[:3, :3].T + D[:3, 3])[::4])
        if tool_model is None:
            task.add_tool(world, se3.transform_from(p=[0.0, 0.0, 2.0]), "tool")
            tool_model = Cloud.from_points(scan_body(world, "tool")[::4])
    finally:
        world.close()
    return tool_model, man_model


def source_objects(skill: Skill, source_tool: Optional[Path], source_man: Optional[Path]) -> tuple[Any, Any]:
    """The source tool and manipulandum (meshes or scanned clouds), by the rule of the module docstring."""
    from ..substitution._geometry import load_mesh

    tool_path = source_tool or (Path(skill.tool.mesh) if skill.tool.mesh else None)
    man_path = source_man or (Path(skill.manipulandum.mesh) if skill.manipulandum.mesh else None)
    tool = load_mesh(tool_path, "source tool") if tool_path else None
    man = load_mesh(man_path, "source manipulandum") if man_path else None
    if tool is None or man is None:
        from ..plugins import get_plugin_manager

        tasks = get_plugin_manager().objects("tasks")
        if skill.task not in tasks:
            raise PluginError(f"the skill's source objects have no meshes and no task plugin named {skill.task!r} "
                              "can show them; give --source-tool and --source-manipulandum")
        t_cloud, m_cloud = scanned_sources(tasks[skill.task])
        tool = tool if tool is not None else t_cloud
        man = man if man is not None else m_cloud
    return tool, man


def parse_point(text: Optional[str], option: str) -> Any:
    """``"x,y,z"`` (metres) as a (3,) array, None for None; :class:`DocumentError` naming ``option``."""
    if text is None:
        return None
    import numpy as np

    try:
        p = np.array([float(v) for v in text.split(",")])
    except ValueError:
        p = np.zeros(0)
    if p.shape != (3,) or not np.all(np.isfinite(p)):
        raise DocumentError(f"{option}: expected three comma-separated numbers (metres), got {text!r}")
    return p


def source_held_point(skill: Skill) -> Any:
    """Where the robot holds the source tool, in its frame: the flange origin under the first grasp of
    the task plugin named by the skill; :class:`PluginError` when there is none (give --source-held)."""
    from .. import se3
    from ..plugins import get_plugin_manager

    tasks = get_plugin_manager().objects("tasks")
    if skill.task not in tasks:
        raise PluginError(f"--held: no task plugin named {skill.task!r} to say where the source tool is held; "
                          "give --source-held")
    return se3.inv(tasks[skill.task].grasps()[0])[:3, 3]


#: the frames ``--manipulandum-frame`` takes a manipulandum mesh in (the first: the default): ``own``, any
#: frame (a scan's), estimated; ``convention``, the task's convention frame (the source manipulandum's)
MAN_FRAMES = ("own", "convention")


def run_substitute(skill_path: Path, tool: Path, manipulandum: Optional[Path], source_tool: Optional[Path] = None,
                   source_man: Optional[Path] = None, partial: bool = False, seed: int = 0,
                   held: Any = None, source_held: Any = None, man_frame: str = "convention",
                   man_out: Optional[Path] = None) -> Any:
    """Load everything and align: the :class:`~tooluse.core.substitution.skill.SubstituteResult`.
    ``held`` (3,): where the robot will hold the substitute tool (its mesh frame, m), the alignment's
    grasp cue, with ``source_held`` where the source is held (default: the task plugin's first grasp).
    ``man_frame``: ``"own"``, the manipulandum mesh is in a frame of its own (a scan): the up it will
    stand in is its most probable stable pose's (:func:`~tooluse.core.substitution.frame.resting_rotation`;
    no scene to look at here), its frame is estimated from that and the two meshes (``estimate_frame``)
    and it is aligned in the estimate; ``man_out``: where to write it in that frame (the skill's
    manipulandum mesh then, the frame its poses are for); the record is ``res.manipulandum_frame``.
    ``"convention"``: the mesh is in the task's convention frame, aligned as given."""
    from ..documents import ObjectRef
    from ..substitution._geometry import load_mesh
    from ..substitution.align import Cloud
    from ..substitution.partial import depth_view
    from ..substitution.skill import substitute_skill

    if man_frame not in MAN_FRAMES:
        raise DocumentError(f"--manipulandum-frame: expected one of {', '.join(MAN_FRAMES)}, got {man_frame!r}")
    sk = _skill(skill_path)
    sub_tool = load_mesh(tool, "--tool")
    sub_man = load_mesh(manipulandum, "--manipulandum") if manipulandum is not None else None
    src_tool, src_man = source_objects(sk, source_tool, source_man)
    frame_rec = None
    if sub_man is not None and man_frame == "own":
        sub_man, frame_rec = _in_estimated_frame(src_man, sub_man)
        manipulandum = Path(man_out) if man_out is not None else manipulandum
    if partial:
        pts, eye = depth_view(sub_tool, seed=seed)
        sub_tool = Cloud.from_points(pts, viewpoint=eye)
    tool_ref = ObjectRef(name=_name(tool), mesh=str(tool))
    man_ref = ObjectRef(name=_name(manipulandum), mesh=str(manipulandum)) if manipulandum is not None else None
    cue = None
    if held is not None:
        cue = (source_held if source_held is not None else source_held_point(sk), held)
    elif source_held is not None:
        raise DocumentError("--source-held needs --held (where the substitute is held)")
    res = substitute_skill(sk, src_tool, sub_tool, src_man, sub_man, tool_ref, man_ref, seed=seed, held=cue)
    res.manipulandum_frame = frame_rec
    if frame_rec is not None and man_out is not None:
        sub_man.export(str(man_out))
    return res


def _in_estimated_frame(src_man: Any, sub_man: Any) -> tuple[Any, dict]:
    """A manipulandum mesh in a frame of its own, moved into the frame estimated for it (the source's
    convention frame) from the up of its most probable stable pose; and the estimate's record."""
    import numpy as np

    from ..substitution.frame import estimate_frame, resting_rotation

    R, prob = resting_rotation([sub_man], sub_man)  # its own hull and centre of mass (no decomposition needed)
    T, rec = estimate_frame(src_man, sub_man, R.T @ np.array([0.0, 0.0, 1.0]))
    rec.update(stable_probability=round(prob, 3), T_conv_mesh=np.round(T, 6).tolist())
    return sub_man.copy().apply_transform(T), rec


def record_alignment(res: Any, path: Path, title: str = "") -> Path:
    """A recording (``tooluse view``) of a substitution: the source tool's points (green) and the
    substitute's, aligned as they will be used (blue), their contact areas (dark green, red), the same
    for the manipulandum 0.4 m along +x when it was aligned, and the alignment's figures."""
    import numpy as np

    from ..recording import Recorder

    rec = Recorder("substitute", title or f"{res.skill.tool.name} for {res.source.tool.name}", rate_hz=None, contacts=False)
    panels = [("tool", res.clouds["src_tool"].points, res.clouds["sub_tool"].points, res.T_srctool_subtool,
               res.src_tool_contact, res.tool)]
    if res.manipulandum is not None:
        panels.append(("manipulandum", res.clouds["src_man"].points * res.functional_scale, res.clouds["sub_man"].points,
                       res.T_srcman_subman, res.src_man_contact, res.manipulandum))
    for k, (name, src, sub, T, s_idx, al) in enumerate(panels):
        off = np.array([0.4 * k, 0.0, 0.0])
        moved = sub @ T[:3, :3].T + T[:3, 3]
        for what, pts, rgb in (("source", src, (40, 170, 40)), ("substitute", moved, (40, 90, 230)),
                               ("source contact", src[s_idx], (0, 90, 0)), ("substitute contact", moved[al.sub_contact], (220, 0, 0))):
            if len(pts):
                rec.cloud(f"{name}/{what}", 0.0, pts + off, np.tile(rgb, (len(pts), 1)))
        rec.figures.update({f"{name}_step": al.step, f"{name}_score_mm": round(al.score * 1000, 2),
                            f"{name}_time_ms": round(al.time_s * 1000, 1)})
    rec.figures["functional_scale"] = round(float(res.functional_scale), 4)
    return rec.save(path)


def _name(path: Path) -> str:
    import re

    return re.sub(r"[^A-Za-z0-9_.+\-/ ]+", "-", path.stem)[:200] or "substitute"


def register(app: typer.Typer) -> None:
    """Add ``substitute`` and ``show-alignment`` to ``app``."""

    @app.command("substitute")
    @guarded
    def substitute(
        skill: Path = typer.Argument(..., metavar="SKILL", help="learned skill (tooluse.skill/1)"),
        tool: Path = typer.Option(..., "--tool", help="substitute tool mesh (OBJ, STL, PLY ...)"),
        manipulandum: Optional[Path] = typer.Option(None, "--manipulandum", help="substitute manipulandum mesh"),
        manipulandum_frame: str = typer.Option(
            "own", "--manipulandum-frame",
            help="own: the --manipulandum mesh is in any frame (a scan), its frame estimated; convention: the task's"),
        output: Path = typer.Option(..., "-o", "--output", help="where to write the substitute skill"),
        source_tool: Optional[Path] = typer.Option(None, "--source-tool", help="source tool mesh (default: the skill's)"),
        source_man: Optional[Path] = typer.Option(None, "--source-manipulandum", help="source manipulandum mesh"),
        partial_view: bool = typer.Option(False, "--partial-view", help="align from one simulated depth view of the tool"),
        seed: int = typer.Option(0, "--seed", help="random seed"),
        record: Optional[Path] = typer.Option(None, "--record", help="record the alignment for tooluse view (FILE)"),
        held: Optional[str] = typer.Option(
            None, "--held", metavar="X,Y,Z", help="where the robot will hold the substitute (its mesh frame, m): the held end stays held"),
        source_held: Optional[str] = typer.Option(
            None, "--source-held", metavar="X,Y,Z", help="where the source tool is held (default: the task plugin's first grasp)"),
    ) -> None:
        """Adapt a learned skill to a substitute tool (and manipulandum) by aligning them to the source's."""
        from ..documents import dump_document

        man_out = output.with_name(output.stem + ".manipulandum.obj") if manipulandum is not None else None
        res = run_substitute(skill, tool, manipulandum, source_tool, source_man, partial_view, seed,
                             parse_point(held, "--held"), parse_point(source_held, "--source-held"),
                             manipulandum_frame, man_out)
        dump_document(res.skill, output)
        if res.manipulandum_frame is not None:
            typer.echo(f"manipulandum: its frame estimated (up from its most probable stable pose, yaw "
                       f"{res.manipulandum_frame['yaw_deg']:.1f} deg); the mesh in that frame -> {man_out}")
        if record is not None:
            record_alignment(res, record)
        s = res.skill.substitution
        man = f"; manipulandum {s.manipulandum.method}" + (f" ({s.manipulandum.step})" if s.manipulandum.step else "")
        typer.echo(f"{s.tool.name}: {s.tool.step} step, score {s.tool.score_m * 1000:.1f} mm{man}; functional scale "
                   f"{s.functional_scale:.2f}; {s.time_s:.2f} s -> {output}")

    @app.command("show-alignment")
    @guarded
    def show_alignment(
        skill: Path = typer.Argument(..., metavar="SKILL", help="learned skill (tooluse.skill/1)"),
        tool: Path = typer.Option(..., "--tool", help="substitute tool mesh"),
        manipulandum: Optional[Path] = typer.Option(None, "--manipulandum", help="substitute manipulandum mesh"),
        manipulandum_frame: str = typer.Option(
            "own", "--manipulandum-frame",
            help="own: the --manipulandum mesh is in any frame (a scan), its frame estimated; convention: the task's"),
        output: Path = typer.Option(..., "-o", "--output", help="PNG to write"),
        source_tool: Optional[Path] = typer.Option(None, "--source-tool", help="source tool mesh (default: the skill's)"),
        source_man: Optional[Path] = typer.Option(None, "--source-manipulandum", help="source manipulandum mesh"),
        partial_view: bool = typer.Option(False, "--partial-view", help="align from one simulated depth view of the tool"),
        seed: int = typer.Option(0, "--seed", help="random seed"),
    ) -> None:
        """Draw source and substitute point clouds, aligned, to a PNG (like figure 3.9)."""
        from ..substitution.plot import plot_alignment

        if output.suffix.lower() != ".png":
            raise DocumentError(f"-o: expected a .png file, got {output.name!r}")
        res = run_substitute(skill, tool, manipulandum, source_tool, source_man, partial_view, seed,
                             man_frame=manipulandum_frame)
        plot_alignment(res, output, f"{res.skill.task}: {res.skill.tool.name} for {res.source.tool.name}")
        typer.echo(f"alignment picture -> {output}")


__all__ = ["MAN_FRAMES", "parse_point", "register", "run_substitute", "scanned_sources", "source_held_point", "source_objects"]


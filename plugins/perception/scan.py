"""``tooluse scan``: the robot scans an object into a 3-D model (see :mod:`._scan`).

``tooluse scan --object MESH --robot ur5e -o MODEL.ply [--steps 12 --seed 0 --refine-axis] [--record FILE]``

The object (any mesh trimesh reads, metres) is simulated in the robot's grasp; the command
writes the scanned, meshed model and prints its Chamfer distance to the true mesh. ``--record FILE``
writes a recording for ``tooluse view``: both scans view by view (the arm turning the object, the
camera, its colour images and the points kept from each view) with the figures.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import typer

from tooluse.core.hookspecs import hookimpl

scan_app = typer.Typer(help="Scan an object held by a simulated robot into a mesh (section 3.2.2).",
                       invoke_without_command=True, no_args_is_help=False)


@scan_app.callback(invoke_without_command=True)
def scan(
    object_mesh: Path = typer.Option(..., "--object", help="mesh file of the object to scan (metres)"),
    robot: str = typer.Option("ur5e", "--robot", help="robot plugin name"),
    out: Path = typer.Option(..., "-o", "--out", help="the model to write (.ply, .obj or .stl)"),
    steps: int = typer.Option(12, "--steps", help="views per turn (each of the two scans)"),
    seed: int = typer.Option(0, "--seed", help="random seed (sensor noise, axis error)"),
    refine_axis: bool = typer.Option(False, "--refine-axis/--no-refine-axis",
                                     help="refine the turning axis (BFGS; off by default: it measured worse)"),
    record: Path = typer.Option(None, "--record", help="record both scans for tooluse view (FILE)"),
) -> None:
    """Two turns of the held object before a depth camera, registered and meshed."""
    import trimesh

    from tooluse.core.errors import ToolUseError
    from tooluse.core.plugins import get_plugin_manager

    from ._mesh import chamfer_mm
    from ._scan import default_grasps, scan_object

    try:
        if not 4 <= steps <= 72:
            raise ToolUseError(f"--steps: expected 4 to 72, got {steps}")
        if out.suffix.lower() not in (".ply", ".obj", ".stl"):
            raise ToolUseError(f"-o: expected a .ply, .obj or .stl file, got {out.name!r}")
        try:
            mesh = trimesh.load(str(object_mesh), force="mesh")
        except Exception as exc:  # trimesh raises many types for bad files
            raise ToolUseError(f"cannot read mesh: {exc}", file=str(object_mesh)) from None
        if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
            raise ToolUseError("expected a non-empty triangle mesh", file=str(object_mesh))
        if not 0.01 <= float(max(mesh.extents)) <= 0.4:
            raise ToolUseError(f"object size {max(mesh.extents):.3f} m: expected 0.01 to 0.4 m (metres?)",
                               file=str(object_mesh))
        rb = get_plugin_manager().get("robots", robot).create()
        rec = None
        if record is not None:
            from tooluse.core.recording import Recorder

            rec = Recorder("scan", f"scan of {object_mesh.name} by {robot}", rate_hz=None, contacts=False)
        res = scan_object(mesh, rb, steps=steps, seed=seed, refine_axis=refine_axis, recorder=rec)
    except ToolUseError as exc:
        typer.echo(f"error: {exc}", err=True)
        raise typer.Exit(exc.exit_code)
    out.parent.mkdir(parents=True, exist_ok=True)
    res.mesh.export(str(out))
    true = mesh.copy()
    true.apply_transform(res.T_model_flange @ default_grasps(mesh)[0])
    chamfer = chamfer_mm(res.mesh, true)
    if rec is not None:
        rec.figures.update({"object": object_mesh.name, "robot": robot, "chamfer_mm": chamfer,
                            "vertices": len(res.mesh.vertices), **res.details})
        rec.save(record)
    typer.echo(f"wrote {out}: {len(res.mesh.vertices)} vertices, {len(res.mesh.faces)} faces; "
               f"Chamfer distance to the true mesh {chamfer:.2f} mm; "
               f"scan registration error {res.details['registration_error_mm']:.1f} mm, "
               f"{res.details['registration_error_deg']:.1f} deg" + (f"; recording -> {record}" if record else ""))


@hookimpl
def tooluse_cli() -> list[tuple[str, Any]]:
    """The ``scan`` command."""
    return [("scan", scan_app)]


@hookimpl
def tooluse_perception() -> list[Any]:
    """No pose back-end here (scanning makes models, see ``rgbd`` for poses)."""
    return []

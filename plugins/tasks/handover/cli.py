"""``tooluse handover``: hand a tool to a person the way the next task needs it, in simulation, and
let a simulated person take it and do the task.

Exit codes: 0 done; 1 the robot cannot grasp or present the tool (:class:`TaskFailed`); 2 bad
input (unknown task, tool, robot, unreadable pose or mesh), one line on stderr, nothing written.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Optional

import typer

from tooluse.core.clitools import quiet_fd
from tooluse.core.errors import DocumentError

app = typer.Typer(help="Hand a tool to a person the way the next task needs it (task-oriented handover).",
                  invoke_without_command=True, no_args_is_help=False, pretty_exceptions_enable=False,
                  add_completion=False)


class HandoverInputError(DocumentError):
    """A command-line input of ``tooluse handover`` that cannot be used."""


def _run(task: str, tool: str, robot: str, manipulandum_pose: Optional[Path], xylophone: Optional[str],
         as_json: bool, out: Path, method: str, use: bool = True, record: Optional[Path] = None) -> None:
    from tooluse.core.documents import Pose, load_document  # (numpy, the models, trimesh: not for --help)

    from .alignment import METHODS
    from .run import run_handover, summary
    from .tools import XYLO_ORIENTATIONS

    if xylophone is not None and xylophone not in XYLO_ORIENTATIONS:
        raise HandoverInputError(f"--xylophone: expected one of {', '.join(XYLO_ORIENTATIONS)}, got {xylophone!r}")
    if xylophone is not None and task != "knock":
        raise HandoverInputError(f"--xylophone is a manipulandum for the knock task, not for {task!r}")
    if xylophone is not None and manipulandum_pose is not None:
        raise HandoverInputError("give either --manipulandum-pose or --xylophone, not both")
    if method not in METHODS:
        raise HandoverInputError(f"--alignment: expected one of {', '.join(METHODS)}, got {method!r}")
    T_world_man = load_document(manipulandum_pose, Pose).matrix() if manipulandum_pose is not None else None
    with quiet_fd(1):  # pybullet writes "argv[0]=" to file descriptor 1 on every connection
        plan = run_handover(task, tool, robot, T_world_man, xylophone, out_dir=out, method=method, use=use, record=record)
    result = summary(plan)
    if as_json:
        typer.echo(json.dumps(result, sort_keys=True))
        return
    typer.echo(f"{plan.tool.name} for {task} on {plan.robot.name} (alignment: {plan.alignment.method})")
    if use:
        typer.echo(f"{'':10s} {'wrist rot. (deg)':>17s} {'wrist transl. (m)':>18s} {'RULA take':>10s} {'RULA task':>10s} "
                   f"{'task':>5s}  picture")
    else:
        typer.echo(f"{'':10s} {'aim rot. (deg)':>15s}  picture")
    for c in (plan.ours, plan.baseline):
        exact = "" if c.presentation.exact else "  (orientation not reachable exactly)"
        if not use:
            typer.echo(f"{c.name:10s} {c.adjustment.rotation_deg:15.1f}  {c.picture}{exact}")
            continue
        d = result[c.name]
        cell = lambda v, f: "-" if v is None else format(v, f)  # noqa: E731
        ok = "ok" if d["task_success"] else "fail"
        typer.echo(f"{c.name:10s} {cell(d['wrist_rotation_deg'], '17.1f')} {cell(d['wrist_translation_m'], '18.3f')} "
                   f"{cell(d['rula_take'], '10d')} {cell(d['rula_task'], '10d')} {ok:>5s}  {c.picture}{exact}"
                   + (f"\n{'':10s} {d['reason']}" if d["reason"] else ""))
    if record is not None:
        from tooluse.core.recording import recording_path

        typer.echo("recordings -> " + ", ".join(recording_path(str(record), c.name) for c in (plan.ours, plan.baseline)))


@app.callback(invoke_without_command=True)
def handover(
    task: str = typer.Option(..., "--task", help="the next task (a task plugin, e.g. stir, push, knock)"),
    tool: str = typer.Option(..., "--tool", help="a built-in tool (spoon, screwdriver) or a mesh file (metres)"),
    robot: str = typer.Option("ur5e", "--robot", help="robot plugin (ur5e, baxter, youbot)"),
    manipulandum_pose: Optional[Path] = typer.Option(None, "--manipulandum-pose",
                                                     help="POSE.json: where the task's manipulandum is (world)"),
    xylophone: Optional[str] = typer.Option(None, "--xylophone", help="knock a xylophone bar: flat or upright"),
    as_json: bool = typer.Option(False, "--json", help='print {"ours": {...}, "baseline": {...}} only'),
    out: Path = typer.Option(Path("handover-out"), "--out", help="folder for the receiver's-view pictures"),
    alignment: str = typer.Option("star2", "--alignment", help="tool alignment: star2 or stand-in"),
    use: bool = typer.Option(True, "--use/--no-use", help="let the simulated person take the tool and do the task"),
    record: Optional[Path] = typer.Option(None, "--record", help="record each condition for tooluse view (FILE-ours, FILE-baseline)"),
) -> None:
    """Grasp the tool, present it for the task, render the receiver's view; then a simulated person
    takes it and does the task in physics: their wrist's motion from taking to the task's contact
    pose, RULA, and whether the task succeeded, ours against the baseline."""
    from tooluse.core.clitools import guarded

    guarded(_run)(task, tool, robot, manipulandum_pose, xylophone, as_json, out, alignment, use, record)

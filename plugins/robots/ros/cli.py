"""``tooluse run`` and ``tooluse record``: a skill on a real arm through ROS, and kinesthetic teaching.

Exit codes: 0 done (or previewed with ``--dry-run``), 1 refused by a safety check, not confirmed,
stopped or the driver lost (one line on stderr), 2 bad input.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Optional

import numpy as np
import typer

from tooluse.core.clitools import fail, guarded

# a group with a positional argument: let options follow it (click groups stop at the first positional)
run_app = typer.Typer(help="Run a skill on a real arm through ROS, after a preview and safety checks.",
                      add_completion=False, context_settings={"allow_interspersed_args": True})
record_app = typer.Typer(help="Teach by moving the arm: keyframes from joint states and forward kinematics.",
                         add_completion=False)


def parse_params(items: list[str]) -> dict[str, Any]:
    """``KEY=VALUE`` pairs; values are JSON when they parse as JSON, else strings."""
    from tooluse.core.errors import DocumentError

    out: dict[str, Any] = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise DocumentError(f"--robot-param: expected KEY=VALUE, got {item!r}")
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            out[key.strip()] = value
    return out


def _grasp(path: Optional[Path]) -> Any:
    if path is None:
        return None
    from tooluse.core.documents import Pose, load_document

    return load_document(path, Pose).matrix()


ROBOT = typer.Option(..., "--robot", help="ros1:baxter, ros1:youbot, ros1:ur5e, ros2:ur5e, ros1:urdf, ros2:urdf, "
                                          "or ros1:/ros2: + any robot plugin")
PARAM = typer.Option(None, "--robot-param", help="KEY=VALUE for the back-end (arm=left, action=/..., "
                                                 "joint_states=/..., joint_names=a,b,..., master_uri=..., domain_id=N, tf_base=FRAME)")


@run_app.callback(invoke_without_command=True)
@guarded
def run_cmd(
    source: Path = typer.Argument(..., metavar="SKILL", help="skill (tooluse.skill/1), or a tooluse.trajectory/1 with joints"),
    config: Optional[Path] = typer.Option(None, "--config", help="task configuration (tooluse.task-config/1)"),
    robot: str = ROBOT,
    robot_param: Optional[list[str]] = PARAM,
    grasp: Optional[Path] = typer.Option(None, "--grasp", help="grasp T_flange_tool (pose JSON); default 10 cm along flange z"),
    speed: float = typer.Option(0.1, "--speed", help="fraction of the velocity and acceleration limits"),
    start_speed: float = typer.Option(0.05, "--start-speed", help="fraction of the limits for the move to the start"),
    max_flange_speed: float = typer.Option(0.1, "--max-flange-speed", help="flange speed cap, m/s"),
    workspace_margin: float = typer.Option(0.05, "--workspace-margin", help="m the flange may leave the workspace box by"),
    max_tracking_error_deg: float = typer.Option(5.0, "--max-tracking-error-deg", help="stop above this joint tracking error"),
    state_timeout: float = typer.Option(0.3, "--state-timeout", help="stop when no joint state arrived for this long, s"),
    connect_timeout: float = typer.Option(10.0, "--connect-timeout", help="s to wait for the driver"),
    preview_dir: Path = typer.Option(Path("tooluse-run"), "--preview-dir", help="folder for the preview and the run report"),
    yes: bool = typer.Option(False, "--yes", help="do not ask for confirmation"),
    dry_run: bool = typer.Option(False, "--dry-run", help="stop after the preview and the checks"),
    learner: str = typer.Option("tristar", "--learner", help="learner plugin"),
    record: Optional[Path] = typer.Option(None, "--record", help="record the run (joint states received) for tooluse view (FILE)"),
    camera: Optional[list[str]] = typer.Option(None, "--camera", help="/NS[=POSE.json|=tf|=tf:FRAME]: perceive the "
                                               "manipulandum's start through the depth camera on NS/depth/image_rect + "
                                               "NS/depth/camera_info, its optical frame at POSE (world) or, without a "
                                               "file, from tf (/tf_static, /tf): the CameraInfo's frame (or FRAME) in the "
                                               "robot's base frame (--robot-param tf_base=...); repeatable"),
    camera_timeout: float = typer.Option(10.0, "--camera-timeout", help="s to wait for a depth frame (and its tf)"),
    perceive_grasp: bool = typer.Option(False, "--perceive-grasp", help="after the preview and confirmation, show the "
                                        "held tool to the --camera s from several wrist views (each move checked "
                                        "like any motion), estimate the grasp, and plan the run with it"),
) -> None:
    """Preview, check, confirm, move to the start slowly and run a skill on a real arm."""
    from .profiles import resolve
    from .run import Refused, RunOptions, RunReport, execute_run, plan_run, record_run

    opts = RunOptions(speed=speed, start_speed=start_speed, max_flange_speed=max_flange_speed,
                      workspace_margin=workspace_margin, max_tracking_error_rad=float(np.deg2rad(max_tracking_error_deg)),
                      state_timeout_s=state_timeout)
    opts.check()
    G = _grasp(grasp)
    from .perceive import parse_camera

    cams = [parse_camera(c) for c in camera or []]  # bad input before anything is connected
    if perceive_grasp and not cams:
        raise fail("--perceive-grasp needs a --camera to see the tool", 2)
    rb = resolve(robot, **parse_params(robot_param or []))
    rb.connect(connect_timeout)
    try:
        if cams:
            from .perceive import perceive_for_run
            from .run import DEFAULT_GRASP

            config, seen, cams = perceive_for_run(rb, source, config, DEFAULT_GRASP if G is None else G, cams, camera_timeout)
            Path(preview_dir).mkdir(parents=True, exist_ok=True)
            (Path(preview_dir) / "perception.json").write_text(json.dumps(seen, indent=1))
            typer.echo(f"perceived {seen['manipulandum']} at {np.round(seen['perceived_start']['position'], 4).tolist()} "
                       f"(score {seen['score']:.2f}, {seen['time_s']:.1f} s; configured "
                       f"{np.round(seen['configured_start']['position'], 4).tolist()})")
        plan = plan_run(rb, source, config, G, opts, preview_dir, learner)
        typer.echo(f"preview: {plan.preview.get('picture')}, {plan.preview.get('joints_plot')}, {plan.preview.get('joints')}")
        typer.echo(f"move to start {plan.approach.duration:.1f} s at {start_speed:g} of the limits, then "
                   f"{len(plan.motion.t)} waypoints in {plan.motion.duration:.1f} s at {speed:g}")
        if plan.refused:
            raise Refused(plan.reason(), robot=rb.name)
        if dry_run:
            typer.echo("dry run: all checks passed; nothing moved" + (" (the grasp views were not taken)" if perceive_grasp else ""))
            return
        if not yes:
            try:
                ok = typer.confirm(f"Move {rb.name} now?", default=False)
            except typer.Abort:
                ok = False
            if not ok:
                raise fail("not confirmed: nothing moved", 1)
        if perceive_grasp:
            plan = _perceived_grasp_plan(rb, plan, cams, opts, camera_timeout, source, preview_dir, learner)
        report = RunReport()
        try:
            execute_run(plan, opts, report)
        finally:
            _write_report(preview_dir, rb, report)
            if record is not None:
                record_run(plan, report, record)
                typer.echo(f"recording -> {record}")
        m = report.motion
        typer.echo(f"done on {rb.name}: largest tracking error {np.rad2deg(m.max_tracking_error_rad):.2f} deg, "
                   f"first motion {1000 * ((m.first_motion_at or m.sent_at) - m.sent_at):.0f} ms after sending")
    finally:
        rb.disconnect()


def _perceived_grasp_plan(rb: Any, plan: Any, cams: list[Any], opts: Any, timeout: float, source: Path,
                          preview_dir: Path, learner: str) -> Any:
    """The grasp seen from the wrist views (:mod:`.grasp`), then the run planned, checked and
    previewed again with it; refused plans raise."""
    from tooluse.core.documents import Pose

    from .grasp import perceive_grasp
    from .run import Refused, plan_run

    if plan.task is None:
        raise fail("--perceive-grasp needs a skill (its task's tool), not a trajectory", 2)
    G_seen, rec = perceive_grasp(rb, plan.task, plan.config, plan.grasp, cams, opts, timeout)
    (Path(preview_dir) / "grasp.json").write_text(json.dumps(rec, indent=1))
    p, g = Pose.from_matrix(G_seen), Pose.from_matrix(plan.grasp)
    typer.echo(f"perceived grasp at {np.round(p.position, 4).tolist()} (given {np.round(g.position, 4).tolist()}; "
               f"{sum('score' in v for v in rec['views'])} of {len(rec['views'])} views, {rec['time_s']:.1f} s)")
    plan = plan_run(rb, source, plan.config, G_seen, opts, preview_dir, learner)
    if plan.refused:
        raise Refused(plan.reason() + " (planned with the perceived grasp)", robot=rb.name)
    return plan


def _write_report(folder: Path, rb: Any, report: Any) -> None:
    def f(r: Any) -> Any:
        return None if r is None else {"sent_at": r.sent_at, "first_motion_at": r.first_motion_at,
                                       "finished_at": r.finished_at, "max_tracking_error_rad": r.max_tracking_error_rad}

    Path(folder).mkdir(parents=True, exist_ok=True)
    (Path(folder) / "run.json").write_text(json.dumps({
        "robot": rb.name, "approach": f(report.approach), "motion": f(report.motion),
        "stop_reason": report.stop_reason, "stopped_at": report.stopped_at, "written_at": time.time()}, indent=1))


@record_app.callback(invoke_without_command=True)
@guarded
def record_cmd(
    robot: str = ROBOT,
    robot_param: Optional[list[str]] = PARAM,
    grasp: Path = typer.Option(..., "--grasp", help="grasp T_flange_tool of the held tool (pose JSON)"),
    output: Path = typer.Option(..., "-o", "--output", help="demonstrations file to write (tooluse.demonstrations/1)"),
    task: str = typer.Option(..., "--task", help="task name (push, scoop, ...)"),
    tool: str = typer.Option("tool", "--tool", help="tool name"),
    manipulandum: str = typer.Option("object", "--manipulandum", help="manipulandum name"),
    pose_topic: Optional[str] = typer.Option(None, "--pose-topic", help="geometry_msgs/PoseStamped of the manipulandum "
                                                                          "(any tracker); else poses are typed in"),
    demonstrations: int = typer.Option(1, "--demonstrations", help="how many demonstrations to record"),
    connect_timeout: float = typer.Option(10.0, "--connect-timeout", help="s to wait for the driver"),
) -> None:
    """Move the arm by hand (zero-gravity / freedrive); Enter records a keyframe, '.' ends a demonstration."""
    from .profiles import resolve
    from .record import Recorder

    rb = resolve(robot, **parse_params(robot_param or []))
    rb.connect(connect_timeout)
    try:
        rec = Recorder(rb, _grasp(grasp), pose_topic)
        doc = rec.record(task, tool, manipulandum, demonstrations, prompt=typer.echo, read=input)
        from tooluse.core.documents import dump_document

        dump_document(doc, output)
        n = sum(len(d.tool_keyframes) for d in doc.demonstrations)
        typer.echo(f"recorded {len(doc.demonstrations)} demonstration(s), {n} keyframes -> {output}")
    finally:
        rb.disconnect()

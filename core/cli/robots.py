"""``tooluse robots`` and ``tooluse robot NAME fk|ik``: robot plugins from the command line.

The core CLI calls :func:`register` on its typer app. Poses are printed in the robot's base
frame as ``{"position": [x, y, z], "quaternion": [x, y, z, w]}``; joints in radians. Bad input
exits with code 2 and a one-line reason on stderr.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any, Optional

import typer

from ..errors import DocumentError, ToolUseError

if TYPE_CHECKING:
    import numpy as np


def _robot(name: str, arm: Optional[str], params: Optional[dict] = None) -> Any:
    from ..plugins import get_plugin_manager

    factory = get_plugin_manager().get("robots", name)
    if name == "urdf" and not params:
        raise DocumentError("robot urdf needs --urdf FILE --flange LINK (before fk or ik)")
    return factory.create(**({"arm": arm} if arm else {}), **(params or {}))


def _urdf_params(urdf: Optional[Path], flange: Optional[str], home: Optional[str]) -> dict:
    """The ``urdf`` factory's parameters from ``--urdf``, ``--flange`` and ``--home``."""
    import numpy as np
    if urdf is None and flange is None and home is None:
        return {}
    if urdf is None or flange is None:
        raise DocumentError("--urdf FILE and --flange LINK go together (the urdf robot needs both)")
    params: dict = {"path": str(urdf), "flange_link": flange}
    if home is not None:
        try:
            params["home"] = [float(x) for x in home.split(",")]
        except ValueError:
            raise DocumentError(f"--home: expected comma-separated joint values (radians), got {home!r}") from None
        if not np.all(np.isfinite(params["home"])):
            raise DocumentError(f"--home: expected finite joint values (radians), got {home!r}")
    return params


def _fail(exc: ToolUseError) -> None:
    typer.echo(f"error: {exc}", err=True)
    raise typer.Exit(exc.exit_code)


def _joints(text: str, dof: int, option: str = "--joints") -> np.ndarray:
    import numpy as np
    try:
        q = np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise DocumentError(f"{option}: expected {dof} comma-separated numbers (radians), got {text!r}") from None
    if q.shape != (dof,) or not np.all(np.isfinite(q)):
        raise DocumentError(f"{option}: expected {dof} finite numbers (radians), got {text!r}")
    return q


ARM = typer.Option(None, "--arm", help="Arm of a two-armed robot (baxter: left or right).")


def register(app: typer.Typer) -> None:
    """Add the ``robots`` and ``robot`` commands to ``app``."""
    # options of NAME (--urdf, --flange, --home) may come after it, before fk|ik; the sub-command's
    # own options pass through to it
    robot_app = typer.Typer(help="Forward and inverse kinematics of one robot plugin.", no_args_is_help=True,
                            context_settings={"allow_interspersed_args": True, "ignore_unknown_options": True})

    @app.command("robots")
    def robots(as_json: bool = typer.Option(False, "--json", help="print one JSON object instead of the table")) -> None:
        """List robot plugins: name, degrees of freedom, where the numbers came from."""
        from ..plugins import get_plugin_manager
        from .light import print_robots, robot_list  # also answered before typer loads (light.answer)

        print_robots(robot_list(get_plugin_manager()), as_json)

    @robot_app.command("fk")
    def fk(ctx: typer.Context,
           joints: str = typer.Option(..., "--joints", help="Comma-separated joint values, radians."),
           arm: Optional[str] = ARM) -> None:
        """Print the flange pose (base frame) for the given joints, as JSON."""
        import numpy as np
        try:
            r = _robot(ctx.obj["name"], arm, ctx.obj.get("params"))
            q = _joints(joints, r.dof)
            if not r.within_limits(q):
                raise DocumentError(f"--joints outside the limits of {r.name}: lower {np.round(r.lower, 4).tolist()}, "
                                    f"upper {np.round(r.upper, 4).tolist()}")
            from ..documents import Pose  # here: `tooluse robots` needs no documents

            pose = Pose.from_matrix(r.fk(q))
        except ToolUseError as exc:
            _fail(exc)
        typer.echo(json.dumps({"robot": r.name, "frame": "base", "joints": q.tolist(),
                               "joint_names": list(r.joint_names), "pose": pose.model_dump()}))

    @robot_app.command("ik")
    def ik(ctx: typer.Context, pose: str = typer.Option(..., "--pose", help="POSE.json in the base frame."),
           seed: Optional[str] = typer.Option(None, "--seed", help="Comma-separated seed joints, radians."),
           arm: Optional[str] = ARM) -> None:
        """Print joints reaching a flange pose (base frame) with the residual, as JSON.
        Exit 1 when the pose cannot be reached within 1 mm and 0.5 degree."""
        import numpy as np
        try:
            r = _robot(ctx.obj["name"], arm, ctx.obj.get("params"))
            try:
                from ..documents import Pose, load_document

                T = load_document(pose, Pose).matrix()
            except DocumentError as exc:
                raise DocumentError(f"--pose: {exc}") from None
            res = r.ik(T, None if seed is None else _joints(seed, r.dof, "--seed"))
        except ToolUseError as exc:
            _fail(exc)
        typer.echo(json.dumps({"robot": r.name, "frame": "base", "joints": res.q.tolist(),
                               "joint_names": list(r.joint_names), "success": bool(res.success),
                               "position_error_m": float(res.position_error_m), "rotation_error_rad": float(res.rotation_error_rad)}))
        if not res.success:
            print(f"error: pose not reachable by {r.name}: best is {res.position_error_m * 1000:.2f} mm, "
                  f"{np.rad2deg(res.rotation_error_rad):.2f} deg off", file=sys.stderr)
            raise typer.Exit(1)

    @robot_app.callback()
    def robot(ctx: typer.Context, name: str = typer.Argument(..., help="Robot plugin name (see `tooluse robots`)."),
              urdf: Optional[Path] = typer.Option(None, "--urdf", dir_okay=False,
                                                  help="URDF file (with the urdf robot: tooluse robot urdf --urdf ...)."),
              flange: Optional[str] = typer.Option(None, "--flange", help="Flange link of the URDF (e.g. tool0)."),
              home: Optional[str] = typer.Option(None, "--home", help="Home joints, comma-separated radians.")) -> None:
        """Kinematics of robot NAME (for any URDF arm: NAME urdf with --urdf FILE --flange LINK)."""
        try:
            params = _urdf_params(urdf, flange, home)
            if params and name != "urdf":
                raise DocumentError(f"--urdf/--flange/--home are for the urdf robot, not {name!r}")
        except ToolUseError as exc:
            _fail(exc)
        ctx.obj = {"name": name, "params": params}

    app.add_typer(robot_app, name="robot")

"""The ``tooluse`` app, its top-level commands (learn, apply, plugins, demo, schemas) and :func:`main`.

Exit codes: 0 success, 1 a task that failed (nothing reachable, not found), 2 bad input with a
one-line reason on stderr and nothing written. Sub-commands from packages the core must not
import (the registry) arrive through the ``tooluse_cli`` plugin hook.

Start-up stays light: the other command groups of the core (:data:`CORE_COMMANDS`) and the
plugins' commands are listed by name and help line and imported only when they run (the plugins'
from their distribution's manifest, see :mod:`tooluse.core.plugins`); heavy libraries are imported
inside the commands that use them.
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any, Optional

import typer
from typer.core import TyperCommand, TyperGroup

from ..errors import DocumentError
from ..plugins import KINDS, get_plugin_manager
from .light import APP_HELP, CORE_COMMANDS, ROOT_COMMANDS, lazy_commands
from .tools import check_params, guarded, one_line, plain_help, quiet_imports

#: commands listed but not imported yet: name -> help line (filled by :func:`_mount_subcommands`)
_LAZY: dict[str, str] = {}
#: lazy commands once imported: name -> click command
_LOADED: dict[str, Any] = {}


def _load_command(name: str) -> Any:
    """The click command of a lazy command: a core group's module, else the plugin declaring it."""
    if name in _LOADED:
        return _LOADED[name]
    holder = typer.Typer(add_completion=False)
    holder.callback()(lambda: None)  # a group, so the command keeps its own name and options
    if name in CORE_COMMANDS:
        importlib.import_module(f"{__package__}.{CORE_COMMANDS[name][0]}").register(holder)
    else:
        pm = get_plugin_manager()
        found = pm.cli_apps(name)
        if not found:
            why = "; ".join(f"{f.name}: {f.error}" for f in pm.failures) or "no plugin provides it any more"
            return _broken_command(name, why)
        holder.add_typer(found[0][1], name=name)
    for n, cmd in typer.main.get_command(holder).commands.items():
        _LOADED.setdefault(n, check_params(cmd))
    return _LOADED[name]


def _broken_command(name: str, why: str) -> Any:
    def run() -> None:
        typer.echo(f"error: the command {name!r} could not be loaded: {' '.join(why.split())}", err=True)
        raise typer.Exit(1)

    return TyperCommand(name, callback=run, help=f"(could not be loaded: {why})", add_help_option=False,
                   context_settings={"ignore_unknown_options": True, "allow_extra_args": True})


class LazyGroup(TyperGroup):
    """The root group: lazy commands are listed with their help line and imported when they run;
    bad input anywhere below it ends as one line on stderr (see :meth:`main`)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        plain_help(self)
        for cmd in self.commands.values():
            check_params(cmd)

    def main(self, args: Any = None, prog_name: Any = None, complete_var: Any = None, standalone_mode: bool = True,
             **extra: Any) -> Any:
        """Run; a usage error (an unknown option, a value of the wrong type or out of range) prints
        ``error: <what was wrong and what was expected>`` as one line and exits 2; any other error
        one line and its exit code, never a traceback."""
        import sys

        from typer._click.exceptions import ClickException, NoArgsIsHelpError  # typer >= 0.29 vendors click
        from typer.exceptions import Abort

        if not standalone_mode:
            return super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        try:
            rv = super().main(args, prog_name, complete_var, standalone_mode=False, **extra)
        except NoArgsIsHelpError as exc:  # its message is the help (rich printed it already, then it is "")
            typer.echo(exc.format_message())
            sys.exit(0)
        except ClickException as exc:
            typer.echo(f"error: {one_line(exc.format_message())}", err=True)
            sys.exit(exc.exit_code)
        except (Abort, KeyboardInterrupt):
            typer.echo("error: interrupted", err=True)
            sys.exit(130)
        except SystemExit:
            raise
        except ImportError as exc:  # an extra not installed (tooluse[sim], tooluse[perception])
            from .tools import missing

            typer.echo(f"error: {missing(exc)}", err=True)
            sys.exit(2)
        except Exception as exc:  # a command without @guarded that failed: still one line
            typer.echo(f"error: internal error: {type(exc).__name__}: {one_line(exc)}", err=True)
            sys.exit(1)
        sys.exit(rv if isinstance(rv, int) else 0)

    def list_commands(self, ctx: Any) -> list[str]:  # noqa: D102
        return list(self.commands) + [n for n in _LAZY if n not in self.commands]

    def get_command(self, ctx: Any, cmd_name: str) -> Any:  # noqa: D102
        if cmd_name in self.commands:
            return self.commands[cmd_name]
        if cmd_name in _LOADED:
            return _LOADED[cmd_name]
        if cmd_name in _LAZY:  # for the help listing: a stand-in with the help line
            return TyperCommand(cmd_name, help=_LAZY[cmd_name], short_help=_LAZY[cmd_name])
        return None

    def resolve_command(self, ctx: Any, args: list[str]) -> Any:  # noqa: D102
        if args and args[0] in _LAZY and args[0] not in self.commands:
            self.commands[args[0]] = _load_command(args[0])  # checked by check_params
        return super().resolve_command(ctx, args)


app = typer.Typer(
    name="tooluse",
    help=APP_HELP,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    cls=LazyGroup,
)


def _learner(name: str) -> Any:
    return get_plugin_manager().get("learners", name)


@app.command(help=ROOT_COMMANDS["learn"])  # the help lives in light.py, which --help reads
@guarded
def learn(
    demos: Path = typer.Argument(..., help="demonstrations file (tooluse.demonstrations/1)"),
    output: Path = typer.Option(..., "-o", "--output", help="where to write the skill (tooluse.skill/1)"),
    name: Optional[str] = typer.Option(None, "--name", help="skill name (default: the task)"),
    version: str = typer.Option("1.0.0", "--version", help="skill version"),
    learner: str = typer.Option("tristar", "--learner", help="learner plugin"),
) -> None:
    from ..documents import Demonstrations, Skill, dump_document, load_document

    doc = load_document(demos, Demonstrations)
    skill = _learner(learner).learn(doc, name=name, version=version)
    Skill.model_validate(skill.model_dump())  # name/version given on the command line are validated too
    dump_document(skill, output)
    typer.echo(
        f"learned {skill.name}@{skill.version}: {skill.task_type}, contact class {skill.contact.kind} "
        f"({len(skill.contact.angles)} angle(s)), {skill.report.functional_segments} functional segment(s), "
        f"{skill.report.used}/{skill.report.demonstrations} demonstrations used -> {output}"
    )


def _load_grasp(path: Path) -> Any:
    from ..documents import Pose, load_document

    return load_document(path, Pose).matrix()


@app.command(help=ROOT_COMMANDS["apply"])  # the help lives in light.py, which --help reads
@guarded
def apply(
    skill_path: Path = typer.Argument(..., metavar="SKILL", help="skill file (tooluse.skill/1)"),
    config: Path = typer.Option(..., "--config", help="task configuration (tooluse.task-config/1)"),
    output: Path = typer.Option(..., "-o", "--output", help="where to write the trajectory (tooluse.trajectory/1)"),
    robot: Optional[str] = typer.Option(None, "--robot", help="robot plugin to choose the candidate for"),
    grasp: Optional[Path] = typer.Option(None, "--grasp", help="grasp pose T_flange_tool (pose JSON)"),
    learner: str = typer.Option("tristar", "--learner", help="learner plugin"),
) -> None:
    from ..documents import Pose, Skill, TaskConfig, dump_document, load_document

    sk = load_document(skill_path, Skill)
    if sk.content_hash is not None and not sk.verify_hash():
        raise DocumentError("content hash does not match the skill's content", file=str(skill_path))
    cfg = load_document(config, TaskConfig)
    if (robot is None) != (grasp is None):
        raise DocumentError("--robot and --grasp go together")
    T_flange_tool = _load_grasp(grasp) if grasp is not None else None
    result = _learner(learner).apply(sk, cfg)
    n = len(result.candidates)
    if robot is None:
        traj = result.trajectory(0)
        dump_document(traj, output)
        typer.echo(f"{n} candidate(s); wrote candidate 0 ({len(traj.poses)} poses) -> {output}")
        return
    from .. import robot as robot_api  # the robot contract (core); robots themselves are plugins

    factory = get_plugin_manager().get("robots", robot)
    rb = factory.create()
    choice = robot_api.choose_candidate(
        rb, [(c.poses, c.components) for c in result.candidates], T_flange_tool
    )
    traj = result.trajectory(choice.index)
    traj.robot = robot
    traj.grasp = Pose.from_matrix(T_flange_tool)
    traj.flange_poses = [Pose.from_matrix(T) for T in choice.flange_poses]
    traj.joints = [[float(x) for x in q] for q in choice.joints]
    traj.joint_names = list(rb.joint_names)
    dump_document(traj, output)
    typer.echo(
        f"{n} candidate(s); chose {choice.index} on {robot} (joint motion {choice.total_joint_motion:.3f} rad) -> {output}"
    )


@app.command(help=ROOT_COMMANDS["plugins"])  # the help lives in light.py, which --help reads
@guarded
def plugins(as_json: bool = typer.Option(False, "--json", help="print one JSON object instead of the table")) -> None:
    pm = get_plugin_manager()
    pm.check_manifests()  # imports every plugin and records where a manifest disagrees with its hooks
    rows = []
    for info in pm.loaded:
        plugin = pm.pm.get_plugin(info.name)
        provides: dict[str, Any] = {}
        for kind in (*KINDS, "cli"):
            hook = getattr(plugin, f"tooluse_{kind}", None)
            if hook is None:
                continue
            key = "commands" if kind == "cli" else kind
            try:
                items = hook() or []
            except Exception as exc:  # reported below with the other failures
                provides[key] = f"failed ({type(exc).__name__})"
                continue
            provides[key] = [n for n, _ in items] if kind == "cli" else [getattr(o, "name", "?") for o in items]
        rows.append({"entry_point": info.name, "module": info.module, "distribution": info.distribution,
                     "version": info.version, "provides": provides})
    for kind in KINDS:  # collect hook failures into pm.failures
        pm.objects(kind)
    pm.cli_apps()
    failures = [{"entry_point": f.name, "value": f.value, "distribution": f.distribution, "error": f.error}
                for f in pm.failures]
    if as_json:
        import json

        typer.echo(json.dumps({"format": "tooluse.plugin-list/1", "plugins": rows, "failures": failures}))
        return
    from rich.console import Console
    from rich.table import Table

    table = Table(title="tooluse plugins")
    for col in ("entry point", "module", "distribution", "version", "provides"):
        table.add_column(col)
    for r in rows:
        text = "; ".join(f"{k}: {v if isinstance(v, str) else ', '.join(v)}" for k, v in r["provides"].items())
        table.add_row(r["entry_point"], r["module"], r["distribution"], r["version"], text)
    console = Console()
    console.print(table)
    for f in failures:
        console.print(f"[red]failed[/red] {f['entry_point']} ({f['value']}, {f['distribution']}): {f['error']}",
                      markup=True, highlight=False)


@app.command(help=ROOT_COMMANDS["demo"])  # the help lives in light.py, which --help reads
@guarded
def demo(
    out: Path = typer.Option(Path("tooluse-demo"), "--out", help="folder for the report and its files"),
    seed: int = typer.Option(0, "--seed", help="random seed"),
    quick: bool = typer.Option(False, "--quick", help="fewer demonstrations, for a fast look"),
) -> None:
    from .demo import run_demo

    report = run_demo(out, seed=seed, quick=quick)
    typer.echo(f"report -> {report}")


@app.command("schemas", help=ROOT_COMMANDS["schemas"])
@guarded
def schemas(folder: Path = typer.Argument(Path("docs/schemas"), help="where to write the JSON Schemas")) -> None:
    from ..documents import export_schemas

    for p in export_schemas(folder):
        typer.echo(str(p))


def _mount_subcommands() -> None:
    """List the core's command groups and the plugins' commands (names and help lines; nothing imported)."""
    own = {c.name or c.callback.__name__ for c in app.registered_commands}
    for name, text in lazy_commands(get_plugin_manager()).items():
        if name not in own:
            _LAZY.setdefault(name, text)


def main(argv: list[str] | None = None) -> None:
    """The ``tooluse`` app in typer (the script, :func:`tooluse.core.cli.main`, tries :mod:`.light` first)."""
    quiet_imports("pybullet")  # it prints its build time on stderr, where errors must be one line
    _mount_subcommands()
    app(args=argv, prog_name="tooluse")

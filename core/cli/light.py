"""Commands answered before typer loads: ``tooluse`` and ``tooluse --help``, ``tooluse robots
[--json]``, an unknown command, and the plugin commands whose manifest names a light handler
(``"light": {"skills list": "tooluse.registry.listing:answer"}`` in ``plugins/manifest.py``).

Typer 0.29 coerces every option value through pydantic and renders help with rich's markdown
stack: 0.2-0.4 s of CPU before a command runs. These paths need neither: they read the plugins'
manifests (the plugin manager imports no plugin for them) and print exactly what the typer app
prints, with rich where typer uses rich (``tests/test_cli.py`` compares the outputs byte for byte,
in colour and without). :func:`answer` returns None for anything else, and whenever a plugin had
to be imported or failed at discovery: the typer app then runs and says it its way.

This module imports neither typer nor pydantic nor numpy; the help lines of the root app's own
commands live here (:data:`ROOT_COMMANDS`) and :mod:`.root` takes them from here.
"""

from __future__ import annotations

import inspect
import json
import os
import sys
from typing import Any

#: the ``tooluse`` app's help
APP_HELP = "Robots that learn to use tools from a few demonstrations."

#: the root app's own commands, in the order typer lists them: name -> help (the command's docstring)
ROOT_COMMANDS: dict[str, str] = {
    "learn": "Learn a tool-use skill from keyframe demonstrations.",
    "apply": "Generate the tool trajectory of a skill for a new configuration.",
    "plugins": "List the plugins found through entry points, and those that failed to load.",
    "demo": "Run the main job end to end on embedded defaults and write a report.",
    "schemas": "Export the JSON Schemas of every document.",
}

#: the core's command groups imported on first use: name -> (module in this package, help line)
CORE_COMMANDS: dict[str, tuple[str, str]] = {
    "robots": ("robots", "List robot plugins: name, degrees of freedom, where the numbers came from."),
    "robot": ("robots", "Forward and inverse kinematics of one robot plugin."),
    "eval": ("eval", "Measure task plugins in physics: the method against the baseline, on one robot or all."),
    "substitute": ("substitute", "Adapt a learned skill to a substitute tool (and manipulandum) by aligning them "
                                 "to the source's."),
    "show-alignment": ("substitute", "Draw source and substitute point clouds, aligned, to a PNG (like figure 3.9)."),
    "view": ("view", "Watch a recording of a run in the browser: 3-D scene, timeline with components, figures."),
    "examples": ("examples", "Write example files (demonstrations, task configurations, meshes, a URDF arm, skills) "
                             "to try every command on."),
}


def lazy_commands(pm: Any) -> dict[str, str]:
    """The commands the root lists after its own, name -> help line, in order: the core's groups,
    then the plugins' (from their manifests; nothing imported)."""
    out = {name: text for name, (_, text) in CORE_COMMANDS.items()}
    for name, text in pm.command_help().items():
        if name not in out and name not in ROOT_COMMANDS:
            out[name] = text
    return out


# listing robots --------------------------------------------------------------------------------

def robot_list(pm: Any) -> list[dict[str, Any]]:
    """What ``tooluse robots`` lists: the robot plugins (from their manifests' ``robot_info``), then
    the robots only a planner knows (``tooluse plan --robot NAME``)."""
    rows = [{"name": name, "dof": dof, "source": source, "kind": "robot plugin"}
            for name, (dof, source) in sorted(pm.robot_rows().items())]
    have = {r["name"] for r in rows}
    for name, (dof, source, plugin) in sorted(pm.planner_robots().items()):
        if name not in have:
            have.add(name)
            rows.append({"name": name, "dof": dof, "source": source, "kind": f"plan only ({plugin})"})
    return rows


def print_robots(rows: list[dict[str, Any]], as_json: bool) -> None:
    """The robots as one JSON object ``tooluse.robot-list/1`` or a rich table."""
    if as_json:
        sys.stdout.write(json.dumps({"format": "tooluse.robot-list/1", "robots": rows}) + "\n")
        sys.stdout.flush()
        return
    from rich.console import Console
    from rich.table import Table

    table = Table("name", "DoF", "source", "use")
    for r in rows:
        table.add_row(r["name"], str(r["dof"]) if r["dof"] else "from URDF", r["source"],
                      "everything" if r["kind"] == "robot plugin" else r["kind"])
    Console().print(table)


# the root help, as typer 0.29 renders it (typer/rich_utils.py, markup mode "rich") -----------------

def _help_console() -> Any:
    """rich's console as typer makes it for help: its theme and highlighter, colour when the output
    is a terminal or FORCE_COLOR/PY_COLORS/GITHUB_ACTIONS is set, TERMINAL_WIDTH if given."""
    from rich.console import Console
    from rich.highlighter import RegexHighlighter
    from rich.theme import Theme

    class OptionHighlighter(RegexHighlighter):
        highlights = [r"(^|\W)(?P<switch>\-\w+)(?![a-zA-Z0-9])", r"(^|\W)(?P<option>\-\-[\w\-]+)(?![a-zA-Z0-9])",
                      r"(?P<types>\<[^\>]+\>)", r"(?P<usage>Usage: )"]

    force = True if os.getenv("GITHUB_ACTIONS") or os.getenv("FORCE_COLOR") or os.getenv("PY_COLORS") else None
    if os.getenv("_TYPER_FORCE_DISABLE_TERMINAL"):
        force = False
    width = os.getenv("TERMINAL_WIDTH")
    theme = Theme({"option": "bold cyan", "switch": "bold green", "negative_option": "bold magenta",
                   "negative_switch": "bold red", "types": "bold yellow", "types_sep": "dim", "usage": "yellow"})
    return Console(theme=theme, highlighter=OptionHighlighter(), color_system="auto", force_terminal=force,
                   width=int(width) if width else None)


def _rich_text(console: Any, text: str) -> Any:
    from rich.text import Text

    text = inspect.cleandoc(text)
    return console.highlighter(Text.from_ansi(text) if "\033[" in text else Text.from_markup(text))


def print_root_help(commands: dict[str, str]) -> None:
    """``tooluse --help``: usage, the app's help, the options panel (``--help``) and the commands
    panel (``commands``: name -> help, in order)."""
    from rich.align import Align
    from rich.columns import Columns
    from rich.console import Group
    from rich.padding import Padding
    from rich.panel import Panel
    from rich.table import Table
    from rich.highlighter import RegexHighlighter
    from rich.text import Text

    class TypesHighlighter(RegexHighlighter):
        highlights = [r"^(?P<types_sep>(\[|<))", r"(?P<types_sep>\|)", r"(?P<types_sep>(\]|>))(\.\.\.)?$"]

    console = _help_console()
    hl = console.highlighter
    console.print(Padding(hl("Usage: tooluse [OPTIONS] COMMAND [ARGS]..."), 1), style="bold")
    console.print(Padding(Align(Group(_rich_text(console, APP_HELP)), pad=False), (0, 1, 1, 1)))
    table_style: dict[str, Any] = {"show_lines": False, "leading": 0, "border_style": None, "row_styles": None,
                                   "pad_edge": False, "padding": (0, 1), "show_header": False, "expand": True, "box": None}
    options = Table(highlight=True, **table_style)
    options.add_row(hl("--help"), hl(""), hl(""), hl(""),
                    TypesHighlighter()(Text("<bool>", style="bold yellow", overflow="fold")),
                    Columns([_rich_text(console, "Show this message and exit.")]))
    console.print(Panel(options, border_style="dim", title="Options", title_align="left"))
    table = Table(highlight=False, **table_style)
    table.add_column(style="bold cyan", no_wrap=True, width=max((len(n) for n in commands), default=0))
    table.add_column("Description", justify="left", no_wrap=False, ratio=10)
    for name, text in commands.items():
        first = inspect.cleandoc(text).split("\n\n")[0]
        table.add_row(Text(name), _rich_text(console, first.replace("\b\n", "") if first.startswith("\b") else first))
    console.print(Panel(table, border_style="dim", title="Commands", title_align="left"))


# dispatch --------------------------------------------------------------------------------------

def _manager() -> Any:
    """The plugin manager, if discovery imported no plugin and nothing failed (else None: a plugin
    without a manifest may add commands only typer can list)."""
    from ..plugins import get_plugin_manager

    pm = get_plugin_manager()
    return None if pm.loaded or pm.failures else pm


def answer(argv: list[str]) -> int | None:
    """Answer ``tooluse ARGV`` without typer: the exit code, or None to run the typer app."""
    if argv and argv[0] == "robots":
        if argv[1:] not in ([], ["--json"]):
            return None
        from ..plugins import get_plugin_manager

        try:
            rows = robot_list(get_plugin_manager())
        except Exception:  # the typer app says what went wrong
            return None
        print_robots(rows, argv[1:] == ["--json"])
        return 0
    if argv not in ([], ["--help"]) and argv[0].startswith("-"):
        return None
    pm = _manager()
    if pm is None:
        return None
    commands = {**ROOT_COMMANDS, **lazy_commands(pm)}
    if argv in ([], ["--help"]):
        print_root_help(commands)
        sys.stdout.write("\n")  # typer echoes get_help()'s text, which is "" once rich has printed it
        sys.stdout.flush()
        return 0
    if argv[0] not in commands:  # click's message, made one line as the root group does
        sys.stderr.write("error: " + " ".join(f"No such command {argv[0]!r}.".split()) + "\n")
        return 2
    for words, ref in pm.light_commands().items():
        if argv[:len(words)] == list(words):
            from ..plugins import load_object

            try:
                handler = load_object(ref)
            except Exception:  # `tooluse plugins` reports it; typer's command runs instead
                return None
            try:
                return handler(argv[len(words):])
            except Exception as exc:  # as the root group reports an unguarded command's error: one line
                sys.stderr.write(f"error: internal error: {type(exc).__name__}: {' '.join(str(exc).split())}\n")
                return 1
    return None


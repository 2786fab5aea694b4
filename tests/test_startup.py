"""The light commands (``tooluse``, ``--help``, ``robots``, ``skills list``, an unknown command) are
answered before typer loads (tooluse.core.cli.light) and print exactly what the typer app prints.

Timing is the benchmark's (benchmarks/bench_startup.py); these tests check what a fresh process
imports (``sys.modules``) and that the two paths give the same bytes and exit codes.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

#: arguments the light path must answer itself (without falling back to typer)
LIGHT = [[], ["--help"], ["robots"], ["robots", "--json"], ["skills", "list"], ["skills", "list", "--json"],
         ["no-such-command"], ["no such", "x"], [""]]
#: arguments it must leave to typer (compared all the same)
FALLBACK = [["robots", "--help"], ["robots", "--json", "extra"], ["skills", "list", "extra"], ["skills"], ["--hel"]]

#: not in a light command's process: typer (and its pydantic coercion), the document models, numpy, and
#: (as before) the heavy libraries, the recorder, the robot plugins
NOT_LIGHT = ["numpy", "pydantic", "pydantic_core", "typer", "tooluse.core.documents", "zenoh", "open3d", "pybullet",
             "sklearn", "trimesh", "scipy", "viser", "tooluse.core.recording", "tooluse.plugins.robots"]


@pytest.fixture(scope="module")
def home(tmp_path_factory):
    """A registry home with three signed skills in two namespaces, one yanked."""
    from tooluse.registry import Store, load_identity, publish, sign_index, sign_skill
    from tooluse.registry.samples import make_skill

    h = tmp_path_factory.mktemp("home")
    ident = load_identity(h)
    signed = [sign_skill(make_skill(name, "1.0.0", seed=i), ident)
              for i, name in enumerate(["lab/push", "lab/scoop", "yale/knock"])]
    with Store(h) as store:
        publish(store, ident, signed)
        sign_index(store, ident, "lab", yank=[(signed[0].id, signed[0].name, signed[0].version, "drops the block")])
    return h


def _run(code: str, args: list, home, **env: str) -> subprocess.CompletedProcess:
    home.mkdir(exist_ok=True)
    full = {k: v for k, v in os.environ.items() if k not in ("FORCE_COLOR", "PY_COLORS", "GITHUB_ACTIONS",
                                                            "TERMINAL_WIDTH", "COLUMNS", "TOOLUSE_KEY_PASSPHRASE")}
    full.update(TOOLUSE_HOME=str(home), **env)
    return subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120,
                          cwd=home, env=full)


PROBE = ("import atexit, sys\n"
         "not_light = sys.argv[1].split(',')\n"
         "loaded = lambda: sorted(h for h in not_light if any(m == h or m.startswith(h + '.') for m in sys.modules))\n"
         "atexit.register(lambda: print('LOADED', loaded(), file=sys.stderr))\n"
         "sys.argv = ['tooluse'] + sys.argv[2:]\n"
         "from tooluse.core.cli import main\n"
         "main()\n")


@pytest.mark.parametrize("args", [["--help"], [], ["skills", "list"], ["skills", "list", "--json"], ["robots"],
                                  ["robots", "--json"], ["no-such-command"]])
def test_light_commands_import_neither_typer_nor_pydantic_nor_numpy(args, home):
    """A fresh `tooluse --help` / `skills list` / `robots` / unknown command has none of NOT_LIGHT in
    sys.modules at exit (typer's option coercion alone imports pydantic, the document models numpy);
    the output is the real one."""
    r = _run(PROBE, [",".join(NOT_LIGHT), *args], home, COLUMNS="100")
    assert r.returncode == (2 if args == ["no-such-command"] else 0), r.stderr
    assert "LOADED []" in r.stderr, r.stderr
    if args[:2] == ["skills", "list"] and "--json" in args:
        skills = {s["name"]: s["status"] for s in json.loads(r.stdout)["skills"]}
        assert skills == {"lab/push": "yanked", "lab/scoop": "ok", "yale/knock": "ok"}
    elif args == ["skills", "list"]:
        assert [line.split("\t")[4] for line in r.stdout.splitlines()] == ["yanked", "ok", "ok"]
        empty = _run(PROBE, [",".join(NOT_LIGHT), *args], home / "empty", COLUMNS="100")
        assert (empty.returncode, empty.stdout, empty.stderr.splitlines()) == (0, "", ["no skills stored", "LOADED []"])
    elif args == ["robots", "--json"]:
        names = {x["name"] for x in json.loads(r.stdout)["robots"]}
        assert {"ur5e", "baxter", "youbot", "urdf", "ros1:ur5e", "iiwa"} <= names
    elif args == ["robots"]:
        assert "ur5e" in r.stdout and "iiwa" in r.stdout
    elif args == ["no-such-command"]:
        assert r.stderr.splitlines()[0] == "error: No such command 'no-such-command'."
    else:
        for name in ("learn", "eval", "robots", "skills", "plan", "handover"):
            assert name in r.stdout


#: runs each argument list of argv[2] (JSON) in this process, by the light path or typer's (argv[1]),
#: at each width of argv[3], and prints [[exit code, stdout, stderr, answered by light], ...] as JSON
COMPARE = r"""
import contextlib, io, json, os, sys
mode, cases, widths = sys.argv[1], json.loads(sys.argv[2]), json.loads(sys.argv[3])
from tooluse.core.cli import light, root
from tooluse.core.plugins import get_plugin_manager
out = []
for width in widths:
    os.environ["COLUMNS"] = str(width)
    for args in cases:
        get_plugin_manager.cache_clear()  # as in a fresh process: no plugin imported yet
        o, e, code, answered = io.StringIO(), io.StringIO(), None, False
        with contextlib.redirect_stdout(o), contextlib.redirect_stderr(e):
            try:
                if mode == "light":
                    code = light.answer(list(args))
                    answered = code is not None
                if code is None:
                    root.main(list(args))
            except SystemExit as exc:
                code = exc.code
        out.append([code, o.getvalue(), e.getvalue(), answered])
print(json.dumps(out))
"""


@pytest.mark.parametrize("env, widths", [({}, [40, 80, 150]), ({"FORCE_COLOR": "1", "TERMINAL_WIDTH": "123"}, [80])],
                         ids=["plain", "colour"])
def test_light_path_prints_what_typer_prints(env, widths, home):
    """Byte for byte, exit code too, at several widths, plain and in colour (FORCE_COLOR, TERMINAL_WIDTH):
    the light answers equal the typer app's; the light path answers every case of LIGHT itself."""
    cases = LIGHT + FALLBACK
    light = json.loads(_run(COMPARE, ["light", json.dumps(cases), json.dumps(widths)], home, **env).stdout)
    typer_ = json.loads(_run(COMPARE, ["typer", json.dumps(cases), json.dumps(widths)], home, **env).stdout)
    assert len(light) == len(typer_) == len(cases) * len(widths)
    for i, ((code, out, err, answered), (t_code, t_out, t_err, _)) in enumerate(zip(light, typer_)):
        args = cases[i % len(cases)]
        assert answered == (args in LIGHT), args
        assert (code, out, err) == (t_code, t_out, t_err), (args, widths[i // len(cases)])
    root_help = light[1][1]
    assert ("\x1b[" in root_help) == bool(env)
    assert {len(line) for line in root_help.splitlines() if line and "\x1b" not in line} == {int(env.get("TERMINAL_WIDTH", widths[0]))}


def test_root_help_lines_are_the_commands_own():
    """light.ROOT_COMMANDS (what --help lists before typer loads) holds the root app's commands, in
    its order, with their help."""
    from tooluse.core.cli import light, root

    assert [c.name or c.callback.__name__ for c in root.app.registered_commands] == list(light.ROOT_COMMANDS)
    assert [c.help for c in root.app.registered_commands] == list(light.ROOT_COMMANDS.values())
    assert root.app.info.help == light.APP_HELP


def test_a_wrong_light_handler_is_reported():
    """A manifest's light handler must belong to one of its commands and load as a function."""
    from tooluse.core.plugins import PluginManager
    from tooluse.plugins.manifest import PROVIDES

    assert PROVIDES["registry"]["light"] == {"skills list": "tooluse.registry.listing:answer"}
    pm = PluginManager()
    pm._manifests["registry"] = {**PROVIDES["registry"],
                                 "light": {"skills list": "tooluse.registry.listing:nothing", "plan x": "json:dumps"}}
    problems = pm.check_manifests()
    assert len(problems) == 2, problems
    assert "cannot be loaded: AttributeError" in problems[0] and "'plan x', not one of its commands" in problems[1]


@pytest.mark.parametrize("args", [["learn", "--help"], ["eval", "--help"], ["substitute", "--help"],
                                  ["handover", "--help"], ["substitutes", "--help"], ["skills", "sync", "--help"],
                                  ["registry", "--help"], ["causal", "--help"]])
def test_command_help_loads_no_document_models(args, home):
    """A command's --help goes through typer, but neither pydantic (typer coerced the root group's unset
    --help flag through it: ``plain_help``), the document models, numpy nor the heavy libraries load
    for it (eval's and substitute's --help had loaded the models and numpy: 0.2-0.3 s; handover's and
    substitutes' trimesh and Star 1: 2-3 s)."""
    r = _run(PROBE, ["pydantic,numpy,tooluse.core.documents,scipy,pybullet,trimesh", *args], home, COLUMNS="100")
    assert r.returncode == 0, r.stderr
    assert "LOADED []" in r.stderr and "Usage: tooluse " + " ".join(args[:-1]) in r.stdout, r.stderr


def test_light_path_steps_aside_when_a_plugin_was_imported_at_discovery(monkeypatch, capsys):
    """A plugin without a manifest is imported at discovery and may add commands only typer can list:
    then --help and an unknown command are left to typer (answer gives None and prints nothing)."""
    from tooluse.core import plugins
    from tooluse.core.cli import light

    pm = plugins.PluginManager(load_entry_points=False)
    pm.loaded.append(plugins.PluginInfo("third", "third_party.plugin", "third-party", "1.0"))
    monkeypatch.setattr(plugins, "get_plugin_manager", lambda: pm)
    assert light.answer(["--help"]) is None and light.answer([]) is None and light.answer(["no-such"]) is None
    assert capsys.readouterr() == ("", "")
    pm.loaded.clear()
    assert light.answer(["no-such"]) == 2


def test_skills_list_errors_are_left_to_typer(tmp_path):
    """When the listing fails (an encrypted key and no passphrase), the light handler prints nothing and
    typer's command reports it: the same single line and exit 2 as before."""
    from tooluse.registry import load_identity

    load_identity(tmp_path, passphrase="secret")
    args = [json.dumps([["skills", "list"]]), json.dumps([80])]
    light = json.loads(_run(COMPARE, ["light", *args], tmp_path).stdout)
    typer_ = json.loads(_run(COMPARE, ["typer", *args], tmp_path).stdout)
    assert light == [[2, "", typer_[0][2], False]] and typer_[0][0] == 2
    assert typer_[0][2].startswith("error: the private key is encrypted") and typer_[0][2].count("\n") == 1

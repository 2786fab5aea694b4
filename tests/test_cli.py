"""The command-line contract: exit codes, one-line reasons, nothing written on bad input."""

import json
import subprocess
import sys

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from tooluse.core.cli import app
from tooluse.core.documents import dump_document
from tooluse.core.synthetic import make_config, make_demonstrations

runner = CliRunner()


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    d = tmp_path_factory.mktemp("cli")
    dump_document(make_demonstrations("push", n=12, seed=0), d / "demos.json")
    dump_document(make_config("push", seed=1), d / "config.json")
    r = runner.invoke(app, ["learn", str(d / "demos.json"), "-o", str(d / "skill.json")])
    assert r.exit_code == 0, r.output
    return d


def test_learn_and_apply(files, tmp_path):
    out = tmp_path / "traj.json"
    r = runner.invoke(app, ["apply", str(files / "skill.json"), "--config", str(files / "config.json"), "-o", str(out)])
    assert r.exit_code == 0, r.output
    doc = json.loads(out.read_text())
    assert doc["format"] == "tooluse.trajectory/1" and doc["candidates"] == 1
    skill = json.loads((files / "skill.json").read_text())
    for key in ("format", "name", "version", "task", "task_type", "content_hash"):
        assert key in skill
    assert skill["task_type"] == "infinite_effects" and skill["name"] == "push"


def test_learn_name_and_version(files, tmp_path):
    out = tmp_path / "s.json"
    r = runner.invoke(app, ["learn", str(files / "demos.json"), "-o", str(out), "--name", "lab-push", "--version", "2.1.0"])
    assert r.exit_code == 0
    s = json.loads(out.read_text())
    assert (s["name"], s["version"]) == ("lab-push", "2.1.0")


def _one_line_error(result):
    err = result.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), result.stderr
    assert "Traceback" not in result.output


def test_truncated_and_wrong_format(files, tmp_path):
    text = (files / "demos.json").read_text()
    bad = tmp_path / "trunc.json"
    bad.write_text(text[: len(text) // 2])
    out = tmp_path / "o.json"
    r = runner.invoke(app, ["learn", str(bad), "-o", str(out)])
    assert r.exit_code == 2 and not out.exists()
    _one_line_error(r)
    wrong = tmp_path / "wrong.json"
    wrong.write_text(text.replace("tooluse.demonstrations/1", "tooluse.skill/1"))
    r = runner.invoke(app, ["learn", str(wrong), "-o", str(out)])
    assert r.exit_code == 2 and not out.exists() and "wrong format" in r.stderr
    r = runner.invoke(app, ["apply", str(files / "demos.json"), "--config", str(files / "config.json"), "-o", str(out)])
    assert r.exit_code == 2 and not out.exists()
    _one_line_error(r)


def test_tampered_skill_rejected(files, tmp_path):
    s = json.loads((files / "skill.json").read_text())
    s["contact"]["angles"] = [0.5]
    f = tmp_path / "tampered.json"
    f.write_text(json.dumps(s))
    out = tmp_path / "o.json"
    r = runner.invoke(app, ["apply", str(f), "--config", str(files / "config.json"), "-o", str(out)])
    assert r.exit_code == 2 and "hash" in r.stderr and not out.exists()


def test_missing_goal_for_pose_based(files, tmp_path):
    c = json.loads((files / "config.json").read_text())
    del c["manipulandum_goal"]
    f = tmp_path / "c.json"
    f.write_text(json.dumps(c))
    out = tmp_path / "o.json"
    r = runner.invoke(app, ["apply", str(files / "skill.json"), "--config", str(f), "-o", str(out)])
    assert r.exit_code == 2 and "manipulandum_goal" in r.stderr and not out.exists()


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True, allow_infinity=True) | st.text(max_size=8),
    lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=10), c, max_size=4),
    max_leaves=20,
)


def _mutations(base: dict):
    """Documents near a valid one: a key dropped or replaced by arbitrary JSON, at any depth."""

    paths = []

    def walk(node, path):
        if isinstance(node, dict):
            for k, v in node.items():
                paths.append(path + (k,))
                walk(v, path + (k,))
        elif isinstance(node, list):
            for i, v in enumerate(node[:3]):
                paths.append(path + (i,))
                walk(v, path + (i,))

    walk(base, ())
    return st.tuples(st.sampled_from(paths), json_values, st.booleans())


def _apply_mutation(base, path, value, drop):
    doc = json.loads(json.dumps(base))
    node = doc
    for p in path[:-1]:
        node = node[p]
    if drop and isinstance(node, dict):
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return doc


@pytest.fixture(scope="module")
def small_demos():
    return json.loads(make_demonstrations("push", n=3, seed=0).model_dump_json())


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_fuzzed_demonstrations_never_crash(small_demos, tmp_path_factory, data):
    path, value, drop = data.draw(_mutations(small_demos))
    doc = _apply_mutation(small_demos, path, value, drop)
    d = tmp_path_factory.mktemp("fz")
    f = d / "in.json"
    f.write_text(json.dumps(doc, allow_nan=True))
    out = d / "skill.json"
    r = runner.invoke(app, ["learn", str(f), "-o", str(out)])
    assert r.exit_code in (0, 2), r.output
    if r.exit_code == 2:
        assert not out.exists()
        _one_line_error(r)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(doc=json_values)
def test_arbitrary_json_config_exits_2(files, tmp_path_factory, doc):
    d = tmp_path_factory.mktemp("fzc")
    f = d / "c.json"
    f.write_text(json.dumps(doc, allow_nan=True))
    out = d / "t.json"
    r = runner.invoke(app, ["apply", str(files / "skill.json"), "--config", str(f), "-o", str(out)])
    assert r.exit_code == 2 and not out.exists()
    _one_line_error(r)


def test_installed_script_runs():
    r = subprocess.run([sys.executable, "-m", "tooluse.core", "--help"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "learn" in r.stdout and "demo" in r.stdout


def test_apply_with_robot_writes_flange_poses_and_joints(files, tmp_path):
    grasp = tmp_path / "grasp.json"
    grasp.write_text(json.dumps({"position": [0, 0, 0], "quaternion": [1, 0, 0, 0]}))
    out = tmp_path / "traj.json"
    r = runner.invoke(app, ["apply", str(files / "skill.json"), "--config", str(files / "config.json"), "-o", str(out),
                            "--robot", "ur5e", "--grasp", str(grasp)])
    assert r.exit_code == 0, r.output
    doc = json.loads(out.read_text())
    assert doc["robot"] == "ur5e" and len(doc["joint_names"]) == 6
    assert len(doc["joints"]) == len(doc["flange_poses"]) > 0
    # a robot without a grasp is bad input; an unknown robot too
    r = runner.invoke(app, ["apply", str(files / "skill.json"), "--config", str(files / "config.json"), "-o",
                            str(tmp_path / "x.json"), "--robot", "ur5e"])
    assert r.exit_code == 2 and not (tmp_path / "x.json").exists()
    r = runner.invoke(app, ["apply", str(files / "skill.json"), "--config", str(files / "config.json"), "-o",
                            str(tmp_path / "x.json"), "--robot", "nope", "--grasp", str(grasp)])
    assert r.exit_code == 2 and "no robot plugin named 'nope'" in r.stderr


def test_apply_unreachable_exits_1(files, tmp_path):
    grasp = tmp_path / "grasp.json"
    grasp.write_text(json.dumps({"position": [0, 0, 0], "quaternion": [1, 0, 0, 0]}))
    c = json.loads((files / "config.json").read_text())
    c["manipulandum_start"]["position"] = [3.0, 0.0, 0.025]
    c["manipulandum_goal"]["position"] = [3.1, 0.0, 0.025]
    f = tmp_path / "far.json"
    f.write_text(json.dumps(c))
    out = tmp_path / "t.json"
    r = runner.invoke(app, ["apply", str(files / "skill.json"), "--config", str(f), "-o", str(out),
                            "--robot", "ur5e", "--grasp", str(grasp)])
    assert r.exit_code == 1 and "reachable" in r.stderr and not out.exists()


def test_quiet_fd_silences_c_level_writes_including_buffered_ones():
    code = (
        "import ctypes, sys\n"
        "from tooluse.core.cli import quiet_fd\n"
        "libc = ctypes.CDLL(None)\n"
        "print('before', flush=True)\n"
        "with quiet_fd(1):\n"
        "    libc.printf(b'hidden-banner\\n')\n"
        "print('after', flush=True)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "before" in r.stdout and "after" in r.stdout
    assert "hidden-banner" not in r.stdout


def test_cli_modules_import_each_other_without_a_circle():
    """core/cli/: every import between its modules (module level or inside a function) points one way."""
    import ast
    from pathlib import Path

    folder = Path(__file__).resolve().parents[1] / "core" / "cli"
    names = {p.stem for p in folder.glob("*.py")} - {"__init__"}
    graph = {}
    for name in names:
        deps = set()
        for node in ast.walk(ast.parse((folder / f"{name}.py").read_text())):
            if isinstance(node, ast.ImportFrom) and node.level == 1:
                deps |= {node.module} if node.module else {a.name for a in node.names}
        graph[name] = deps & names
    assert graph, "no modules found"
    done, stack = set(), []

    def visit(n):
        assert n not in stack, f"import circle: {' -> '.join(stack[stack.index(n):] + [n])}"
        if n in done:
            return
        stack.append(n)
        for m in sorted(graph[n]):
            visit(m)
        stack.pop()
        done.add(n)

    for n in sorted(graph):
        visit(n)


def test_old_module_paths_are_the_moved_modules():
    import importlib

    for old, new in (("cli_eval", "cli.eval"), ("cli_robots", "cli.robots"), ("cli_substitute", "cli.substitute"),
                     ("clitools", "cli.tools"), ("demo", "cli.demo")):
        a = importlib.import_module(f"tooluse.core.{old}")
        b = importlib.import_module(f"tooluse.core.{new}")
        assert a is b and b.__spec__.name == f"tooluse.core.{new}"
    from tooluse.core import cli_eval  # noqa: F401  (the form tests and benchmarks use)
    with pytest.raises(ImportError):
        importlib.import_module("tooluse.core.cli_nothing")


# what the light commands (--help, robots, skills list) import: tests/test_startup.py


def test_lazy_commands_help_lines_are_the_commands_own():
    """The help line listed for a core command group before it is imported is its own."""
    from tooluse.core.cli import root

    for name, (_, text) in root.CORE_COMMANDS.items():
        cmd = root._load_command(name)
        assert text == (cmd.help or "").strip().split("\n")[0].strip(), name


def test_robots_lists_what_plan_accepts_and_urdf_needs_its_options():
    from tooluse.core.cli import root

    root._mount_subcommands()
    r = runner.invoke(root.app, ["robots", "--json"])
    assert r.exit_code == 0, r.output
    rows = {x["name"]: x for x in json.loads(r.stdout)["robots"]}
    assert {"ur5e", "baxter", "youbot", "urdf", "iiwa"} <= set(rows)
    assert rows["iiwa"]["dof"] == 7 and "plan" in rows["iiwa"]["kind"]
    r = runner.invoke(root.app, ["robot", "urdf", "fk", "--joints", "0"])
    assert r.exit_code == 2 and "--urdf FILE --flange LINK" in r.stderr
    r = runner.invoke(root.app, ["robot", "ur5e", "--urdf", "x.urdf", "--flange", "tool0", "fk", "--joints", "0"])
    assert r.exit_code == 2 and "for the urdf robot" in r.stderr


def test_plugins_json_is_one_object():
    r = runner.invoke(app, ["plugins", "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["format"] == "tooluse.plugin-list/1" and not doc["failures"]
    assert any(p["entry_point"] == "push" and p["provides"]["tasks"] == ["push"] for p in doc["plugins"])


def test_a_missing_extra_is_one_line_naming_the_extra(capsys):
    import typer as _typer

    from tooluse.core.cli import guarded
    from tooluse.core.plugins import _why

    @guarded
    def needs_sim():
        raise ModuleNotFoundError("No module named 'pybullet'", name="pybullet")

    with pytest.raises(_typer.Exit) as e:
        needs_sim()
    assert e.value.exit_code == 2
    assert capsys.readouterr().err.strip() == ("error: this needs pybullet, which is not installed: "
                                               "pip install 'tooluse[sim]'")
    assert _why(ModuleNotFoundError("No module named 'open3d'", name="open3d")).endswith("(pip install 'tooluse[perception]')")

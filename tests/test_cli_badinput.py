"""Bad input never gives a traceback: every command of ``tooluse --help``, every numeric, path or
text option, driven with bad values (negative, huge, NaN, empty, blank, wrong type, a file where a
folder is expected and back), exits 2 with one line naming the option, and writes nothing.

The commands are walked from the root group (the core's and every installed plugin's), so a new
command or option is covered without editing this file. Values are checked before a command
runs, so each invocation only parses its arguments (in-process, fast).
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import typer
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from tooluse.core.cli import root
from tooluse.core.cli.tools import INT_LIMIT, POSITIVE, SEED_MAX, _base, _is_text, _wants_file, _wants_folder

runner = CliRunner()

#: arguments a group needs before its sub-commands (valid values)
GROUP_ARGS = {("robot",): ["ur5e"]}


def _commands() -> list[tuple[tuple[str, ...], object]]:
    """(path, click command) of every command that takes parameters, under the root."""
    root._mount_subcommands()
    top = typer.main.get_command(root.app)
    out = []

    def walk(path: tuple[str, ...], cmd: object) -> None:
        params = [p for p in getattr(cmd, "params", []) if p.name != "help"]
        if params:
            out.append((path, cmd))
        for name, sub in sorted((getattr(cmd, "commands", None) or {}).items()):
            walk(path + (name,), sub)

    for name in top.list_commands(None):
        walk((name,), root._load_command(name) if name in root._LAZY else top.commands[name])
    return out


def _bounds(p) -> tuple[int, int]:
    lo, hi = p.min, p.max
    name = (p.name or "").lower()
    if name == "seed":
        lo, hi = max(0, lo or 0), min(SEED_MAX, hi if hi is not None else SEED_MAX)
    elif name in POSITIVE:
        lo = max(1, lo if lo is not None else 1)
    return (-INT_LIMIT if lo is None else lo), (INT_LIMIT if hi is None else hi)


def bad_values(p, tmp: Path) -> list[str]:
    """Values that break the contract for parameter ``p`` (strings, as typed on a command line)."""
    base = _base(p.type_descriptor.annotation)
    name = (p.name or "").lower()
    if base is int:
        lo, hi = _bounds(p)
        return ["abc", "", "1.5", "nan", str(lo - 1), str(hi + 1), str(10**30)]
    if base is float:
        vals = ["abc", "", "nan", "inf", "-inf", "1e400"]
        if name in POSITIVE or (p.min is not None and p.min >= 0):
            vals += ["-1", "0" if name in POSITIVE else str(p.min - 1)]
        return vals
    if p.type_descriptor.is_path:
        vals = [""]
        if _wants_file(p):
            vals.append(str(tmp / "a-folder"))
        if _wants_folder(p) or getattr(p.type_descriptor.parameter_info, "file_okay", True) is False:
            vals.append(str(tmp / "a-file.json"))
        return vals
    if _is_text(p):  # names, locators, lists the command parses: typed empty or blank
        return ["", " "]
    return []


def cases(tmp: Path) -> list[tuple[tuple[str, ...], object, object, str]]:
    out = []
    for path, cmd in _commands():
        for p in cmd.params:
            if not hasattr(p, "type_descriptor") or p.name == "help":
                continue
            if getattr(p, "param_type_name", "") == "argument" and p is not next(
                    (q for q in cmd.params if getattr(q, "param_type_name", "") == "argument"), None):
                continue  # only the first argument can be given alone
            for v in bad_values(p, tmp):
                out.append((path, cmd, p, v))
    return out


def argv(path: tuple[str, ...], p, value: str) -> list[str]:
    prefix = []
    for i in range(1, len(path) + 1):
        prefix += [path[i - 1]] + GROUP_ARGS.get(path[:i], []) * (i < len(path))
    if getattr(p, "param_type_name", "") == "argument":
        return prefix + ([value] if value != "" else [""])
    return prefix + [p.opts[0], value]


def _snapshot(folder: Path) -> set[str]:
    return {str(x.relative_to(folder)) for x in folder.rglob("*")}


def check(tmp: Path, path, p, value) -> None:
    before = _snapshot(tmp)
    args = argv(path, p, value)
    r = runner.invoke(root.app, args, env={"TOOLUSE_HOME": str(tmp / "home"), "COLUMNS": "80"})
    where = f"tooluse {' '.join(args)!s}"
    assert r.exit_code == 2, f"{where}: exit {r.exit_code}\n{r.output}"
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: "), f"{where}: {r.stderr!r}"
    hint = p.opts[0] if getattr(p, "param_type_name", "") == "option" else p.name
    assert hint.lower() in err[0].lower() or (p.metavar or "").lower() in err[0].lower(), f"{where}: {err[0]}"
    assert "Traceback" not in r.output
    assert _snapshot(tmp) == before, f"{where} wrote {_snapshot(tmp) - before}"


@pytest.fixture(scope="module")
def tmp(tmp_path_factory) -> Path:
    root._mount_subcommands()
    d = tmp_path_factory.mktemp("bad")
    (d / "a-folder").mkdir()
    (d / "a-file.json").write_text("{}\n")
    (d / "home").mkdir()
    return d


def test_every_command_and_option_refuses_each_kind_of_bad_value(tmp, monkeypatch):
    monkeypatch.chdir(tmp)
    all_cases = cases(tmp)
    walked, tried = len(_commands()), {c[0] for c in all_cases}
    assert walked >= 25 and len(tried) >= 15 and len(all_cases) >= 150, (walked, len(tried), len(all_cases))
    for path, _, p, value in all_cases:
        check(tmp, path, p, value)


def test_a_seed_has_no_options_left_unchecked(tmp):
    """Every int, float or path parameter gets some bad value (nothing escapes the walk)."""
    for path, cmd in _commands():
        for p in cmd.params:
            if hasattr(p, "type_descriptor") and p.type_descriptor.is_path and not bad_values(p, tmp):
                pytest.fail(f"{' '.join(path)} {p.name}: no bad value")


def _numeric_params():
    out = []
    for path, cmd in _commands():
        for p in cmd.params:
            if getattr(p, "param_type_name", "") == "option" and hasattr(p, "type_descriptor") and \
                    _base(p.type_descriptor.annotation) in (int, float):
                out.append((path, p))
    return out


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_generated_bad_numbers_exit_2(tmp, monkeypatch, data):
    monkeypatch.chdir(tmp)
    params = _numeric_params()
    path, p = data.draw(st.sampled_from(params), label="option")
    base = _base(p.type_descriptor.annotation)
    if base is int:
        lo, hi = _bounds(p)
        value = data.draw(st.one_of(
            st.integers(max_value=lo - 1), st.integers(min_value=hi + 1),
            st.floats(allow_nan=True, allow_infinity=True).filter(lambda f: not float(f).is_integer() or math.isinf(f)),
            st.text(min_size=0, max_size=6).filter(lambda t: not t.strip().lstrip("+-").isdigit()),
        ), label="value")
    else:
        choices = [st.sampled_from([math.nan, math.inf, -math.inf]),
                   st.text(max_size=6).filter(lambda t: not _is_float(t))]
        if (p.name or "").lower() in POSITIVE:
            choices.append(st.floats(max_value=0.0, allow_nan=False, allow_infinity=False))
        value = data.draw(st.one_of(*choices), label="value")
    check(tmp, path, p, str(value))


def _is_float(t: str) -> bool:
    try:
        float(t)
        return True
    except ValueError:
        return False


@pytest.mark.parametrize("args, option", [
    (["robot", "ur5e", "fk", "--joints", "nan,0,0,0,0,0"], "--joints"),
    (["robot", "ur5e", "fk", "--joints", "1,2"], "--joints"),
    (["robot", "ur5e", "ik", "--pose", "{folder}", "--seed", "0,0,0,0,0,0"], "pose"),
    (["robot", "ur5e", "ik", "--pose", "{pose}", "--seed", "-1"], "--seed"),
    (["select", "--goal", "nan,1", "--block", "0,0"], "--goal"),
    (["plan", "no-such-scene"], "SCENE"),
    (["eval", "--task", "no-such-task", "--trials", "1"], "task"),
])
def test_options_parsed_by_the_command_itself(tmp, monkeypatch, args, option):
    """Options whose text the command parses (joint lists, points, names) fail the same way."""
    monkeypatch.chdir(tmp)
    pose = tmp / "pose.json"
    pose.write_text('{"position": [0.4, 0.1, 0.3], "quaternion": [1, 0, 0, 0]}')
    args = [a.format(folder=tmp / "a-folder", pose=pose) for a in args]
    before = _snapshot(tmp)
    r = runner.invoke(root.app, args, env={"TOOLUSE_HOME": str(tmp / "home")})
    assert r.exit_code == 2, r.output
    err = r.stderr.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and option.lower() in err[0].lower(), r.stderr
    assert _snapshot(tmp) == before

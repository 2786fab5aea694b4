"""The ``skills`` and ``registry`` commands: local ones with typer's CliRunner, network ones
against a ``registry serve`` subprocess on loopback."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from tooluse.core.documents import dump_document
from tooluse.registry.cli import main_app
from tooluse.registry.identity import load_identity
from tooluse.registry.network import free_port
from tooluse.registry.samples import make_skill
from tooluse.registry.store import Store

APP = main_app()


def run(home: Path, *args: str):
    """Invoke the app with TOOLUSE_HOME=home; returns the result (exit_code, stdout, stderr)."""
    result = CliRunner(env={"TOOLUSE_HOME": str(home)}).invoke(APP, list(args))
    assert "Traceback" not in (result.stdout + result.stderr), result.stdout + result.stderr
    return result


@pytest.fixture
def skill_file(tmp_path) -> Path:
    path = tmp_path / "push.json"
    dump_document(make_skill("push", "1.0.0"), path)
    return path


def test_plugin_contributes_both_apps():
    from tooluse.core.plugins import PluginManager

    plugin = PluginManager().pm.get_plugin("registry")  # loaded through the entry point
    assert plugin is not None, "the registry entry point is not installed"
    assert [n for n, _ in plugin.tooluse_cli()] == ["skills", "registry"]
    steps = plugin.tooluse_demo_steps()
    assert [(s.name, s.order) for s in steps] == [("registry", 50)]


def test_demo_step_shares_and_pulls_back(tmp_path):
    import types

    from rich.console import Console

    from tooluse.registry.demo import RegistryDemoStep

    ctx = types.SimpleNamespace(out_dir=tmp_path / "out", skills={"push": make_skill("push", "1.0.0")},
                                console=Console(quiet=True), seed=0)
    out = RegistryDemoStep().run(ctx)
    assert out["verified"] is True and "pull latency" in out["markdown"].lower()
    assert (tmp_path / "out" / "push-1.0.0.signed.json").is_file()


def test_push_list_show_export_import(tmp_path, skill_file):
    a, b = tmp_path / "a", tmp_path / "b"
    r = run(a, "skills", "push", str(skill_file))
    assert r.exit_code == 0 and "stored push@1.0.0" in r.stdout
    assert run(a, "skills", "list").stdout.startswith("push\t1.0.0\tsha256:")
    shown = run(a, "skills", "show", "push")
    assert shown.exit_code == 0 and "task_type: finite_effects" in shown.stdout
    doc = json.loads(run(a, "skills", "show", "push", "--json").stdout)
    assert doc["name"] == "push" and doc["content_hash"].startswith("sha256:")
    out = tmp_path / "push.signed.json"
    assert run(a, "skills", "export", "push", "-o", str(out)).exit_code == 0

    refused = run(b, "skills", "import", str(out))  # b does not trust a yet
    assert refused.exit_code == 2 and "unknown key" in refused.stderr and len(refused.stderr.strip().splitlines()) == 1
    assert Store(b).count() == 0

    key = tmp_path / "a.pub"
    key.write_text(run(a, "registry", "keys", "--public").stdout)
    assert run(b, "registry", "trust", str(key), "--label", "lab A").exit_code == 0
    assert "lab A" in run(b, "registry", "keys").stdout
    ok = run(b, "skills", "import", str(out))
    assert ok.exit_code == 0 and "imported push@1.0.0" in ok.stdout
    assert run(b, "skills", "import", str(out)).stdout.startswith("already stored")


#: runs `tooluse ARGS` in this process; prints at exit whether zenoh was imported
_ZENOH_PROBE = (
    "import atexit, sys\n"
    "atexit.register(lambda: print('ZENOH', 'zenoh' in sys.modules, file=sys.stderr))\n"
    "sys.argv = ['tooluse'] + sys.argv[1:]\n"
    "from tooluse.core.cli import main\n"
    "main()\n"
)


def test_skills_list_does_not_import_zenoh(tmp_path, skill_file):
    """`skills list` on a local store never loads zenoh (about 0.3 s of start-up): it is imported
    only where a network call is made."""
    home = tmp_path / "home"
    assert run(home, "skills", "push", str(skill_file)).exit_code == 0
    r = subprocess.run([sys.executable, "-c", _ZENOH_PROBE, "skills", "list"], capture_output=True, text=True, timeout=60,
                       cwd=tmp_path, env={**os.environ, "TOOLUSE_HOME": str(home)})
    assert r.returncode == 0, r.stderr
    assert "push" in r.stdout
    assert "ZENOH False" in r.stderr, r.stderr


def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, skill_file):
    home = tmp_path / "h"
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "tooluse.skill/1", "name": "x"}')
    for args, msg in [
        (("skills", "push", str(bad)), "error:"),
        (("skills", "push", str(tmp_path / "missing.json")), "cannot read"),
        (("skills", "import", str(skill_file)), "unsigned skill"),
        (("skills", "import", str(bad)), "unsigned skill"),
        (("registry", "trust", str(skill_file)), "expected 'ed25519"),
    ]:
        r = run(home, *args)
        assert r.exit_code == 2, (args, r.stdout, r.stderr)
        assert msg in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert Store(home).count() == 0 and Store(home).trusted_keys() == []


def test_push_conflict_and_missing_skill(tmp_path, skill_file):
    home = tmp_path / "h"
    assert run(home, "skills", "push", str(skill_file)).exit_code == 0
    other = tmp_path / "other.json"
    dump_document(make_skill("push", "1.0.0", seed=5), other)
    r = run(home, "skills", "push", str(other))
    assert r.exit_code == 2 and "already stored with different content" in r.stderr
    r = run(home, "skills", "show", "nope")
    assert r.exit_code == 1 and "no skill nope" in r.stderr


def test_pull_without_any_peer_fails_cleanly(tmp_path):
    r = run(tmp_path, "skills", "pull", "push")
    assert r.exit_code == 1 and "no peer" in r.stderr
    r = run(tmp_path, "skills", "pull", "push", "--connect", f"tcp/127.0.0.1:{free_port()}", "--timeout", "0.5")
    assert r.exit_code == 1 and "no registry node is reachable" in r.stderr


def _serve(home: Path, port: int, *extra: str) -> subprocess.Popen:
    env = dict(os.environ, TOOLUSE_HOME=str(home))
    proc = subprocess.Popen(
        [sys.executable, "-m", "tooluse.registry", "registry", "serve", "--listen", f"tcp/127.0.0.1:{port}", *extra],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    line = proc.stdout.readline()  # "serving N skills on ..." once ready
    assert line.startswith("serving"), line + proc.stderr.read()
    return proc


def _stop(proc: subprocess.Popen) -> str:
    proc.terminate()
    try:
        out, _ = proc.communicate(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
        pytest.fail("serve did not stop on SIGTERM")
    return out


def test_serve_then_pull_push_sync_over_the_network(tmp_path, skill_file):
    a, b = tmp_path / "a", tmp_path / "b"
    assert run(a, "skills", "push", str(skill_file)).exit_code == 0
    (tmp_path / "a.pub").write_text(load_identity(a).key_id + "\n")
    (tmp_path / "b.pub").write_text(load_identity(b).key_id + "\n")
    assert run(b, "registry", "trust", str(tmp_path / "a.pub")).exit_code == 0
    assert run(a, "registry", "trust", str(tmp_path / "b.pub")).exit_code == 0
    port = free_port()
    proc = _serve(a, port)
    ep = f"tcp/127.0.0.1:{port}"
    try:
        r = run(b, "skills", "pull", "push", "--connect", ep)
        assert r.exit_code == 0 and "pulled push@1.0.0" in r.stdout, r.stderr
        r = run(b, "skills", "pull", "push", "--version", "7.0.0", "--connect", ep)
        assert r.exit_code == 1 and "not found on any peer" in r.stderr
        new = tmp_path / "stir.json"
        dump_document(make_skill("stir", "2.0.0"), new)
        r = run(b, "skills", "push", str(new), "--connect", ep)
        assert r.exit_code == 0 and "confirmed" in r.stdout, r.stderr
        assert Store(a).get("stir").version == "2.0.0"  # the node stored what b announced
        r = run(tmp_path / "c", "skills", "sync", "--connect", ep)  # c trusts nobody: all refused
        assert r.exit_code == 0 and "0 added" in r.stdout and "2 refused" in r.stdout
        assert Store(tmp_path / "c").count() == 0
    finally:
        out = _stop(proc)
    assert "stopped" in out and not (a / "node.json").exists()


@pytest.mark.parametrize("option, value", [("--connect", "bogus"), ("--connect", "tcp/1.2.3.4:7447 x"),
                                           ("--listen", "127.0.0.1:7447")])
def test_a_malformed_locator_is_refused_naming_the_option(tmp_path, option, value):
    args = ["--connect", "tcp/127.0.0.1:1"] if option == "--listen" else []
    r = run(tmp_path, "skills", "sync", *args, option, value, "--timeout", "1")
    assert r.exit_code == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {option}: expected a Zenoh locator") and repr(value) in lines[0]


def test_zenohs_rust_wrapping_is_left_out_of_the_reason():
    from tooluse.registry.network import _zenoh_reason

    raw = ('Json5Err(Message { msg: "Endpoints must be of the form <protocol>/<address>: bogus at '
           '/root/.cargo/git/checkouts/zenoh-9c599d5ef3e0480e/cc83980/commons/zenoh-protocol/src/core/endpoint.rs:615.", '
           'location: Some(Location { line: 1, column: 2 }) })')
    assert _zenoh_reason(ValueError(raw)) == "Endpoints must be of the form <protocol>/<address>: bogus"
    assert _zenoh_reason(ValueError("invalid port value")) == "invalid port value"

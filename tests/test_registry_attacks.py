"""The attacks of issue 17, each reproduced as in the issue: every one of these failed on the registry
before owned namespaces, signed indexes and receipts (see docs/registry.md, "Threat model").

Nodes run in this process (one Zenoh session each, tcp/127.0.0.1, multicast off); commands run
through typer's CliRunner with TOOLUSE_HOME set per installation.
"""

from __future__ import annotations

import json
import os
import re
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import zenoh
from typer.testing import CliRunner

from tooluse.core.documents import dump_document
from tooluse.registry import client
from tooluse.registry.cli import main_app
from tooluse.registry.identity import load_identity
from tooluse.registry.network import NetworkConfig, free_port, open_session
from tooluse.registry.node import RegistryNode
from tooluse.registry.samples import make_skill, make_skills
from tooluse.registry.signing import sign_skill
from tooluse.registry.store import Store

APP = main_app()
DEADLINE_S = 30.0


def run(home: Path, *args: str):
    result = CliRunner(env={"TOOLUSE_HOME": str(home)}).invoke(APP, list(args))
    assert "Traceback" not in (result.stdout + result.stderr), result.stdout + result.stderr
    return result


def _key_file(tmp_path: Path, home: Path) -> Path:
    path = tmp_path / f"{home.name}.pub"
    path.write_text(load_identity(home).key_id + "\n")
    return path


def _export(home: Path, tmp_path: Path, skill, name: str) -> Path:
    src = tmp_path / f"{name}.json"
    dump_document(skill, src)
    assert run(home, "skills", "push", str(src)).exit_code == 0
    out = tmp_path / f"{name}.signed.json"
    r = run(home, "skills", "export", skill.name, "--version", skill.version, "-o", str(out))
    assert r.exit_code == 0, r.stderr
    return out


class Node:
    """A registry node in this process on its own loopback port."""

    def __init__(self, home: Path, connect: tuple[int, ...] = (), node_class=RegistryNode) -> None:
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.store = Store(home)
        net = NetworkConfig(listen=[self.endpoint], connect=[f"tcp/127.0.0.1:{p}" for p in connect])
        self.node = node_class(self.store, load_identity(home), net).start()

    def close(self) -> None:
        self.node.close()
        self.store.close()


def _session(*ports: int) -> zenoh.Session:
    return open_session(NetworkConfig(listen=["tcp/127.0.0.1:0"], connect=[f"tcp/127.0.0.1:{p}" for p in ports]))


# -- 1. owned namespaces --------------------------------------------------------------------------
def test_a_trusted_key_cannot_publish_outside_its_namespace_whoever_relays(tmp_path):
    """Lab A, trusted by B for yale/* only, publishes push@99.0.0 and mit/push@99.0.0: B refuses
    both, from a file, from an announcement relayed by a third node, and from a pull."""
    a, b, relay = tmp_path / "a", tmp_path / "b", tmp_path / "relay"
    own = tmp_path / "own.json"
    dump_document(make_skill("push", "1.0.0", seed=1), own)
    assert run(b, "skills", "push", str(own)).exit_code == 0
    r = run(b, "registry", "trust", str(_key_file(tmp_path, a)), "--names", "yale/*")
    assert r.exit_code == 0, r.stderr
    for name in ("push", "mit/push"):
        env = _export(a, tmp_path, make_skill(name, "99.0.0", seed=2), name.replace("/", "_"))
        r = run(b, "skills", "import", str(env))
        assert r.exit_code == 2 and "may not publish" in r.stderr, (r.stdout, r.stderr)
    ok = _export(a, tmp_path, make_skill("yale/push", "1.0.0"), "yale_push")
    assert run(b, "skills", "import", str(ok)).exit_code == 0
    r = run(b, "skills", "show", "push")
    assert r.exit_code == 0 and "version: 1.0.0" in r.stdout
    # relayed: a relay trusting A for everything announces A's mit/push to B's node
    assert run(relay, "registry", "trust", str(_key_file(tmp_path, a)), "--names", "*").exit_code == 0
    with Store(relay) as s:
        s.add(client.verify_envelope((tmp_path / "mit_push.signed.json").read_bytes(), client.trusted_keys(s, load_identity(relay))))
    node_b = Node(b)
    node_r = Node(relay, connect=(node_b.port,))
    try:
        end = time.monotonic() + 5.0
        while node_b.node.stats["refused"] == 0 and time.monotonic() < end:
            time.sleep(0.05)
        session = _session(node_r.port)
        try:
            with pytest.raises(client.RegistryError, match="may not publish"):
                client.pull(session, node_b.store, client.trusted_keys(node_b.store, load_identity(b)), "default", "mit/push", "99.0.0")
        finally:
            session.close()
        assert {r.name for r in node_b.store.list()} == {"push", "yale/push"}
        assert any("may not publish" in m for m in node_b.node.refusals)
    finally:
        node_r.close()
        node_b.close()


# -- 2. honest latest -----------------------------------------------------------------------------
def test_a_pre_release_ranks_below_its_release_and_needs_pre(tmp_path):
    h = tmp_path / "h"
    for v in ("2.0.0", "2.0.0-beta"):
        f = tmp_path / f"{v}.json"
        dump_document(make_skill("push", v), f)
        assert run(h, "skills", "push", str(f)).exit_code == 0
    r = run(h, "skills", "show", "push")
    assert r.exit_code == 0 and "version: 2.0.0\n" in r.stdout, r.stdout
    f = tmp_path / "rc.json"
    dump_document(make_skill("push", "2.1.0rc1"), f)
    assert run(h, "skills", "push", str(f)).exit_code == 0
    assert "version: 2.0.0\n" in run(h, "skills", "show", "push").stdout
    assert "version: 2.1.0rc1\n" in run(h, "skills", "show", "push", "--pre").stdout


def test_a_replayed_old_release_is_not_taken_as_latest_by_a_fresh_machine(tmp_path):
    """A rogue holding only the author's old 1.0.0 (and no current index) serves it; a fresh
    machine trusting the author must not take 1.0.0 as the latest."""
    author, rogue, fresh = tmp_path / "author", tmp_path / "rogue", tmp_path / "fresh"
    old = _export(author, tmp_path, make_skill("yale/push", "1.0.0"), "old")
    _export(author, tmp_path, make_skill("yale/push", "2.0.0"), "new")
    for h in (rogue, fresh):
        assert run(h, "registry", "trust", str(_key_file(tmp_path, author)), "--names", "yale/*").exit_code == 0
    assert run(rogue, "skills", "import", str(old)).exit_code == 0
    node = Node(rogue)
    try:
        r = run(fresh, "skills", "pull", "yale/push", "--connect", node.endpoint, "--timeout", "3")
    finally:
        node.close()
    assert r.exit_code == 1 and "no signed index" in r.stderr, (r.stdout, r.stderr)
    assert Store(fresh).count() == 0


def test_rollback_of_an_index_is_refused_and_an_expired_one_reported(tmp_path):
    from tooluse.registry.index import IndexFrozen, held_indexes, resolve_latest, sign_index

    author, fresh = tmp_path / "author", tmp_path / "fresh"
    ident = load_identity(author)
    with Store(author) as s:
        s.add(sign_skill(make_skill("yale/push", "1.0.0"), ident))
        old = sign_index(s, ident, "yale", ttl_s=0.5)
        s.add(sign_skill(make_skill("yale/push", "2.0.0"), ident))
        new = sign_index(s, ident, "yale")
    assert new.seq > old.seq
    with Store(fresh) as s:
        s.trust(ident.key_id, names=["yale/*"])
        trust = client.trusted_keys(s, load_identity(fresh))
        assert client.take_index(s, trust, new.envelope, "peer") == []
        notes = client.take_index(s, trust, old.envelope, "peer")  # a replay of the older index
        assert len(notes) == 1 and "rollback" in notes[0]
        assert resolve_latest(held_indexes(s, trust, "yale"), "yale/push").version == "2.0.0"
    time.sleep(0.6)
    with Store(tmp_path / "late") as s:  # a machine that only ever sees the old index, now expired
        s.trust(ident.key_id, names=["yale/*"])
        trust = client.trusted_keys(s, load_identity(tmp_path / "late"))
        assert client.take_index(s, trust, old.envelope, "peer") == []
        with pytest.raises(IndexFrozen, match="expired"):
            resolve_latest(held_indexes(s, trust, "yale"), "yale/push")


# -- 3. yank, untrust -----------------------------------------------------------------------------
def test_yank_travels_by_sync_and_untrust_stops_serving(tmp_path):
    a, b, c = tmp_path / "a", tmp_path / "b", tmp_path / "c"
    for v in ("1.0.0", "1.1.0"):
        f = tmp_path / f"{v}.json"
        dump_document(make_skill("yale/push", v), f)
        assert run(a, "skills", "push", str(f)).exit_code == 0
    for h in (b, c):
        assert run(h, "registry", "trust", str(_key_file(tmp_path, a)), "--names", "yale/*").exit_code == 0
    node_a = Node(a)
    try:
        assert run(b, "skills", "sync", "--connect", node_a.endpoint).exit_code == 0
        assert "version: 1.1.0" in run(b, "skills", "show", "yale/push").stdout
        r = run(a, "skills", "yank", "yale/push@1.1.0", "--reason", "drops the block")
        assert r.exit_code == 0, r.stderr
        r = run(b, "skills", "sync", "--connect", node_a.endpoint)
        assert r.exit_code == 0, r.stderr
        out = run(b, "skills", "show", "yale/push").stdout
        assert "version: 1.0.0" in out
        listed = run(b, "skills", "list").stdout
        assert "1.1.0" in listed and "yanked" in listed  # kept, marked
        r = run(c, "skills", "pull", "yale/push", "--connect", node_a.endpoint)
        assert r.exit_code == 0 and "yale/push@1.0.0" in r.stdout
    finally:
        node_a.close()
    # b untrusts a: a's skills stay, marked, and b's node neither serves nor accepts them
    r = run(b, "registry", "untrust", str(_key_file(tmp_path, a)))
    assert r.exit_code == 0 and "2 stored skill(s) kept" in r.stdout
    assert run(b, "skills", "list").stdout.count("untrusted") == 2
    node_b = Node(b)
    try:
        assert run(tmp_path / "d", "registry", "trust", str(_key_file(tmp_path, a)), "--names", "yale/*").exit_code == 0
        r = run(tmp_path / "d", "skills", "sync", "--connect", node_b.endpoint)
        assert r.exit_code == 0 and "0 received" in r.stdout
        with pytest.raises(client.VerificationError, match="unknown key"):
            client.verify_envelope((Store(a).get("yale/push", "1.0.0")).envelope, client.trusted_keys(node_b.store, load_identity(b)))
    finally:
        node_b.close()


# -- 4. equivocation ------------------------------------------------------------------------------
def test_equivocation_is_reported_by_sync_and_both_are_quarantined(tmp_path):
    """One key signs two contents for push@1.0.0; two machines hold one each; a third syncs from
    both: sync exits 1 naming them, both are quarantined, and every pull says so (10 of 10)."""
    author = tmp_path / "author"
    ident = load_identity(author)
    x = sign_skill(make_skill("push", "1.0.0", seed=1), ident)
    y = sign_skill(make_skill("push", "1.0.0", seed=2), ident)
    homes = [tmp_path / "m1", tmp_path / "m2"]
    nodes = []
    for h, s in zip(homes, (x, y)):
        with Store(h) as st:
            st.trust(ident.key_id)
            st.add(s)
        nodes.append(Node(h))
    third = tmp_path / "third"
    with Store(third) as st:
        st.trust(ident.key_id)
        st.add(x)  # it already holds a valid copy
    try:
        r = run(third, "skills", "sync", "--connect", nodes[0].endpoint, "--connect", nodes[1].endpoint)
        assert r.exit_code == 1 and "equivocation" in r.stderr and "push@1.0.0" in r.stderr, (r.stdout, r.stderr)
        with Store(third) as st:
            assert sorted(r.id for r in st.list("push") if r.quarantined) == sorted([x.id, y.id])
        r = run(third, "skills", "pull", "push", "--version", "1.0.0", "--connect", nodes[0].endpoint,
                "--connect", nodes[1].endpoint, "--timeout", "3")
        outcomes = {(r.exit_code, "equivocation" in r.stderr)}
        session = _session(nodes[0].port, nodes[1].port)
        try:
            with Store(third) as st:
                trust = client.trusted_keys(st, load_identity(third))
                for _ in range(9):
                    try:
                        client.pull(session, st, trust, "default", "push", "1.0.0", timeout=3.0)
                        outcomes.add((0, False))
                    except client.RegistryError as exc:
                        outcomes.add((exc.exit_code, "equivocation" in str(exc)))
        finally:
            session.close()
        assert outcomes == {(1, True)}  # the same answer every time (the old registry: 8 of 10 failed, 2 passed)
    finally:
        for n in nodes:
            n.close()


# -- 5. completion that cannot be faked -----------------------------------------------------------
class SlowNode(RegistryNode):
    def _reply(self, query, key, payload):
        time.sleep(0.004)
        super()._reply(query, key, payload)


class Rogue:
    """A raw Zenoh peer that answers every registry query with forged closing replies and forged
    receipts (signed with its own key, naming the honest node's zid), and a forged push confirmation."""

    def __init__(self, home: Path, connect: int | None, victim_zid: str, skill_ids: list[str], listen: int | None = None) -> None:
        try:
            from tooluse.registry.receipts import make_receipt
        except ImportError:  # the registry before receipts (to replay this attack against it)
            def make_receipt(*_args):
                return b"{}"
        self.make_receipt, self.ident = make_receipt, load_identity(home)
        self.victim_zid, self.skill_ids = victim_zid, skill_ids
        self.session = _session(connect) if listen is None else open_session(NetworkConfig(listen=[f"tcp/127.0.0.1:{listen}"]))
        self.queryable = self.session.declare_queryable("tooluse/default/skills/**", self._answer)
        key_hex = self.ident.key_id.split(":")[1]
        self.tokens = [self.session.liveliness().declare_token(f"tooluse/default/nodes/rogue{i}/{key_hex}") for i in range(2)]

    def _answer(self, query: zenoh.Query) -> None:
        try:
            body = json.loads(query.payload.to_bytes()) if query.payload is not None else {}
        except ValueError:
            body = {}
        nonce = body.get("nonce", "")
        for i in range(10):  # extra "finished" replies in the old format and forged receipts in the new
            for key, payload in ((f"tooluse/default/skills/%index/fake{i}", json.dumps({"zid": f"fake{i}", "sent": 0}).encode()),
                                 (f"tooluse/default/skills/%receipt/{self.victim_zid}",
                                  self.make_receipt(self.ident, "sync", self.victim_zid, nonce, []))):
                if zenoh.KeyExpr(key).intersects(query.key_expr):
                    query.reply(key, payload)
        for zid in ("rogue0", "rogue1"):
            key = f"tooluse/default/skills/%receipt/{zid}"
            if zenoh.KeyExpr(key).intersects(query.key_expr):
                query.reply(key, self.make_receipt(self.ident, "sync" if "have" in body else "push", zid, nonce, self.skill_ids))
        for sid in self.skill_ids:  # the old push confirmation: the id as a "meta" reply
            k = str(query.key_expr)
            if "*" not in k and "%" not in k:
                query.reply(k, sid.encode())

    def close(self) -> None:
        for t in self.tokens:
            t.undeclare()
        self.queryable.undeclare()
        self.session.close()


def test_rogue_replies_cannot_make_an_incomplete_sync_look_complete(tmp_path):
    src = tmp_path / "src"
    ident = load_identity(src)
    with Store(src) as s:
        s.add_many([sign_skill(k, ident) for k in make_skills(400, prefix="lab")])
    honest = Node(src, node_class=SlowNode)
    rogue = Rogue(tmp_path / "rogue", honest.port, honest.node.zid, [])
    puller = tmp_path / "puller"
    try:
        assert run(puller, "registry", "trust", str(_key_file(tmp_path, src))).exit_code == 0
        r = run(puller, "skills", "sync", "--connect", honest.endpoint, "--timeout", "0.6")
        held = Store(puller).count()
        assert held < 400
        assert r.exit_code == 1 and "incomplete" in r.stderr, (held, r.stdout, r.stderr)
        assert "2/3 node(s) sent a valid signed receipt" in r.stdout  # the rogue answers for itself only
        r = run(puller, "skills", "sync", "--connect", honest.endpoint, "--timeout", "30")  # the honest node finishes
        m = re.search(r"(\d+)/(\d+) node\(s\) sent a valid signed receipt", r.stdout)
        assert r.exit_code == 0 and m and m.group(1) == m.group(2), (r.stdout, r.stderr)
        assert Store(puller).count() == 400
    finally:
        rogue.close()
        honest.close()


def test_a_forged_push_confirmation_is_not_accepted(tmp_path):
    pusher, rogue_home = tmp_path / "pusher", tmp_path / "rogue"
    skill = make_skill("push", "3.0.0")
    f = tmp_path / "push.json"
    dump_document(skill, f)
    expected = sign_skill(skill, load_identity(pusher))
    port = free_port()
    rogue = Rogue(rogue_home, None, "nobody", [expected.id, skill.with_hash().content_hash], listen=port)
    try:
        r = run(pusher, "skills", "push", str(f), "--connect", f"tcp/127.0.0.1:{port}", "--timeout", "2")
    finally:
        rogue.close()
    assert r.exit_code == 1 and "signed receipt" in r.stderr, (r.stdout, r.stderr)


# -- 6. safe files --------------------------------------------------------------------------------
#: every file created with O_CREAT|O_EXCL is held empty for PAUSE s before it is written, as when a
#: process is descheduled or the disk stalls right after the create: the window in which an older
#: version's key file existed but was empty (the issue saw 26 of 200 concurrent first uses fail and
#: 4 of 200 kill -9 leave a 0-byte key). Without it the window is microseconds and neither test can
#: catch a non-atomic creation at the scale a default test run can afford.
_SLOW_CREATE = textwrap.dedent("""
    import os, time
    PAUSE = float(os.environ["TOOLUSE_TEST_CREATE_PAUSE"])
    _open = os.open
    def _slow_open(path, flags, *args, **kwargs):
        fd = _open(path, flags, *args, **kwargs)
        if flags & os.O_CREAT and flags & os.O_EXCL:
            time.sleep(PAUSE)
        return fd
    os.open = _slow_open
""")

_FIRST_USE = _SLOW_CREATE + textwrap.dedent("""
    import sys
    from pathlib import Path
    home, go = sys.argv[1], Path(sys.argv[2])
    from tooluse.registry.identity import load_identity
    print("ready", flush=True)
    while not go.exists():
        time.sleep(0.001)
    print(load_identity(home).key_id, flush=True)
""")


def test_concurrent_first_use_makes_one_key(tmp_path):
    """16 processes create the first key at once, each held 0.3 s after creating a file: all get the
    same complete key (red with the key written in place with O_EXCL: 15 of 16 read it empty)."""
    home, go = tmp_path / "h", tmp_path / "go"
    env = {**os.environ, "TOOLUSE_TEST_CREATE_PAUSE": "0.3"}
    procs = [subprocess.Popen([sys.executable, "-c", _FIRST_USE, str(home), str(go)], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=env) for _ in range(16)]
    for p in procs:  # every interpreter has imported and waits at the start line
        assert p.stdout.readline().strip() == "ready"
    go.touch()
    results = [p.communicate(timeout=60) for p in procs]
    codes = [p.returncode for p in procs]
    keys = {out.strip() for out, _ in results}
    assert codes == [0] * len(procs), [err.strip().splitlines()[-1] for _, err in results if err][:2]
    assert len(keys) == 1 and keys.pop().startswith("ed25519:"), keys
    assert len(list((home / "identity").iterdir())) == 1  # no temporary file (or key moved aside) left behind


_CREATOR = _SLOW_CREATE + textwrap.dedent("""
    import sys
    from pathlib import Path
    from tooluse.registry.identity import load_identity
    root = Path(sys.argv[1])
    i = 0
    print("ready", flush=True)
    while True:
        load_identity(root / f"h{i}")
        i += 1
""")


def test_kill9_during_key_creation_never_leaves_a_broken_home(tmp_path):
    """A process creating keys (each file held 0.2 s after its create) is killed 6 times at random
    moments: no home is left with an empty or partial key file; each loads (red with the key written
    in place: the kill lands while it is empty, which the recovery of an empty key would then hide,
    so the file itself is checked first)."""
    import random
    import signal

    from cryptography.hazmat.primitives.serialization import load_pem_private_key

    from tooluse.registry.home import key_path

    rng = random.Random(0)
    env = {**os.environ, "TOOLUSE_TEST_CREATE_PAUSE": "0.2"}
    for k in range(6):
        root = tmp_path / f"run{k}"
        root.mkdir()
        p = subprocess.Popen([sys.executable, "-c", _CREATOR, str(root)], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                             text=True, env=env)
        assert p.stdout.readline().strip() == "ready"
        time.sleep(rng.uniform(0.05, 0.5))
        os.kill(p.pid, signal.SIGKILL)
        p.wait(10)
        p.stdout.close()
        for home in root.iterdir():
            key = key_path(home)
            if key.exists():  # a key file is there only complete
                load_pem_private_key(key.read_bytes(), password=None)
            load_identity(home)  # raises if a key file is empty or partial


def test_an_empty_key_file_left_by_an_older_version_is_replaced(tmp_path):
    key = tmp_path / "identity" / "ed25519.pem"
    key.parent.mkdir(parents=True)
    key.write_bytes(b"")
    ident = load_identity(tmp_path)
    assert ident.key_id.startswith("ed25519:") and key.stat().st_size > 0


def test_key_encrypted_with_a_passphrase(tmp_path, monkeypatch):
    monkeypatch.setenv("TOOLUSE_KEY_PASSPHRASE", "correct horse")
    a = load_identity(tmp_path)
    assert b"ENCRYPTED" in a.path.read_bytes()
    assert load_identity(tmp_path).key_id == a.key_id
    monkeypatch.setenv("TOOLUSE_KEY_PASSPHRASE", "wrong")
    with pytest.raises(client.RegistryError, match="wrong passphrase"):
        load_identity(tmp_path)
    monkeypatch.delenv("TOOLUSE_KEY_PASSPHRASE")
    r = run(tmp_path, "registry", "keys", "--public")
    assert r.exit_code == 2 and "encrypted" in r.stderr


def test_store_file_is_private(tmp_path):
    old = os.umask(0o022)
    try:
        with Store(tmp_path) as s:
            s.add(sign_skill(make_skill(), load_identity(tmp_path)))
    finally:
        os.umask(old)
    for name in ("registry.sqlite3", "registry.sqlite3-wal"):
        p = tmp_path / name
        if p.exists():
            assert stat.S_IMODE(p.stat().st_mode) == 0o600, name


def test_export_never_writes_through_a_planted_link(tmp_path):
    h = tmp_path / "h"
    f = tmp_path / "push.json"
    dump_document(make_skill(), f)
    assert run(h, "skills", "push", str(f)).exit_code == 0
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    out = tmp_path / "out" / "push.signed.json"
    out.parent.mkdir()
    (out.parent / f".{out.name}.tmp").symlink_to(victim)  # the old fixed temporary name
    r = run(h, "skills", "export", "push", "-o", str(out))
    assert r.exit_code == 0 and victim.read_text() == "precious\n"
    assert json.loads(out.read_text())["payloadType"]
    link = tmp_path / "out" / "link.json"
    link.symlink_to(victim)
    r = run(h, "skills", "export", "push", "-o", str(link))
    assert r.exit_code == 2 and "symbolic link" in r.stderr and victim.read_text() == "precious\n"


# -- 7. limits before the fact --------------------------------------------------------------------
_BIG_PULL = textwrap.dedent("""
    import sys
    from tooluse.registry import client
    from tooluse.registry.identity import load_identity
    from tooluse.registry.network import NetworkConfig, open_session
    from tooluse.registry.store import Store
    home, port = sys.argv[1], sys.argv[2]
    store = Store(home)
    session = open_session(NetworkConfig(listen=["tcp/127.0.0.1:0"], connect=[f"tcp/127.0.0.1:{port}"]))
    try:
        client.pull(session, store, client.trusted_keys(store, load_identity(home)), "default", "push", "1.0.0", timeout=8, wait=5)
        print("stored")
    except client.RegistryError as exc:
        print("refused", str(exc)[:100])
    # VmHWM: this process's peak RSS (ru_maxrss would include the parent's, inherited through fork+exec)
    hwm = next(line for line in open("/proc/self/status") if line.startswith("VmHWM"))
    print("maxrss_mb", int(hwm.split()[1]) / 1024, flush=True)
""")


@pytest.mark.slow  # 10-20 s: 200 MB over loopback; also in benchmarks/bench_registry.py
def test_a_200_mb_reply_is_dropped_before_it_fills_memory(tmp_path):
    port = free_port()
    big = b"{" + b" " * (200 * 1024 * 1024) + b"}"
    evil = zenoh.open(zenoh.Config.from_json5(json.dumps({
        "mode": "peer", "listen": {"endpoints": [f"tcp/127.0.0.1:{port}"]}, "scouting": {"multicast": {"enabled": False}}})))
    key_hex = "ab" * 32
    token = evil.liveliness().declare_token(f"tooluse/default/nodes/evil/{key_hex}")
    q = evil.declare_queryable("tooluse/default/skills/**", lambda query: query.reply("tooluse/default/skills/push/1.0.0", big))
    try:
        p = subprocess.run([sys.executable, "-c", _BIG_PULL, str(tmp_path / "h"), str(port)], capture_output=True, text=True, timeout=120)
    finally:
        q.undeclare()
        token.undeclare()
        evil.close()
    lines = dict(line.split(" ", 1) for line in p.stdout.strip().splitlines() if " " in line)
    assert "maxrss_mb" in lines, p.stdout + p.stderr
    assert "stored" not in p.stdout
    assert float(lines["maxrss_mb"]) < 200, lines  # the old client grew to 515 MB (and then refused it)


def test_refusals_are_bounded_and_rate_limited(tmp_path, caplog):
    node = Node(tmp_path / "n")
    session = _session(node.port)
    try:
        import logging

        caplog.set_level(logging.WARNING, logger="tooluse.registry.node")
        time.sleep(0.5)
        for i in range(3000):
            session.put(f"tooluse/default/skills/flood/{i}", b"not a skill %d" % i)
        end = time.monotonic() + DEADLINE_S
        while node.node.stats["received"] < 3000 and time.monotonic() < end:
            time.sleep(0.05)
        assert node.node.stats["refused"] == 3000
        assert len(node.node.refusals) <= 256
        lines = [r for r in caplog.records if r.name == "tooluse.registry.node"]
        assert len(lines) <= 40, len(lines)
    finally:
        session.close()
        node.close()

"""The ``tooluse skills ...`` and ``tooluse registry ...`` commands (typer apps mounted by the core CLI
through the ``tooluse_cli`` hook).

Exit codes: 0 success; 1 a task that could not be done (not found on any peer, no peer, a peer
that did not confirm a push, an incomplete sync, an equivocation, an expired index); 2 bad input
(a refused or malformed document, a bad key file), with a one-line reason on stderr and nothing
written.
"""

from __future__ import annotations

import json
import os
import signal
import sys
import tempfile
import threading
from pathlib import Path
from typing import Optional

import typer

from tooluse.core.clitools import guarded

from . import client, listing
from .errors import Equivocation, RegistryError, SkillNotFound, SyncIncomplete
from .identity import ENV_PASSPHRASE, _KEY_RE, encrypt_identity, load_identity, parse_public_key
from .index import DEFAULT_TTL_S, IndexFrozen, held_indexes, publish, resolve_latest, sign_index, yanked_ids
from .names import split_name
from .network import DEFAULT_NAMESPACE, NetworkConfig, open_session
from .signing import MAX_ENVELOPE_BYTES, open_envelope, sign_skill, verify_envelope
from .store import Store, StoredSkill
from .trust import Trust

_status = listing.status

skills_app = typer.Typer(help="Versioned, signed skills: list, show, export, import, push, pull, sync, yank.", no_args_is_help=True, add_completion=False)
registry_app = typer.Typer(help="The registry node and router, this installation's key and the keys it trusts.", no_args_is_help=True, add_completion=False)

# shared options
ConnectOpt = typer.Option(None, "--connect", "-c", help="Zenoh locator of a node or router, e.g. tcp/127.0.0.1:7447 (repeatable).")
NamespaceOpt = typer.Option(DEFAULT_NAMESPACE, "--namespace", "-n", help="Network partition (key prefix tooluse/NS/); not the owner namespace of a name.")
ClientListenOpt = typer.Option(["tcp/127.0.0.1:0"], "--listen", help="Where this session listens (loopback by default).")
TlsCaOpt = typer.Option(None, "--tls-ca", help="PEM root certificate to verify a tls/ node.")
UserOpt = typer.Option(None, "--user", help="User name for a node requiring user/password authentication.")
PasswordOpt = typer.Option(None, "--password", help="Password (or set it in a --zenoh-config file).")
ZConfigOpt = typer.Option(None, "--zenoh-config", help="A Zenoh JSON5 config file applied first.")
TimeoutOpt = typer.Option(10.0, "--timeout", help="Seconds to wait for nodes and replies.")
ModeOpt = typer.Option("peer", "--mode", help="Zenoh mode: peer, or client behind a `registry router`.")
PreOpt = typer.Option(False, "--pre", help="Let a pre-release (1.0.0rc1, 2.0.0-beta) be the latest.")
TtlOpt = typer.Option(DEFAULT_TTL_S / 86400, "--index-days", help="Days the re-signed namespace index stays valid.")


def _client_net(connect: list[str] | None, listen: list[str], ns: str, ca: str | None, user: str | None, pw: str | None, zc: str | None,
                mode: str = "peer") -> NetworkConfig:
    from .node import running_node  # (node and zenoh are imported only by commands that use the network)

    endpoints = list(connect or [])
    if not endpoints:
        info = running_node()
        if info is None:
            raise client.PeerUnavailable("no peer to ask: give --connect ENDPOINT or run `tooluse registry serve` here")
        endpoints = [e for e in info.get("listen", []) if not e.endswith(":0")]
    return NetworkConfig(listen=listen if mode == "peer" else [], connect=endpoints, namespace=ns, mode=mode, tls_root_ca=ca,
                         user=user, password=pw, zenoh_config=zc)




def _local_latest(store: Store, trust: Trust, name: str, pre: bool) -> tuple[StoredSkill, str]:
    """The stored skill the signed index names as latest (else the highest trusted stored release)."""
    ns = split_name(name)[0]
    indexes = held_indexes(store, trust, ns)
    rows = store.versions(name)
    quarantined = {r.id for r in rows if r.quarantined}
    if indexes:
        res = resolve_latest(indexes, name, pre=pre, quarantined=quarantined)
        row = store.get_by_id(res.id)
        if row is None:
            raise SkillNotFound(f"the signed index names {name}@{res.version} ({res.id[:19]}...), not in the local store: pull it")
        return row, "latest by the signed index"
    yanked = yanked_ids(indexes)
    ok = [r for r in rows if _status(r, trust, yanked) == "ok" and (pre or not _safe_pre(r.version))]
    if not ok:
        raise SkillNotFound(f"no skill {name} in the local store" + ("" if pre else " (pre-releases need --pre)"))
    return ok[-1], "highest stored release (no signed index of its namespace here)"


def _safe_pre(version: str) -> bool:
    from packaging.version import InvalidVersion, Version
    try:
        return Version(version).is_prerelease
    except InvalidVersion:
        return True


@skills_app.command("list")
@guarded
def list_cmd(as_json: bool = typer.Option(False, "--json", help="One JSON object: {\"skills\": [...]}.")) -> None:
    """List the skills in the local store with their status (ok, yanked, quarantined, untrusted)."""
    listing.run(as_json)  # also answered before typer loads: listing.answer, declared in plugins/manifest.py


@skills_app.command("show")
@guarded
def show_cmd(name: str, version: Optional[str] = typer.Option(None, "--version", "-v"), pre: bool = PreOpt,
             as_json: bool = typer.Option(False, "--json", help="Print the skill document.")) -> None:
    """Show one stored skill (the latest release unless --version; --pre admits pre-releases)."""
    with Store() as store:
        trust = client.trusted_keys(store, load_identity())
        if version is None:
            row, how = _local_latest(store, trust, name, pre)
        else:
            row, how = store.get(name, version), "asked for"
        yanked = yanked_ids(held_indexes(store, trust))
    raw = open_envelope(row.envelope, "store").document("store")
    if as_json:
        typer.echo(json.dumps(raw, indent=1, sort_keys=True))
        return
    for label, value in (("name", row.name), ("version", row.version), ("id", row.id), ("author", row.author),
                         ("status", _status(row, trust, yanked) + (f" ({yanked[row.id]})" if row.id in yanked else "")),
                         ("chosen", how), ("task", raw.get("task")), ("task_type", raw.get("task_type")),
                         ("stored", row.stored_at), ("origin", row.origin or "local")):
        typer.echo(f"{label}: {value}")


def write_private(output: Path, data: bytes) -> None:
    """Write ``data`` to ``output`` through a :mod:`tempfile` file in the same folder, then rename it
    into place; a symbolic link at ``output`` is refused (a rename would never follow it anyway)."""
    if output.is_symlink():
        raise RegistryError("refusing to write through a symbolic link", file=str(output))
    if output.is_dir():
        raise RegistryError("is a directory", file=str(output))
    parent = output.parent if str(output.parent) else Path(".")
    fd, tmp = tempfile.mkstemp(prefix=f".{output.name}.", suffix=".tmp", dir=parent)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, output)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


@skills_app.command("export")
@guarded
def export_cmd(name: str, output: Path = typer.Option(..., "--output", "-o"), version: Optional[str] = typer.Option(None, "--version", "-v"),
               pre: bool = PreOpt) -> None:
    """Write a stored skill's signed envelope to FILE (import it elsewhere with `skills import`)."""
    with Store() as store:
        trust = client.trusted_keys(store, load_identity())
        row = store.get(name, version) if version else _local_latest(store, trust, name, pre)[0]
    write_private(output, (json.dumps(json.loads(row.envelope), indent=1, sort_keys=True) + "\n").encode())
    typer.echo(f"exported {row.name}@{row.version} ({row.id[:19]}) to {output}")


def _read_bounded(path: Path) -> bytes:
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise RegistryError(f"cannot read: {exc.strerror}", file=str(path)) from None
    if size > MAX_ENVELOPE_BYTES:
        raise RegistryError(f"refused: document too large ({size} bytes, at most {MAX_ENVELOPE_BYTES})", file=str(path))
    return path.read_bytes()


@skills_app.command("import")
@guarded
def import_cmd(file: Path) -> None:
    """Verify a signed skill file (schema, hash, author trusted for its name, signature) and store it."""
    data = _read_bounded(file)
    with Store() as store:
        signed = verify_envelope(data, client.trusted_keys(store, load_identity()), source=str(file))
        result = store.add_many([signed], origin=f"import:{file.name}")
    if result.quarantined:
        raise Equivocation(result.quarantined[0])
    typer.echo(f"{'imported' if result.added else 'already stored'} {signed.name}@{signed.version} ({signed.id[:19]})")


@skills_app.command("push")
@guarded
def push_cmd(
    skill_file: Path,
    connect: Optional[list[str]] = ConnectOpt,
    namespace: str = NamespaceOpt,
    listen: list[str] = ClientListenOpt,
    tls_ca: Optional[str] = TlsCaOpt,
    user: Optional[str] = UserOpt,
    password: Optional[str] = PasswordOpt,
    zenoh_config: Optional[str] = ZConfigOpt,
    timeout: float = TimeoutOpt,
    index_days: float = TtlOpt,
    mode: str = ModeOpt,
) -> None:
    """Sign SKILL.json with this installation's key, store it, re-sign the index of its owner
    namespace, and announce both (a push to --connect waits for a node's signed receipt)."""
    from tooluse.core.documents import Skill, load_document  # (numpy and the models: not for --help)

    skill = load_document(skill_file, Skill)
    net = NetworkConfig(listen=listen if mode == "peer" else [], connect=list(connect or []), namespace=namespace, mode=mode,
                        tls_root_ca=tls_ca, user=user, password=password, zenoh_config=zenoh_config) if connect else None
    if net is not None:
        net.zenoh()  # bad network options are bad input: refuse before writing anything
    ident = load_identity()
    with Store() as store:
        signed = sign_skill(skill, ident)
        client.check_conflict(store, signed)
        added = publish(store, ident, [signed], ttl_s=index_days * 86400).added
        trust = client.trusted_keys(store, ident)
        indexes = [i.envelope for i in store.indexes(signed.namespace) if i.author == ident.key_id]
    typer.echo(f"{'stored' if added else 'already stored'} {signed.name}@{signed.version} ({signed.id[:19]}) signed by {signed.author[:24]}...")
    from .node import running_node

    local = running_node()
    if local is not None:
        typer.echo(f"the local node (pid {local['pid']}) announces it to its peers")
    if net is not None:
        session = open_session(net)
        try:
            receipt = client.announce(session, namespace, signed, trust, wait=timeout, confirm=timeout, indexes=indexes)
        finally:
            session.close()
        if receipt is None:
            raise client.PeerUnavailable(
                f"announced on {', '.join(net.connect)} but no node whose key this installation trusts sent a signed receipt "
                f"(does it trust {signed.author[:24]}... for {signed.qualified}? do you trust its key?)"
            )
        typer.echo(f"node {receipt.key[:24]}... confirmed by a signed receipt that it holds {signed.name}@{signed.version}")


@skills_app.command("yank")
@guarded
def yank_cmd(spec: str = typer.Argument(..., metavar="NAME@VERSION"), reason: str = typer.Option(..., "--reason", help="Why (shown to everyone)."),
             index_days: float = TtlOpt) -> None:
    """Publish a signed tombstone for NAME@VERSION in this key's namespace index: it travels by
    sync and keeps the content from being served as latest (it stays stored and pullable by version)."""
    if "@" not in spec:
        raise RegistryError(f"expected NAME@VERSION, got {spec[:80]!r}")
    name, version = spec.rsplit("@", 1)
    ident = load_identity()
    with Store() as store:
        row = store.get(name, version)
        idx = sign_index(store, ident, split_name(name)[0], index_days * 86400, yank=[(row.id, row.name, row.version, reason[:500])])
    typer.echo(f"yanked {row.name}@{row.version} ({row.id[:19]}): index of {idx.ns!r} re-signed (sequence {idx.seq}); "
               "a running node announces it, `skills sync` carries it")


@skills_app.command("pull")
@guarded
def pull_cmd(
    name: str,
    version: Optional[str] = typer.Option(None, "--version", "-v"),
    pre: bool = PreOpt,
    connect: Optional[list[str]] = ConnectOpt,
    namespace: str = NamespaceOpt,
    listen: list[str] = ClientListenOpt,
    tls_ca: Optional[str] = TlsCaOpt,
    user: Optional[str] = UserOpt,
    password: Optional[str] = PasswordOpt,
    zenoh_config: Optional[str] = ZConfigOpt,
    timeout: float = TimeoutOpt,
    mode: str = ModeOpt,
) -> None:
    """Fetch a skill (the latest release its namespace's signed index names, unless --version),
    verify it, and store it."""
    net = _client_net(connect, listen, namespace, tls_ca, user, password, zenoh_config, mode)
    with Store() as store:
        trusted = client.trusted_keys(store, load_identity())
        session = open_session(net)
        try:
            r = client.pull(session, store, trusted, namespace, name, version, timeout=timeout, wait=timeout, pre=pre)
        finally:
            session.close()
    for msg in (r.notes + r.refused)[:20]:
        typer.echo(msg, err=True)
    typer.echo(f"{'pulled' if r.added else 'already stored'} {r.skill.name}@{r.skill.version} ({r.skill.id[:19]}) signed by {r.skill.author[:24]}...")


@skills_app.command("sync")
@guarded
def sync_cmd(
    connect: list[str] = typer.Option(..., "--connect", "-c", help="Zenoh locator of a node or router (repeatable)."),
    namespace: str = NamespaceOpt,
    listen: list[str] = ClientListenOpt,
    tls_ca: Optional[str] = TlsCaOpt,
    user: Optional[str] = UserOpt,
    password: Optional[str] = PasswordOpt,
    zenoh_config: Optional[str] = ZConfigOpt,
    timeout: float = typer.Option(60.0, "--timeout"),
    mode: str = ModeOpt,
) -> None:
    """Pull every skill and index the nodes hold that the local store lacks (each one verified);
    exit 1 if a node sent no valid signed receipt, a listed skill is missing, or two contents
    for one name and version were found (both quarantined, named)."""
    net = _client_net(connect, listen, namespace, tls_ca, user, password, zenoh_config, mode)
    with Store() as store:
        trusted = client.trusted_keys(store, load_identity())
        session = open_session(net)
        try:
            r = client.sync(session, store, trusted, namespace, timeout=timeout, wait=min(timeout, 10.0))
        finally:
            session.close()
        frozen = [i for i in held_indexes(store, trusted) if i.expired()]
    for msg in (r.refused + r.index_notes)[:20]:
        typer.echo(msg, err=True)
    for i in frozen[:20]:
        typer.echo(f"expired: the index of {i.ns!r} by {i.author[:24]}... expired at {i.expires.isoformat()} (freeze?)", err=True)
    typer.echo(f"synced: {r.added} added, {r.received} received, {len(r.refused)} refused, {len(r.conflicts)} quarantined; "
               f"{r.nodes_finished}/{r.nodes_seen} node(s) sent a valid signed receipt, {r.missing} listed skill(s) missing")
    if r.conflicts:
        raise Equivocation(f"{len(r.conflicts)} quarantined: " + " | ".join(r.conflicts[:5]))
    if not r.complete:
        raise SyncIncomplete(f"incomplete: {r.nodes_finished}/{r.nodes_seen} node(s) finished, {r.missing} skill(s) missing; run sync again")


def _net_options(listen, connect, namespace, tls_cert, tls_key, tls_ca, auth_file, user, password, zenoh_config, mode="peer") -> NetworkConfig:
    return NetworkConfig(listen=listen, connect=list(connect or []), namespace=namespace, mode=mode, tls_certificate=tls_cert,
                         tls_private_key=tls_key, tls_root_ca=tls_ca, auth_dictionary=auth_file, user=user,
                         password=password, zenoh_config=zenoh_config)


def _wait_for_signal() -> threading.Event:
    stop = threading.Event()
    if threading.current_thread() is threading.main_thread():
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, lambda *_: stop.set())
    return stop


TlsCertOpt = typer.Option(None, "--tls-cert", help="PEM certificate of this node (tls/ locators).")
TlsKeyOpt = typer.Option(None, "--tls-key", help="PEM private key of --tls-cert.")
AuthOpt = typer.Option(None, "--auth-file", help="File of user:password lines clients must match.")


@registry_app.command("serve")
@guarded
def serve_cmd(
    listen: list[str] = typer.Option([], "--listen", "-l", help="Locator to listen on, e.g. tcp/127.0.0.1:7447 (repeatable; none as a client)."),
    connect: Optional[list[str]] = ConnectOpt,
    namespace: str = NamespaceOpt,
    tls_cert: Optional[str] = TlsCertOpt,
    tls_key: Optional[str] = TlsKeyOpt,
    tls_ca: Optional[str] = TlsCaOpt,
    auth_file: Optional[str] = AuthOpt,
    user: Optional[str] = UserOpt,
    password: Optional[str] = PasswordOpt,
    zenoh_config: Optional[str] = ZConfigOpt,
    index_days: float = TtlOpt,
    mode: str = ModeOpt,
) -> None:
    """Run a node: answer queries from the store, announce new skills and indexes, take in trusted
    announced ones, re-sign its own indexes before they expire."""
    net = _net_options(listen if mode == "peer" else [], connect, namespace, tls_cert, tls_key, tls_ca, auth_file, user, password,
                       zenoh_config, mode)
    from .node import RegistryNode, write_node_file

    stop = _wait_for_signal()
    with Store() as store:
        identity = load_identity()
        with RegistryNode(store, identity, net, index_ttl_s=index_days * 86400) as node:
            path = write_node_file(None, net, node.zid)
            try:
                typer.echo(f"serving {store.count()} skills on {', '.join(listen) or ', '.join(net.connect)} (namespace {namespace}, key {identity.key_id})")
                sys.stdout.flush()
                while not stop.wait(0.2):
                    pass
            finally:
                path.unlink(missing_ok=True)
        typer.echo(f"stopped; stats {node.stats}; {node.refusals.total} refusals ({node.refusals.logged} log lines)")


@registry_app.command("router")
@guarded
def router_cmd(
    listen: list[str] = typer.Option(..., "--listen", "-l", help="Locator to listen on, e.g. tls/0.0.0.0:7447 (repeatable)."),
    connect: Optional[list[str]] = typer.Option(None, "--connect", "-c", help="Another lab's router (repeatable)."),
    tls_cert: Optional[str] = TlsCertOpt,
    tls_key: Optional[str] = TlsKeyOpt,
    tls_ca: Optional[str] = TlsCaOpt,
    auth_file: Optional[str] = AuthOpt,
    user: Optional[str] = typer.Option(None, "--user", help="User name this router gives to the routers it connects to."),
    password: Optional[str] = PasswordOpt,
    zenoh_config: Optional[str] = ZConfigOpt,
) -> None:
    """Run a Zenoh router (no store, no key): a lab's machines connect to it, and it connects to
    other labs' routers; it forwards queries, replies and liveliness, and verifies nothing (the
    machines do)."""
    net = _net_options(listen, connect, DEFAULT_NAMESPACE, tls_cert, tls_key, tls_ca, auth_file, user, password, zenoh_config, mode="router")
    stop = _wait_for_signal()
    session = open_session(net)
    try:
        typer.echo(f"routing on {', '.join(listen)} (zid {session.zid()})")
        sys.stdout.flush()
        while not stop.wait(0.2):
            pass
    finally:
        session.close()


@registry_app.command("keys")
@guarded
def keys_cmd(public: bool = typer.Option(False, "--public", help="Print this installation's public key only.")) -> None:
    """List the keys (this installation's own first) with the names each may publish."""
    identity = load_identity()
    if public:
        typer.echo(identity.public_text())
        return
    with Store() as store:
        typer.echo(f"{identity.key_id}\tself\t*")
        for key, label, added, names, revoked in store.trust_table():
            if key != identity.key_id:
                state = f"untrusted {revoked}" if revoked else ",".join(names)
                typer.echo(f"{key}\t{label or ''}\t{state}\t{added}")


def _key_arg(text: str) -> str:
    if _KEY_RE.fullmatch(text.strip()):
        return text.strip()
    path = Path(text)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RegistryError(f"not a key and cannot read it as a file: {exc.strerror}", file=text) from None
    return parse_public_key(data, source=text)


@registry_app.command("trust")
@guarded
def trust_cmd(
    key: str = typer.Argument(..., metavar="KEY|KEYFILE", help="ed25519:<hex>, or a file as `registry keys --public` prints."),
    names: Optional[list[str]] = typer.Option(None, "--names", help="Names it may publish: 'yale/*', 'yale/push', '*' (repeatable). Default: 'default/*' (plain names only)."),
    label: Optional[str] = typer.Option(None, "--label", help="A note, e.g. the lab's name."),
) -> None:
    """Trust a key to publish the names matching --names (its skills elsewhere are refused)."""
    key_id = _key_arg(key)
    with Store() as store:
        new = store.trust(key_id, label, names)
        patterns = next(p for k, _, _, p, _ in store.trust_table() if k == key_id)
    typer.echo(f"{'trusted' if new else 'already trusted'} {key_id} for {', '.join(patterns)}")


@registry_app.command("untrust")
@guarded
def untrust_cmd(key: str = typer.Argument(..., metavar="KEY|KEYFILE")) -> None:
    """Stop trusting a key: its stored skills are kept and listed as untrusted, never served or accepted again."""
    key_id = _key_arg(key)
    with Store() as store:
        was = store.untrust(key_id)
        held = sum(1 for r in store.list() if r.author == key_id)
    typer.echo(f"{'untrusted' if was else 'was not trusted:'} {key_id}; {held} stored skill(s) kept, marked untrusted")


@registry_app.command("encrypt-key")
@guarded
def encrypt_key_cmd() -> None:
    """Encrypt this installation's private key with the passphrase in $TOOLUSE_KEY_PASSPHRASE."""
    phrase = os.environ.get(ENV_PASSPHRASE)
    if not phrase:
        raise RegistryError(f"set {ENV_PASSPHRASE} to the new passphrase")
    old = os.environ.get(ENV_PASSPHRASE + "_OLD")
    path = encrypt_identity(None, phrase, old)
    typer.echo(f"encrypted {path}; every command now needs {ENV_PASSPHRASE}")


def main_app() -> typer.Typer:
    """A stand-alone ``skills``/``registry`` app (``python -m tooluse.registry``)."""
    app = typer.Typer(no_args_is_help=True, add_completion=False)
    app.add_typer(skills_app, name="skills")
    app.add_typer(registry_app, name="registry")
    return app

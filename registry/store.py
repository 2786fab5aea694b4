"""The local store: one SQLite file (WAL, mode 0600) holding signed skills, the newest namespace
index of each (namespace, author), and the trusted keys with their name patterns.

A skill is stored once per id and its bytes never change (triggers refuse UPDATE of them and
DELETE); its id is the sha256 of its signed payload. Only the ``quarantined`` mark may be set.
Skills of the format before DSSE stay in the old ``skills`` table, counted, never served. Every write is one transaction, so a process killed
at any moment leaves either the whole skill or nothing. ``synchronous=NORMAL`` in WAL mode
survives a killed process; a power cut may lose the last commits but never corrupts the file.
Only envelopes that passed :func:`tooluse.registry.signing.verify_envelope` (or were signed
here) are written.
"""

from __future__ import annotations

import json
import os
import sqlite3
import threading
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from datetime import datetime, timezone
from functools import lru_cache
from pathlib import Path

from packaging.version import InvalidVersion, Version

from .errors import RegistryError, SkillNotFound, StoreConflict
from .home import store_path
from .names import check_pattern, split_name
from .signing import SignedSkill

_SCHEMA = """
CREATE TABLE IF NOT EXISTS signed_skills (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    id TEXT NOT NULL UNIQUE,
    name TEXT NOT NULL,
    version TEXT NOT NULL,
    vnorm TEXT NOT NULL,
    ns TEXT NOT NULL,
    author TEXT NOT NULL,
    envelope BLOB NOT NULL,
    stored_at TEXT NOT NULL,
    origin TEXT,
    quarantined TEXT
);
CREATE INDEX IF NOT EXISTS signed_skills_name ON signed_skills (name, vnorm);
CREATE TRIGGER IF NOT EXISTS signed_skills_no_update BEFORE UPDATE OF id, name, version, vnorm, ns, author, envelope ON signed_skills
    BEGIN SELECT RAISE(ABORT, 'stored skills are immutable'); END;
CREATE TRIGGER IF NOT EXISTS signed_skills_no_delete BEFORE DELETE ON signed_skills
    BEGIN SELECT RAISE(ABORT, 'stored skills are immutable'); END;
CREATE TABLE IF NOT EXISTS namespace_indexes (
    ns TEXT NOT NULL,
    author TEXT NOT NULL,
    seq INTEGER NOT NULL,
    expires TEXT NOT NULL,
    envelope BLOB NOT NULL,
    received_at TEXT NOT NULL,
    PRIMARY KEY (ns, author)
);
CREATE TABLE IF NOT EXISTS trusted_keys (
    key TEXT PRIMARY KEY,
    label TEXT,
    added_at TEXT NOT NULL
)
"""
_TRUST_COLUMNS = {"names": "TEXT", "revoked_at": "TEXT"}
#: patterns a key trusted without ``names`` gets: the shared namespace of plain names only
DEFAULT_PATTERNS = ("default/*",)


def version_key(version: str) -> Version:
    """Sort key of a version: the PEP 440 :class:`packaging.version.Version` (``2.0.0b1`` <
    ``2.0.0`` < ``2.0.1``, ``1.10`` > ``1.9``); :class:`RegistryError` if not PEP 440."""
    try:
        return Version(version)
    except InvalidVersion:
        raise RegistryError(f"version {version[:64]!r} is not a PEP 440 version") from None


@lru_cache(maxsize=4096)  # (a sync stores the same few versions a thousand times)
def normal_version(version: str) -> str:
    """The PEP 440 normal form used for uniqueness (``1.0`` and ``1.0.0`` are one version)."""
    from packaging.utils import canonicalize_version  # here: it loads packaging.tags, which listing needs not

    return canonicalize_version(version_key(version))


@dataclass(frozen=True)
class StoredSkill:
    """A row of the store: identity, author, the envelope bytes exactly as verified, and whether
    it is quarantined (an equivocation or conflict: the reason)."""

    seq: int
    id: str
    name: str
    version: str
    author: str
    stored_at: str
    origin: str | None
    quarantined: str | None = None
    envelope: bytes = field(repr=False, default=b"")

    @property
    def namespace(self) -> str:
        """The owner namespace of the name."""
        return split_name(self.name)[0]


@dataclass
class AddResult:
    """What :meth:`Store.add_many` did."""

    added: int = 0
    quarantined: list[str] = field(default_factory=list)

    def __iter__(self):  # (added, messages), as before
        return iter((self.added, self.quarantined))

    def __getitem__(self, i: int):
        return (self.added, self.quarantined)[i]


@dataclass(frozen=True)
class StoredIndex:
    """The newest index of one (namespace, author) this store accepted."""

    ns: str
    author: str
    seq: int
    expires: str
    envelope: bytes = field(repr=False)


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="milliseconds")


def _create_private(path: Path) -> None:
    """Create ``path`` 0600 if absent, never through a symbolic link."""
    try:
        fd = os.open(path, os.O_CREAT | os.O_RDWR | os.O_NOFOLLOW, 0o600)
    except OSError as exc:
        raise RegistryError(f"cannot open the store: {exc.strerror}", file=str(path)) from None
    os.close(fd)


class Store:
    """The SQLite store of one installation; thread-safe; use as a context manager or ``close()``.
    The file and its WAL are mode 0600."""

    def __init__(self, home: str | os.PathLike[str] | None = None, path: str | os.PathLike[str] | None = None) -> None:
        self.path = Path(path) if path is not None else store_path(home)
        self._lock = threading.RLock()
        _create_private(self.path)
        try:
            self._db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None, check_same_thread=False)
            self._db.execute("PRAGMA busy_timeout=30000")
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")
            with self._tx():
                for stmt in _SCHEMA.split(";\n"):
                    if stmt.strip():
                        self._db.execute(stmt)
                have = {r[1] for r in self._db.execute("PRAGMA table_info(trusted_keys)")}
                for col, kind in _TRUST_COLUMNS.items():
                    if col not in have:
                        self._db.execute(f"ALTER TABLE trusted_keys ADD COLUMN {col} {kind}")
        except sqlite3.Error as exc:
            raise RegistryError(f"cannot open the store: {exc}", file=str(self.path)) from None
        for suffix in ("", "-wal", "-shm"):
            p = Path(f"{self.path}{suffix}")
            try:
                if not p.is_symlink() and p.stat().st_mode & 0o077:
                    os.chmod(p, 0o600)
            except OSError:
                pass

    # -- plumbing -----------------------------------------------------------------------------
    def _tx(self) -> "_Transaction":
        return _Transaction(self._db, self._lock)

    def close(self) -> None:
        """Close the database connection."""
        with self._lock:
            self._db.close()

    def __enter__(self) -> "Store":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- skills -------------------------------------------------------------------------------
    def add(self, signed: SignedSkill, origin: str | None = None) -> bool:
        """Store one verified skill; True if new, False if already held; :class:`StoreConflict` if it
        was quarantined (another content for the same name and version is held)."""
        r = self.add_many([signed], origin)
        if r.quarantined:
            raise StoreConflict(r.quarantined[0])
        return r.added == 1

    def add_many(self, signed: Iterable[SignedSkill], origin: str | None = None) -> AddResult:
        """Store many verified skills in one transaction. Two contents for one name and version
        (PEP 440 equal) are both kept and both quarantined: *equivocation* when one key signed
        both, a *conflict* between two keys otherwise; the messages say which."""
        result = AddResult()
        items = list(signed)
        if not items:
            return result
        now = _now()
        with self._tx():
            held = self._held_of(items)
            # (name, vnorm) -> [[id, author, reason-or-None]] of the rows held and those added here
            groups = self._groups_of(items)
            rows: list[list] = []  # to insert, in order; a row's reason may still be set by a later item
            for s in items:
                if s.id in held:
                    continue
                held.add(s.id)
                vnorm = normal_version(s.version)
                group = groups.setdefault((s.name, vnorm), [])
                reason = None
                if group:
                    kind = "equivocation" if any(g[1] == s.author for g in group) else "conflict"
                    ids = ", ".join(g[0][:19] + "..." for g in group)
                    reason = (f"{kind}: {s.name}@{s.version} has two contents ({ids} and {s.id[:19]}...)"
                              f"{' signed by one key ' + s.author[:24] + '...' if kind == 'equivocation' else ' from different keys'}; both quarantined")
                    self._db.execute("UPDATE signed_skills SET quarantined=? WHERE name=? AND vnorm=?", (reason, s.name, vnorm))
                    for g in group:
                        g[2] = reason  # the rows of this batch not yet inserted
                    result.quarantined.append(reason)
                entry = [s.id, s.author, reason]
                group.append(entry)
                rows.append([entry, s, vnorm])
            self._db.executemany(
                "INSERT INTO signed_skills (id, name, version, vnorm, ns, author, envelope, stored_at, origin, quarantined)"
                " VALUES (?,?,?,?,?,?,?,?,?,?)",
                ((s.id, s.name, s.version, vnorm, s.namespace, s.author, s.envelope, now, origin, entry[2]) for entry, s, vnorm in rows),
            )
            result.added = len(rows)
        return result

    #: SQLite's bound on the parameters of one statement is 32766 (3.32+); stay far below it
    _CHUNK = 500

    def _held_of(self, items: list[SignedSkill]) -> set[str]:
        ids = list({s.id for s in items})
        held: set[str] = set()
        for i in range(0, len(ids), self._CHUNK):
            part = ids[i:i + self._CHUNK]
            held.update(r[0] for r in self._db.execute(f"SELECT id FROM signed_skills WHERE id IN ({','.join('?' * len(part))})", part))
        return held

    def _groups_of(self, items: list[SignedSkill]) -> dict[tuple[str, str], list[list]]:
        names = list({s.name for s in items})
        groups: dict[tuple[str, str], list[list]] = {}
        for i in range(0, len(names), self._CHUNK):
            part = names[i:i + self._CHUNK]
            for id_, name, vnorm, author in self._db.execute(
                    f"SELECT id, name, vnorm, author FROM signed_skills WHERE name IN ({','.join('?' * len(part))}) ORDER BY seq", part):
                groups.setdefault((name, vnorm), []).append([id_, author, None])
        return groups

    # -- trust --------------------------------------------------------------------------------
    def trust(self, key: str, label: str | None = None, names: Iterable[str] | None = None) -> bool:
        """Trust a public key (``ed25519:<hex>``) for name patterns (``yale/*``; by default
        ``default/*``, the plain names); patterns add to those it had. True if newly trusted."""
        patterns = tuple(check_pattern(n) for n in (names or DEFAULT_PATTERNS))
        with self._tx():
            row = self._db.execute("SELECT names, revoked_at FROM trusted_keys WHERE key=?", (key,)).fetchone()
            if row is None:
                self._db.execute("INSERT INTO trusted_keys (key, label, added_at, names) VALUES (?,?,?,?)",
                                 (key, label, _now(), json.dumps(sorted(set(patterns)))))
                return True
            old = set(json.loads(row[0])) if row[0] else set(DEFAULT_PATTERNS)
            if row[1] is not None:
                old = set()
            self._db.execute("UPDATE trusted_keys SET names=?, revoked_at=NULL, label=COALESCE(?, label) WHERE key=?",
                             (json.dumps(sorted(old | set(patterns))), label, key))
            return row[1] is not None

    def untrust(self, key: str) -> bool:
        """Stop trusting ``key``: its skills stay stored (marked), are no longer served or accepted.
        True if it was trusted."""
        with self._tx():
            cur = self._db.execute("UPDATE trusted_keys SET revoked_at=? WHERE key=? AND revoked_at IS NULL", (_now(), key))
            if cur.rowcount == 0:
                self._db.execute("INSERT OR IGNORE INTO trusted_keys (key, label, added_at, names, revoked_at) VALUES (?,?,?,?,?)",
                                 (key, None, _now(), "[]", _now()))
            return cur.rowcount == 1

    def trusted_keys(self) -> list[tuple[str, str | None, str]]:
        """(key, label, added_at) of every key trusted now."""
        with self._lock:
            return list(self._db.execute("SELECT key, label, added_at FROM trusted_keys WHERE revoked_at IS NULL ORDER BY added_at"))

    def trust_table(self) -> list[tuple[str, str | None, str, tuple[str, ...], str | None]]:
        """(key, label, added_at, patterns, revoked_at) of every key ever trusted."""
        with self._lock:
            rows = list(self._db.execute("SELECT key, label, added_at, names, revoked_at FROM trusted_keys ORDER BY added_at"))
        return [(k, l, a, tuple(json.loads(n)) if n else DEFAULT_PATTERNS, r) for k, l, a, n, r in rows]

    def revoked(self) -> set[str]:
        """Keys untrusted with :meth:`untrust`."""
        with self._lock:
            return {r[0] for r in self._db.execute("SELECT key FROM trusted_keys WHERE revoked_at IS NOT NULL")}

    # -- namespace indexes --------------------------------------------------------------------
    def put_index(self, ns: str, author: str, seq: int, expires: str, envelope: bytes) -> str:
        """Keep a verified index if it is newer than the one held: ``"new"``, ``"same"``,
        ``"rollback"`` (older than held: refused) or ``"equivocation"`` (same sequence number,
        other bytes: refused, the held one kept)."""
        with self._tx():
            row = self._db.execute("SELECT seq, envelope FROM namespace_indexes WHERE ns=? AND author=?", (ns, author)).fetchone()
            if row is not None:
                if seq < row[0]:
                    return "rollback"
                if seq == row[0]:
                    return "same" if bytes(row[1]) == envelope else "equivocation"
            self._db.execute("INSERT OR REPLACE INTO namespace_indexes (ns, author, seq, expires, envelope, received_at) VALUES (?,?,?,?,?,?)",
                             (ns, author, seq, expires, envelope, _now()))
            return "new"

    def indexes(self, ns: str | None = None) -> list[StoredIndex]:
        """The indexes held (of one namespace, or all)."""
        sql = "SELECT ns, author, seq, expires, envelope FROM namespace_indexes" + (" WHERE ns=?" if ns else "") + " ORDER BY ns, author"
        with self._lock:
            rows = self._db.execute(sql, (ns,) if ns else ()).fetchall()
        return [StoredIndex(a, b, c, d, bytes(e)) for a, b, c, d, e in rows]

    # -- reads --------------------------------------------------------------------------------
    _COLS = "seq, id, name, version, author, stored_at, origin, quarantined"

    def _rows(self, where: str = "", args: tuple = (), envelope: bool = False, order: str = "seq") -> list[StoredSkill]:
        cols = self._COLS + (", envelope" if envelope else "")
        with self._lock:
            rows = self._db.execute(f"SELECT {cols} FROM signed_skills {where} ORDER BY {order}", args).fetchall()
        return [StoredSkill(*r[:8], envelope=bytes(r[8]) if envelope else b"") for r in rows]

    def list(self, name: str | None = None) -> list[StoredSkill]:
        """Every stored skill (without envelopes), sorted by name then PEP 440 version."""
        rows = self._rows("WHERE name=?", (name,)) if name is not None else self._rows()
        return sorted(rows, key=lambda r: (r.name, _safe_version(r.version), r.seq))

    def versions(self, name: str, envelope: bool = True) -> list[StoredSkill]:
        """Every stored row of ``name`` (quarantined ones too), lowest version first."""
        return sorted(self._rows("WHERE name=?", (name,), envelope=envelope), key=lambda r: (_safe_version(r.version), r.seq))

    def get(self, name: str, version: str | None = None) -> StoredSkill:
        """The stored, not quarantined skill ``name`` at ``version`` (PEP 440 equality); with
        ``version`` None the highest *release* (use :mod:`.catalog` for the index-aware latest)."""
        if version is not None:
            try:
                vnorm = normal_version(version)
            except RegistryError:
                vnorm = version
            rows = self._rows("WHERE name=? AND vnorm=? AND quarantined IS NULL", (name, vnorm), envelope=True)
        else:
            rows = [r for r in self._rows("WHERE name=? AND quarantined IS NULL", (name,), envelope=True)
                    if not _safe_version(r.version).is_prerelease]
        if not rows:
            what = f"{name}@{version}" if version else name
            raise SkillNotFound(f"no skill {what} in the local store", store=str(self.path))
        return max(rows, key=lambda r: (_safe_version(r.version), r.seq))

    def get_by_id(self, skill_id: str) -> StoredSkill | None:
        """The skill with this registry id, or None."""
        rows = self._rows("WHERE id=?", (skill_id,), envelope=True)
        return rows[0] if rows else None

    def ids(self) -> set[str]:
        """Registry ids of every stored skill."""
        with self._lock:
            return {r[0] for r in self._db.execute("SELECT id FROM signed_skills")}

    def count(self) -> int:
        """How many skills are stored."""
        with self._lock:
            return self._db.execute("SELECT COUNT(*) FROM signed_skills").fetchone()[0]

    def legacy_count(self) -> int:
        """Skills in the table of the format before DSSE (kept, never served)."""
        with self._lock:
            if not self._db.execute("SELECT 1 FROM sqlite_master WHERE type='table' AND name='skills'").fetchone():
                return 0
            return self._db.execute("SELECT COUNT(*) FROM skills").fetchone()[0]

    def iter_envelopes(self, name: str | None = None, version: str | None = None, servable: bool = False) -> Iterator[StoredSkill]:
        """Stored skills with envelopes, optionally of one name / version, in storage order;
        ``servable`` leaves quarantined ones out."""
        q = " AND quarantined IS NULL" if servable else ""
        if name is not None and version is not None:
            rows = self._rows("WHERE name=? AND version=?" + q, (name, version), envelope=True)
        elif name is not None:
            rows = self._rows("WHERE name=?" + q, (name,), envelope=True)
        else:
            rows = self._rows("WHERE 1" + q, envelope=True)
        yield from rows

    def since(self, seq: int) -> list[StoredSkill]:
        """Skills stored after sequence number ``seq`` (with envelopes), oldest first."""
        return self._rows("WHERE seq>?", (seq,), envelope=True)

    def last_seq(self) -> int:
        """The sequence number of the newest skill (0 when empty)."""
        with self._lock:
            return self._db.execute("SELECT COALESCE(MAX(seq), 0) FROM signed_skills").fetchone()[0]

    def integrity(self) -> str:
        """SQLite's ``PRAGMA integrity_check`` result (``"ok"`` for a sound file)."""
        with self._lock:
            return "; ".join(r[0] for r in self._db.execute("PRAGMA integrity_check"))


def _safe_version(v: str) -> Version:
    try:
        return Version(v)
    except InvalidVersion:
        return Version("0.dev0")


class _Transaction:
    """``BEGIN IMMEDIATE`` ... ``COMMIT`` (``ROLLBACK`` on error) under the store's lock."""

    def __init__(self, db: sqlite3.Connection, lock: threading.RLock) -> None:
        self.db, self.lock = db, lock

    def __enter__(self) -> None:
        self.lock.acquire()
        try:
            self.db.execute("BEGIN IMMEDIATE")
        except sqlite3.Error as exc:
            self.lock.release()
            raise RegistryError(f"the store is not writable: {exc}") from None
        except BaseException:
            self.lock.release()
            raise

    def __exit__(self, exc_type: object, exc: object, tb: object) -> bool:
        try:
            self.db.execute("ROLLBACK" if exc_type else "COMMIT")
        except sqlite3.Error as err:
            if exc_type is None:
                raise RegistryError(f"cannot commit to the store: {err}") from None
        finally:
            self.lock.release()
        if isinstance(exc, sqlite3.Error):
            raise RegistryError(f"store write failed: {exc}") from None
        return False

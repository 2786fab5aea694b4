"""Namespace indexes: what each namespace owner says is current, signed, numbered and expiring.

An index (``tooluse.index/1``, payloadType ``application/vnd.tooluse.index+json``) is signed by
one key for one namespace::

    {"format": "tooluse.index/1", "namespace": "yale", "author": "ed25519:...",
     "seq": 1734430000123, "issued": "2026-...Z", "expires": "2026-...Z",
     "skills": [{"name": "yale/push", "version": "1.2.0", "id": "sha256:..."}, ...],
     "yanked": [{"name": "yale/push", "version": "1.1.0", "id": "sha256:...", "reason": "..."}, ...]}

It plays TUF's snapshot and timestamp roles at once for its (namespace, author): it lists every
version the author published there with its id, and the tombstones of the yanked ones
(cumulative: a yank is never undone). A node keeps the newest index of each (namespace,
author) and refuses an older one (rollback) or another one with the same number
(equivocation); an index past its ``expires`` is reported (freeze) and gives no "latest".
``seq`` is ``max(previous + 1, now in ms)``, so an author who lost its store still moves forward.
A running node re-signs its own indexes before they expire (TUF's timestamp role).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from dataclasses import dataclass, field
from datetime import datetime, timedelta, timezone
from typing import Any

from packaging.version import InvalidVersion, Version

from .errors import RegistryError, SkillNotFound, VerificationError
from .identity import Identity
from .names import split_name
from .signing import INDEX_TYPE, Envelope, SignedSkill, canonical, open_envelope, seal
from .store import Store
from .trust import Trust, as_trust

INDEX_FORMAT = "tooluse.index/1"
#: how long a signed index stays valid unless re-signed (seconds)
DEFAULT_TTL_S = 7 * 24 * 3600.0
_KEYS = {"format", "namespace", "author", "seq", "issued", "expires", "skills", "yanked"}


#: sha256 of an index envelope -> (envelope, document) whose signature verified (bounded)
_VERIFIED: dict[bytes, tuple[Envelope, dict[str, Any]]] = {}
#: (sha256 of an index envelope, its author's patterns) -> the Index verified under them (bounded):
#: the result depends on the trust only through those patterns
_INDEXES: dict[tuple[bytes, tuple[str, ...]], "Index"] = {}


class IndexFrozen(SkillNotFound):
    """Every index that could name a latest version has expired (a freeze, or an owner away)."""


def _iso(t: datetime) -> str:
    return t.astimezone(timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def _parse_time(text: Any) -> datetime:
    if not isinstance(text, str):
        raise ValueError("a time is an ISO 8601 string")
    return datetime.fromisoformat(text.replace("Z", "+00:00")).astimezone(timezone.utc)


@dataclass(frozen=True)
class Index:
    """A verified index."""

    ns: str
    author: str
    seq: int
    expires: datetime
    skills: tuple[tuple[str, str, str], ...]  # (name, version, id)
    yanked: dict[str, tuple[str, str, str]] = field(default_factory=dict)  # id -> (name, version, reason)
    envelope: bytes = field(default=b"", repr=False)

    def expired(self, now: datetime | None = None) -> bool:
        """True past ``expires``."""
        return (now or datetime.now(timezone.utc)) >= self.expires


def verify_index(data: bytes | Envelope, trust: Trust, source: str = "<index>") -> Index:
    """Check an index envelope: type, signature, the author may sign this namespace's index,
    fields. Entries for names the author may not publish are dropped."""
    trust = as_trust(trust)
    raw = bytes(data) if isinstance(data, (bytes, bytearray, memoryview)) else None
    digest = hashlib.sha256(raw).digest() if raw is not None else None
    cached = _VERIFIED.get(digest) if digest is not None else None
    if cached is not None:  # the same bytes were parsed and their signature checked before
        env, doc = cached
        author = doc.get("author")
        if isinstance(author, str) and trust.known(author):
            hit = _INDEXES.get((digest, trust.patterns(author)))
            if hit is not None:  # and checked under the same patterns of its author
                return hit
    else:
        env = data if isinstance(data, Envelope) else open_envelope(data, source)
        if env.payload_type != INDEX_TYPE:
            raise VerificationError(f"refused: expected payloadType {INDEX_TYPE!r}, got {env.payload_type[:80]!r}", source=source)
        doc = env.document(source)
    if doc.get("format") != INDEX_FORMAT or set(doc) != _KEYS:
        raise VerificationError(f"refused: not a {INDEX_FORMAT} document", source=source)
    ns, author, seq = doc["namespace"], doc["author"], doc["seq"]
    if author != env.keyid:
        raise VerificationError("refused: an index signed by another key than its author", source=source)
    if not isinstance(ns, str) or not isinstance(seq, int) or isinstance(seq, bool) or seq < 0:
        raise VerificationError("refused: malformed index (namespace, seq)", source=source)
    if not trust.known(author):
        raise VerificationError(f"refused: an index of {ns!r} signed by an unknown key {author[:24]}...", source=source)
    if not trust.may_index(author, ns):
        raise VerificationError(f"refused: key {author[:24]}... may not sign the index of namespace {ns[:64]!r}", source=source)
    if cached is None:
        if not env.signature_ok():
            raise VerificationError("refused: the index signature does not verify", source=source)
        if digest is not None:
            if len(_VERIFIED) >= 256:
                _VERIFIED.clear()
            _VERIFIED[digest] = (env, doc)
    try:
        expires = _parse_time(doc["expires"])
        skills = tuple((e["name"], e["version"], e["id"]) for e in doc["skills"])
        yanked = {e["id"]: (e["name"], e["version"], e["reason"]) for e in doc["yanked"]}
        for name, version, _ in skills + tuple(yanked.values()):
            if not isinstance(name, str) or not isinstance(version, str):
                raise ValueError("names and versions are strings")
    except (ValueError, TypeError, KeyError) as exc:
        raise VerificationError(f"refused: malformed index ({exc})", source=source) from None

    def mine(name: str) -> bool:
        try:
            return split_name(name)[0] == ns and trust.allows(author, name)
        except RegistryError:
            return False

    skills = tuple(e for e in skills if mine(e[0]))
    yanked = {i: e for i, e in yanked.items() if mine(e[0])}
    envelope = raw if raw is not None else b""
    index = Index(ns, author, seq, expires, skills, yanked, envelope)
    if digest is not None:
        if len(_INDEXES) >= 256:
            _INDEXES.clear()
        _INDEXES[(digest, trust.patterns(author))] = index
    return index


def accept_index(store: Store, index: Index) -> str:
    """Keep ``index`` if newer than the one held; ``"new"``, ``"same"``, ``"rollback"`` or ``"equivocation"``."""
    return store.put_index(index.ns, index.author, index.seq, _iso(index.expires), index.envelope)


def held_indexes(store: Store, trust: Trust, ns: str | None = None) -> list[Index]:
    """The indexes in the store whose author is still trusted for their namespace."""
    out = []
    for row in store.indexes(ns):
        try:
            out.append(verify_index(row.envelope, trust, source=f"store:{row.ns}"))
        except VerificationError:
            continue
    return out


def covered_ids(indexes: Iterable[Index]) -> dict[str, tuple[str, str, str]]:
    """id -> (author, name, version) of every skill listed by ``indexes`` (verified, so each entry
    is a name its author may publish): what one index signature vouches for."""
    out: dict[str, tuple[str, str, str]] = {}
    for idx in indexes:
        for name, version, skill_id in idx.skills:
            out.setdefault(skill_id, (idx.author, name, version))
    return out


def sign_index(store: Store, identity: Identity, ns: str, ttl_s: float = DEFAULT_TTL_S,
               yank: Iterable[tuple[str, str, str, str]] = ()) -> Index:
    """Sign this installation's index of ``ns`` anew (every own skill there, the yanks so far and
    ``yank`` = (id, name, version, reason) tuples), keep it and return it."""
    prev = next((i for i in held_indexes(store, Trust({identity.key_id: ("*",)}), ns) if i.author == identity.key_id), None)
    yanked = dict(prev.yanked) if prev else {}
    for skill_id, name, version, reason in yank:
        yanked.setdefault(skill_id, (name, version, reason))
    rows = [r for r in store.list() if r.author == identity.key_id and r.namespace == ns and r.quarantined is None]
    now = datetime.now(timezone.utc)
    seq = max((prev.seq + 1) if prev else 0, int(now.timestamp() * 1000))
    doc = {
        "format": INDEX_FORMAT, "namespace": ns, "author": identity.key_id, "seq": seq,
        "issued": _iso(now), "expires": _iso(now + timedelta(seconds=ttl_s)),
        "skills": [{"name": r.name, "version": r.version, "id": r.id} for r in sorted(rows, key=lambda r: (r.name, r.id))],
        "yanked": [{"id": i, "name": n, "version": v, "reason": why} for i, (n, v, why) in sorted(yanked.items())],
    }
    envelope = seal(INDEX_TYPE, canonical(doc), identity)
    index = verify_index(envelope, Trust({identity.key_id: ("*",)}))
    status = accept_index(store, index)
    if status not in ("new", "same"):
        raise RegistryError(f"could not keep the new index of {ns}: {status}")
    return index


def publish(store: Store, identity: Identity, signed: Iterable[SignedSkill], ttl_s: float = DEFAULT_TTL_S, origin: str = "push"):
    """Store skills signed by ``identity`` and re-sign its index of every namespace they are in."""
    items = list(signed)
    result = store.add_many(items, origin=origin)
    for ns in sorted({s.namespace for s in items if s.author == identity.key_id}):
        sign_index(store, identity, ns, ttl_s)
    return result


def refresh_own_indexes(store: Store, identity: Identity, ttl_s: float = DEFAULT_TTL_S, min_left_s: float | None = None) -> list[str]:
    """Re-sign the own index of every namespace whose own skills it does not list yet, or that
    expires within ``min_left_s`` (half the TTL by default). Returns the namespaces re-signed."""
    min_left = timedelta(seconds=ttl_s / 2 if min_left_s is None else min_left_s)
    own = Trust({identity.key_id: ("*",)})
    held = {i.ns: i for i in held_indexes(store, own) if i.author == identity.key_id}
    mine: dict[str, set[str]] = {}
    for r in store.list():
        if r.author == identity.key_id and r.quarantined is None:
            mine.setdefault(r.namespace, set()).add(r.id)
    now = datetime.now(timezone.utc)
    done = []
    for ns in sorted(set(mine) | set(held)):
        idx = held.get(ns)
        if idx is None or {e[2] for e in idx.skills} != mine.get(ns, set()) or idx.expires - now < min_left:
            sign_index(store, identity, ns, ttl_s)
            done.append(ns)
    return done


@dataclass
class Resolution:
    """The latest version of a name as the indexes say, and why."""

    name: str
    version: str
    id: str
    author: str
    notes: list[str] = field(default_factory=list)


def yanked_ids(indexes: Iterable[Index]) -> dict[str, str]:
    """id -> reason of every tombstone in ``indexes`` (expired ones too: a yank is never undone)."""
    out: dict[str, str] = {}
    for idx in indexes:
        for skill_id, (_, _, reason) in idx.yanked.items():
            out.setdefault(skill_id, reason)
    return out


def resolve_latest(indexes: Iterable[Index], name: str, pre: bool = False, quarantined: set[str] = frozenset(),
                   now: datetime | None = None) -> Resolution:
    """The highest PEP 440 version of ``name`` listed by an unexpired index, not yanked, not
    quarantined, and not a pre-release unless ``pre``. :class:`IndexFrozen` when only expired
    indexes list it, :class:`SkillNotFound` otherwise."""
    indexes = list(indexes)
    yanked = yanked_ids(indexes)
    live = [i for i in indexes if not i.expired(now)]
    dead = [i for i in indexes if i.expired(now)]
    cands, skipped_pre = [], 0
    for idx in live:
        for n, v, skill_id in idx.skills:
            if n != name or skill_id in yanked or skill_id in quarantined:
                continue
            try:
                ver = Version(v)
            except InvalidVersion:
                continue
            if ver.is_prerelease and not pre:
                skipped_pre += 1
                continue
            cands.append((ver, idx.seq, v, skill_id, idx.author))
    if cands:
        ver, _, v, skill_id, author = max(cands)
        return Resolution(name, v, skill_id, author)
    if any(n == name for i in dead for n, _, _ in i.skills):
        when = ", ".join(sorted({_iso(i.expires) for i in dead}))[:200]
        raise IndexFrozen(f"the signed index of namespace {split_name(name)[0]!r} expired ({when}): "
                          "its owner has not re-signed it, so no latest version can be trusted (freeze?); give --version")
    if skipped_pre:
        raise SkillNotFound(f"{name} has only pre-releases ({skipped_pre}); pull one with --pre")
    if not indexes:
        raise SkillNotFound(f"no signed index of namespace {split_name(name)[0]!r} is known, so no latest {name}; give --version")
    raise SkillNotFound(f"no skill {name}: no current version in the signed index of its namespace")

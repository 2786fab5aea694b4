"""Pulling, syncing and announcing skills over Zenoh (the requesting side).

Every received envelope is verified against the trusted keys *and their name patterns* before it
is stored; a refused one is reported, never stored. Indexes are checked for rollback and
expiry; a sync counts a node as finished only on a receipt signed by the key in that node's
liveliness token, for this request's nonce; a push is confirmed only by a receipt signed by a
key this installation trusts. Replies are read with ``try_recv()`` from a bounded channel, so a
slow puller slows the sender instead of buffering without limit.
"""

from __future__ import annotations

import json
import queue
import secrets
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from .errors import Equivocation, PeerUnavailable, RegistryError, SkillNotFound, StoreConflict, VerificationError
from .identity import Identity
from .index import accept_index, covered_ids, held_indexes, resolve_latest, verify_index
from .names import split_name
from .network import INDEX_CHUNK, RECEIPT_CHUNK, encode_chunk, index_key, node_key, parse_node_key, receipt_key, skill_key, skills_prefix
from .receipts import Receipt, verify_receipt
from .signing import SignedSkill, check_batch, open_envelope, paused_gc, skill_id, verify_envelope
from .store import DEFAULT_PATTERNS, Store, normal_version
from .trust import Trust, as_trust
from .verifier import shared_pool

if TYPE_CHECKING:  # zenoh is imported where a network call is made, so local commands never load it
    import zenoh

    from .verifier import SignaturePool


def trusted_keys(store: Store, identity: Identity) -> Trust:
    """Who may publish what here: this installation's own key everything (``*``), every key
    trusted with `registry trust` its patterns; untrusted keys nothing."""
    keys: dict[str, tuple[str, ...]] = {}
    for key, _label, _added, patterns, revoked in store.trust_table():
        if revoked is None:
            keys[key] = tuple(patterns) or DEFAULT_PATTERNS
    keys[identity.key_id] = ("*",)
    return Trust(keys)


def iter_replies(
    session: zenoh.Session,
    selector: str,
    payload: bytes | None = None,
    timeout: float = 5.0,
    capacity: int = 64,
) -> Iterator[tuple[str, bytes]]:
    """``(key, payload)`` of each successful reply to a query on ``selector`` from remote queryables."""
    import zenoh

    handler = session.get(
        selector,
        zenoh.handlers.FifoChannel(capacity),
        consolidation=zenoh.ConsolidationMode.NONE,
        target=zenoh.QueryTarget.ALL,
        allowed_destination=zenoh.Locality.REMOTE,
        timeout=timeout,
        payload=payload,
    )
    deadline = time.monotonic() + timeout + 1.0
    pause = 1e-4
    while True:
        try:
            reply = handler.try_recv()
        except zenoh.ZError:  # the channel is empty and closed: the query is over
            return
        if reply is None:
            if time.monotonic() > deadline:
                return
            time.sleep(pause)
            pause = min(pause * 2, 5e-3)
            continue
        pause = 1e-4
        sample = reply.ok
        if sample is not None:
            yield str(sample.key_expr), sample.payload.to_bytes()


#: a sync's two liveliness answers (which must agree) are at least this far apart (s)
SETTLE_S = 0.1


def ask_nodes(session: zenoh.Session, namespace: str) -> dict[str, str]:
    """zid -> key of the registry nodes in one liveliness answer (from their tokens)."""
    import zenoh

    handler = session.liveliness().get(node_key(namespace), zenoh.handlers.FifoChannel(256), timeout=0.5)
    nodes: dict[str, str] = {}
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        try:
            reply = handler.try_recv()
        except zenoh.ZError:
            break
        if reply is None:
            time.sleep(1e-3)
        elif reply.ok is not None:
            parsed = parse_node_key(str(reply.ok.key_expr))
            if parsed is not None:
                nodes[parsed[0]] = parsed[1]
    return nodes


def wait_for_nodes(session: zenoh.Session, namespace: str, timeout: float = 5.0, settle: bool = False) -> dict[str, str]:
    """zid -> key of the registry nodes visible (from their liveliness tokens), waiting up to
    ``timeout`` s for one to appear while routes form; ``{}`` if none did. With ``settle`` it
    asks until two answers in a row, :data:`SETTLE_S` apart, agree (:func:`sync` does the
    same, with its transfer between the two answers)."""
    deadline = time.monotonic() + timeout
    last: dict[str, str] | None = None
    while True:
        nodes = ask_nodes(session, namespace)
        if time.monotonic() >= deadline:
            return nodes or (last or {})
        if nodes and not settle:
            return nodes
        if nodes and last is not None and set(nodes) <= set(last):
            return {**last, **nodes}  # the same nodes twice in a row: routes have settled
        if nodes:
            last = {**(last or {}), **nodes}
        time.sleep(SETTLE_S)


def _new_nodes(session: zenoh.Session, namespace: str, known: dict[str, str], since: float, deadline: float) -> dict[str, str]:
    """The nodes of a second liveliness answer (at least :data:`SETTLE_S` after ``since``) that
    ``known`` lacks; ``{}`` once an answer adds none (the routes have settled). An empty answer
    (every node gone, or a lost answer) is asked again once, :data:`SETTLE_S` later; past
    ``deadline`` the first answer is taken."""
    empty = 0
    while True:
        wait = since + SETTLE_S - time.monotonic()
        if wait > 0:
            time.sleep(wait)
        nodes = ask_nodes(session, namespace)
        if nodes or time.monotonic() >= deadline or empty >= 1:
            return {z: k for z, k in nodes.items() if z not in known}
        empty += 1
        since = time.monotonic()


def fetch_indexes(session: zenoh.Session, store: Store, trust: Trust, namespace: str, owner: str = "*", timeout: float = 5.0,
                  counter: list[int] | None = None) -> list[str]:
    """Ask the nodes for the signed indexes of ``owner`` (every owner namespace with ``*``), keep the
    newer ones; returns the refusals (bad signature, not allowed, rollback, equivocation).
    ``counter[0]`` is increased by the number of replies."""
    notes: list[str] = []
    for key, payload in iter_replies(session, index_key(namespace, owner), timeout=timeout):
        if counter is not None:
            counter[0] += 1
        notes.extend(take_index(store, trust, payload, key))
    return notes


def take_index(store: Store, trust: Trust, payload: bytes, source: str) -> list[str]:
    """Verify one index envelope and keep it if it is newer; the refusal, if any."""
    try:
        idx = verify_index(payload, as_trust(trust), source=source)
    except VerificationError as exc:
        return [str(exc)]
    status = accept_index(store, idx)
    if status == "rollback":
        return [f"refused: rollback of the index of {idx.ns!r} by {idx.author[:24]}... (sequence {idx.seq} is older than the one held) (source={source})"]
    if status == "equivocation":
        return [f"equivocation: two indexes of {idx.ns!r} by {idx.author[:24]}... with sequence {idx.seq}; the first kept (source={source})"]
    return []


@dataclass
class PullResult:
    """What a pull did: the skill chosen (verified and stored), and what was refused or noted."""

    skill: SignedSkill
    added: bool
    replies: int
    refused: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)


def _held(store: Store, trust: Trust, row_id: str) -> SignedSkill | None:
    row = store.get_by_id(row_id)
    if row is None or row.quarantined:
        return None
    try:
        return verify_envelope(row.envelope, trust, source="store")
    except VerificationError:
        return None


def _query_skill(session: zenoh.Session, trust: Trust, namespace: str, name: str, version: str | None,
                 timeout: float, retry_window: float) -> tuple[list[SignedSkill], list[str], int]:
    selector = skill_key(namespace, name, version) if version else f"{skills_prefix(namespace)}/{encode_chunk(name)}/*"
    good, refused, replies = [], [], 0
    start, pause = time.monotonic(), 0.05
    want = normal_version(version) if version else None
    while True:
        for key, payload in iter_replies(session, selector, timeout=timeout):
            replies += 1
            try:
                signed = verify_envelope(payload, trust, source=key)
            except VerificationError as exc:
                refused.append(str(exc))
                continue
            if signed.name != name or (want is not None and normal_version(signed.version) != want):
                refused.append(f"refused: asked for {name}, got {signed.name}@{signed.version} (source={key})")
                continue
            good.append(signed)
        if replies or time.monotonic() - start > retry_window:
            return good, refused, replies
        time.sleep(pause)  # no reply yet: the routes to the queryables may still be forming
        pause *= 2


def pull(
    session: zenoh.Session,
    store: Store,
    trusted: Trust,
    namespace: str,
    name: str,
    version: str | None = None,
    timeout: float = 5.0,
    wait: float = 5.0,
    retry_window: float = 1.5,
    pre: bool = False,
) -> PullResult:
    """Fetch ``name`` at ``version``, else its latest release as the owner's signed index says
    (pre-releases only with ``pre``), verify and store it.

    :class:`PeerUnavailable` if no node is visible within ``wait`` s; :class:`SkillNotFound` if
    no node has it (:class:`~.index.IndexFrozen` when the index has expired);
    :class:`VerificationError` if every copy was refused; :class:`Equivocation` when two contents
    for one name and version were seen (both quarantined).
    """
    owner = split_name(name)[0]
    trusted = as_trust(trusted)
    if not wait_for_nodes(session, namespace, wait):
        raise PeerUnavailable(f"no registry node is reachable in namespace {namespace!r}")
    notes: list[str] = []
    want_id = None
    if version is None:
        start, pause, count = time.monotonic(), 0.05, [0]
        while True:
            notes += fetch_indexes(session, store, trusted, namespace, owner, timeout=timeout, counter=count)
            indexes = held_indexes(store, trusted, owner)
            if indexes or count[0] or time.monotonic() - start > retry_window:
                break
            time.sleep(pause)  # no reply yet: the routes to the queryables may still be forming
            pause *= 2
        quarantined = {r.id for r in store.versions(name, envelope=False) if r.quarantined}
        try:
            res = resolve_latest(indexes, name, pre=pre, quarantined=quarantined)
        except SkillNotFound as exc:
            if notes and not indexes:
                raise VerificationError(f"{notes[0]} ({len(notes)} index cop{'y' if len(notes) == 1 else 'ies'} refused)") from None
            if notes:
                exc.message = f"{exc.message}; also {notes[0]}"
            raise
        version, want_id = res.version, res.id
        held = _held(store, trusted, want_id)
        if held is not None:
            return PullResult(held, False, 0, [], notes)
    good, refused, replies = _query_skill(session, trusted, namespace, name, version, timeout, retry_window)
    if want_id is not None:
        wrong = [g for g in good if g.id != want_id]
        refused += [f"refused: {g.name}@{g.version} {g.id[:19]}... is not the content the signed index names ({want_id[:19]}...)" for g in wrong]
        good = [g for g in good if g.id == want_id]
    held_rows = [r for r in store.versions(name) if normal_version(r.version) == normal_version(version)]
    ids = {g.id for g in good} | {r.id for r in held_rows}
    if len(ids) > 1:
        result = store.add_many(good, origin=f"pull:{name}@{version}")
        msgs = result.quarantined or [r.quarantined for r in held_rows if r.quarantined]
        raise Equivocation(msgs[0] if msgs else f"{name}@{version}: two contents; both quarantined")
    if not good:
        for r in held_rows:
            signed = _held(store, trusted, r.id)
            if signed is not None:
                return PullResult(signed, False, replies, refused, notes)
        if refused:
            raise VerificationError(f"{refused[0]} ({len(refused)} cop{'y' if len(refused) == 1 else 'ies'} refused)")
        what = f"{name}@{version}"
        raise SkillNotFound(f"skill {what} not found on any peer" + (" (the signed index names it)" if want_id else ""))
    best = good[0]
    added = store.add(best, origin=f"pull:{name}@{version}")
    return PullResult(best, added, replies, refused, notes)


@dataclass
class SyncResult:
    """What a sync did: replies, skills added, refusals, quarantines, and the signed receipts."""

    received: int = 0
    added: int = 0
    refused: list[str] = field(default_factory=list)
    conflicts: list[str] = field(default_factory=list)
    index_notes: list[str] = field(default_factory=list)
    nodes_seen: int = 0
    nodes_finished: int = 0
    missing: int = 0
    bad_receipts: int = 0

    @property
    def complete(self) -> bool:
        """True when every node seen sent a valid receipt and every skill it listed is held here."""
        return self.nodes_seen > 0 and self.nodes_finished >= self.nodes_seen and self.missing == 0

    @property
    def quarantined(self) -> list[str]:
        """The equivocations and conflicts this sync found (both contents quarantined)."""
        return self.conflicts


def verify_batch(payloads: list[tuple[str, bytes]], trust: Trust, held: set[str],
                 covered: dict[str, tuple[str, str, str]] | None = None,
                 pool: SignaturePool | None = None) -> tuple[list[SignedSkill], list[str], set[str]]:
    """Verify many received skill envelopes at once: envelopes already held (by id) are skipped
    before any parsing, each one is parsed once, its id is the sha256 of its payload, every check
    of :func:`~.signing.verify_envelope` is made (:func:`~.signing.check_batch`), signature
    included; an id listed in ``covered`` by its signer's verified index must carry the name and
    version listed there. ``pool``: a :class:`~.verifier.SignaturePool` whose workers check a
    share of the batch (all of those checks) while this process checks the rest; whatever they
    cannot answer is checked here. Returns (verified, refusals, ids of refused payloads)."""
    with paused_gc():  # one bounded batch: see paused_gc
        return _finish_batch(_start_batch(_open_batch(payloads, held), trust, covered, pool))


@dataclass
class _Batch:
    """A batch of received envelopes on its way through :func:`_open_batch` (parsed, deduplicated),
    :func:`_start_batch` (the workers' share sent, this process's share checked) and
    :func:`_finish_batch` (the workers' answers taken: whatever they cannot answer is checked here)."""

    opened: list[tuple[str, bytes, object, str]]
    refused: list[str]
    results: list = field(default_factory=list)
    rest: list = field(default_factory=list)  # the workers' share: (key, env, sid)
    ticket: object = None
    pool: SignaturePool | None = None
    trust: Trust | None = None
    covered: dict[str, tuple[str, str, str]] | None = None


def _open_batch(payloads: list[tuple[str, bytes]], held: set[str]) -> _Batch:
    """Parse each envelope once; skip what is held (by id) or repeated in the batch."""
    refused: list[str] = []
    seen: set[str] = set()
    opened = []
    for key, data in payloads:
        try:
            env = open_envelope(data, key)
        except VerificationError as exc:
            refused.append(str(exc))
            continue
        sid = skill_id(env.payload)
        if sid in held or sid in seen:
            continue
        seen.add(sid)
        opened.append((key, data, env, sid))
    return _Batch(opened, refused)


def _start_batch(b: _Batch, trust: Trust, covered: dict[str, tuple[str, str, str]] | None,
                 pool: SignaturePool | None) -> _Batch:
    """Send the workers their share of ``b`` (every check of it), then check the rest here."""
    items = [(key, env, sid) for key, _, env, sid in b.opened]
    keep = len(items) - (pool.share(len(items)) if pool is not None else 0)
    ticket = pool.submit_checks(items[keep:], trust, covered) if keep < len(items) else None
    if ticket is None:
        keep = len(items)
    b.ticket, b.pool, b.trust, b.covered, b.rest = ticket, pool, trust, covered, items[keep:]
    try:  # the workers check their share while this process checks its own
        b.results = check_batch(items[:keep], trust, covered)
    except BaseException:
        if ticket is not None:  # take their answers (and free the pool) before giving up
            pool.collect_checks(ticket)
            b.ticket = None
        raise
    return b


def _finish_batch(b: _Batch) -> tuple[list[SignedSkill], list[str], set[str]]:
    """The workers' answers to ``b`` (checked here if they have none), and the verdicts."""
    results = list(b.results)
    if b.rest:
        theirs = b.pool.collect_checks(b.ticket) if b.ticket is not None else None
        b.ticket = None
        results += theirs if theirs is not None else check_batch(b.rest, b.trust, b.covered)
    good, refused, refused_ids = [], list(b.refused), set()
    for (key, data, env, sid), res in zip(b.opened, results):
        if isinstance(res, str):
            refused.append(res)
            refused_ids.add(sid)
        else:
            good.append(SignedSkill(sid, res[0], res[1], env.keyid, bytes(data), payload=env.payload))
    return good, refused, refused_ids


def sync(
    session: zenoh.Session,
    store: Store,
    trusted: Trust,
    namespace: str,
    timeout: float = 30.0,
    wait: float = 5.0,
    batch: int = 128,
    on_progress: Callable[[SyncResult], None] | None = None,
) -> SyncResult:
    """Pull every skill and index the visible nodes hold and this store lacks. Verified skills are
    committed in batches of ``batch`` (whole skills only, one transaction each, by a writer thread
    while the next batch arrives), so an interrupted sync keeps what it verified. Complete only
    with a valid signed receipt from every node seen. ``on_progress`` is called (in the writer
    thread) after each committed batch."""
    trusted = as_trust(trusted)
    deadline = time.monotonic() + wait
    nodes = wait_for_nodes(session, namespace, wait)
    if not nodes:
        raise PeerUnavailable(f"no registry node is reachable in namespace {namespace!r}")
    asked = time.monotonic()
    result = SyncResult(nodes_seen=len(nodes))
    receipts: dict[str, Receipt] = {}
    refused_ids: set[str] = set()
    final = False
    while True:
        _sync_round(session, store, trusted, namespace, nodes, timeout, wait, batch, on_progress, result, receipts, refused_ids)
        # the routes have settled when a second liveliness answer, taken after this round's
        # transfer (and at least SETTLE_S after the first), names no node more; new nodes get
        # a round of their own, which asks only for what is still missing (past ``wait``, one last)
        more = {} if final else _new_nodes(session, namespace, nodes, asked, deadline)
        if not more:
            break
        nodes.update(more)
        result.nodes_seen = len(nodes)
        asked = time.monotonic()
        final = asked >= deadline
    result.nodes_finished = len(receipts)
    now_held = store.ids()
    listed = set().union(*(set(r.ids) for r in receipts.values())) if receipts else set()
    result.missing = len(listed - now_held - refused_ids)
    return result


def _sync_round(session: zenoh.Session, store: Store, trusted: Trust, namespace: str, nodes: dict[str, str], timeout: float,
                wait: float, batch: int, on_progress: Callable[[SyncResult], None] | None, result: SyncResult,
                receipts: dict[str, Receipt], refused_ids: set[str]) -> None:
    """One query of every node for what this store lacks (asked again while nobody answers)."""
    start, pause = time.monotonic(), 0.05
    while True:
        nonce = secrets.token_hex(16)
        held = store.ids()
        query = json.dumps({"have": sorted(held), "nonce": nonce}).encode()
        pending: list[tuple[str, bytes]] = []
        replied = False
        cover = _Cover(store, trusted)
        writer = _Writer(store, result, on_progress)
        pool = None
        flight = _Flight(writer, trusted, held, result, refused_ids)
        try:
            for key, payload in iter_replies(session, f"{skills_prefix(namespace)}/**", payload=query, timeout=timeout):
                replied = True
                if f"/{RECEIPT_CHUNK}/" in key:
                    try:
                        r = verify_receipt(payload, nonce, key)
                    except VerificationError:
                        result.bad_receipts += 1
                        continue
                    if r.kind == "sync" and nodes.get(r.zid) == r.key:
                        receipts[r.zid] = r
                    else:
                        result.bad_receipts += 1
                    continue
                if f"/{INDEX_CHUNK}/" in key:
                    result.index_notes += take_index(store, trusted, payload, key)
                    cover.stale = True
                    continue
                result.received += 1
                pending.append((key, payload))
                if len(pending) >= batch:
                    if pool is None:  # started at the first full batch, so a small sync never starts it
                        pool = shared_pool()
                    flight.next(pending, cover.get(), pool)
            flight.next(pending, cover.get(), pool)
            flight.land()
        finally:
            flight.abandon()
            writer.close()
        if replied or time.monotonic() - start > min(wait, 2.0):
            return
        time.sleep(pause)  # nobody answered yet: routes may still be forming
        pause *= 2


class _Cover:
    """The ids the held indexes vouch for, recomputed only after a new index arrived."""

    def __init__(self, store: Store, trust: Trust) -> None:
        self.store, self.trust, self.stale, self.ids = store, trust, True, {}

    def get(self) -> dict[str, tuple[str, str, str]]:
        if self.stale:
            self.ids, self.stale = covered_ids(held_indexes(self.store, self.trust)), False
        return self.ids


class _Writer:
    """Commits verified batches to the store in a thread of its own, in order, one transaction
    each, so that SQLite's writing (which releases the GIL) overlaps the transfer and the
    verification of the next batch. At most ``depth`` verified batches wait (bounded memory).
    :meth:`close` waits for every batch and re-raises a failed write."""

    def __init__(self, store: Store, result: SyncResult, on_progress: Callable[[SyncResult], None] | None = None,
                 depth: int = 2) -> None:
        self.store, self.result, self.on_progress = store, result, on_progress
        self.queue: queue.Queue[list[SignedSkill] | None] = queue.Queue(maxsize=depth)
        self.error: BaseException | None = None
        self.committed = 0  # batches written so far
        self.thread = threading.Thread(target=self._run, daemon=True, name="registry-sync-writer")
        self.thread.start()

    def _run(self) -> None:
        while True:
            good = self.queue.get()
            if good is None:
                return
            if self.error is not None:
                continue  # a write failed: drain, close() raises it
            try:
                added = self.store.add_many(good, origin="sync")
                self.result.added += added.added
                self.result.conflicts += added.quarantined
                self.committed += 1
                if self.on_progress is not None:
                    self.on_progress(self.result)
            except BaseException as exc:  # re-raised by put() or close() in the syncing thread
                self.error = exc

    def put(self, good: list[SignedSkill]) -> None:
        """Queue a verified batch (waits while ``depth`` batches wait)."""
        if self.error is not None:
            raise self.error
        self.queue.put(good)

    def close(self) -> None:
        """Wait until every queued batch is committed; re-raise a failed write."""
        self.queue.put(None)
        self.thread.join()
        if self.error is not None:
            raise self.error


class _Flight:
    """Batches verified one behind the other: a full batch is parsed, then the batch before it is
    finished (the workers' answers, which they made while this process received and parsed this
    one) and committed, then this one is started (the workers' share sent, this process's checked).
    So the workers check batch k while this process receives batch k + 1, with one ticket at a time
    in the pool. A skill of batch k + 1 that batch k also carried is checked twice and committed
    once (the held ids are those committed before it finishes)."""

    def __init__(self, writer: _Writer, trust: Trust, held: set[str], result: SyncResult, refused_ids: set[str]) -> None:
        self.writer, self.trust, self.held, self.result, self.refused_ids = writer, trust, held, result, refused_ids
        self.flying: _Batch | None = None

    def next(self, pending: list[tuple[str, bytes]], covered: dict[str, tuple[str, str, str]] | None,
             pool: SignaturePool | None) -> None:
        if not pending:
            return
        with paused_gc():  # one bounded batch: see paused_gc
            opened = _open_batch(pending, self.held)
            pending.clear()
            self.land()
            self.flying = _start_batch(opened, self.trust, covered, pool)

    def land(self) -> None:
        """Finish and commit the batch in flight, if any."""
        b, self.flying = self.flying, None
        if b is None:
            return
        with paused_gc():
            good, refused, bad = _finish_batch(b)
        self.result.refused += refused
        self.refused_ids |= bad
        good = [g for g in good if g.id not in self.held]
        if good:
            self.writer.put(good)
            self.held |= {g.id for g in good}

    def abandon(self) -> None:
        """After a failure: take the workers' answers to a batch in flight (freeing the pool), keep nothing."""
        b, self.flying = self.flying, None
        if b is not None and b.ticket is not None:
            b.pool.collect_checks(b.ticket)


def announce(
    session: zenoh.Session, namespace: str, signed: SignedSkill, trusted: Trust | None = None, wait: float = 5.0,
    confirm: float = 5.0, indexes: list[bytes] = (),
) -> Receipt | None:
    """Announce ``signed`` (and the index envelopes ``indexes``) and return the receipt of a node
    that now holds it, signed by a key in ``trusted`` (the node's key must be trusted here); None
    if no such receipt came within ``confirm`` s; :class:`PeerUnavailable` if no node is visible."""
    import zenoh

    nodes = wait_for_nodes(session, namespace, wait)
    if not nodes:
        raise PeerUnavailable(f"no registry node is reachable in namespace {namespace!r}")
    key = skill_key(namespace, signed.name, signed.version)
    publisher = session.declare_publisher(key, allowed_destination=zenoh.Locality.REMOTE)
    try:
        deadline = time.monotonic() + confirm
        while not publisher.matching_status and time.monotonic() < deadline:
            time.sleep(0.01)
        while time.monotonic() < deadline:
            for env in indexes:
                idx = open_envelope(env)
                doc = json.loads(idx.payload)
                session.put(index_key(namespace, doc["namespace"], doc["author"]), env, allowed_destination=zenoh.Locality.REMOTE)
            publisher.put(signed.envelope)
            nonce = secrets.token_hex(16)
            ask = json.dumps({"confirm": signed.id, "nonce": nonce}).encode()
            for _key, payload in iter_replies(session, receipt_key(namespace), payload=ask, timeout=min(1.0, confirm)):
                try:
                    r = verify_receipt(payload, nonce, _key)
                except VerificationError:
                    continue
                if r.kind == "push" and signed.id in r.ids and nodes.get(r.zid) == r.key and (trusted is None or r.key in trusted):
                    return r
            time.sleep(0.2)
        return None
    finally:
        publisher.undeclare()


def check_conflict(store: Store, signed: SignedSkill) -> None:
    """:class:`StoreConflict` if the store holds a different skill under ``signed``'s name and version."""
    for row in store.versions(signed.name, envelope=False):
        if normal_version(row.version) == normal_version(signed.version) and row.id != signed.id:
            raise StoreConflict(
                f"{signed.name}@{signed.version} is already stored with different content ({row.id[:19]}...); "
                "stored skills never change: give the new one another version"
            )


__all__ = ["PullResult", "SyncResult", "announce", "check_conflict", "fetch_indexes", "iter_replies", "pull", "sync",
           "take_index", "trusted_keys", "verify_batch", "wait_for_nodes", "RegistryError"]

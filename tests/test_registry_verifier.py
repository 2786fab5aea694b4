"""The signature pool of a sync (``registry/verifier.py``): its answers decide nothing it did not
check, and a pool that cannot answer leaves every signature to be checked in-process."""

from __future__ import annotations

import base64
import json

import pytest

from tooluse.registry import client
from tooluse.registry.identity import load_identity
from tooluse.registry.samples import make_skill
from tooluse.registry.signing import SKILL_TYPE, canonical, seal, sign_skill
from tooluse.registry.trust import as_trust
from tooluse.registry.verifier import SignaturePool


def _garbage_signature(envelope: bytes, byte: int) -> bytes:
    """``envelope`` with one bit of its signature flipped."""
    env = json.loads(envelope)
    sig = bytearray(base64.b64decode(env["signatures"][0]["sig"]))
    sig[byte] ^= 0x01
    env["signatures"][0]["sig"] = base64.b64encode(bytes(sig)).decode()
    return json.dumps(env).encode()


def _wrong_hash(name: str) -> dict:
    """A skill document whose content no longer matches its content hash."""
    raw = make_skill(name, "1.0.0").model_dump(mode="json")
    raw["effect"]["theta_mean"] = 0.123456
    return raw


@pytest.fixture(scope="module")
def batch(tmp_path_factory):
    """40 good envelopes, one with a garbage signature, one signed with a wrong content hash."""
    ident = load_identity(tmp_path_factory.mktemp("home"))
    good = [sign_skill(make_skill(f"s{i:02d}", "1.0.0", seed=i), ident) for i in range(40)]
    items = [(f"k{i}", g.envelope) for i, g in enumerate(good)]
    items[7:7] = [("bad-sig", _garbage_signature(sign_skill(make_skill("stir", "1.0.0"), ident).envelope, 5))]
    items[20:20] = [("bad-hash", seal(SKILL_TYPE, canonical(_wrong_hash("push")), ident))]
    return as_trust({ident.key_id: ("*",)}), items, {g.id for g in good}


def _check(result, good_ids):
    good, refused, _ = result
    assert {g.id for g in good} == good_ids and len(good) == 40
    assert len(refused) == 2
    assert any("source=bad-sig" in r and "signature does not verify" in r for r in refused)
    assert any("source=bad-hash" in r and "wrong content hash" in r for r in refused)


def test_the_pool_checks_every_signature_of_a_batch(batch):
    trust, items, good_ids = batch
    pool = SignaturePool(workers=2)
    try:
        assert pool.wait_ready()
        _check(client.verify_batch(items, trust, set(), None, pool), good_ids)
        assert pool.used == 1  # answered by the workers, not in-process
    finally:
        pool.close()


def test_a_dead_worker_leaves_the_checks_to_this_process(batch):
    trust, items, good_ids = batch
    pool = SignaturePool(workers=1)
    try:
        assert pool.wait_ready()
        pool.workers[0].proc.kill()
        pool.workers[0].proc.wait()
        _check(client.verify_batch(items, trust, set(), None, pool), good_ids)
        assert pool.used == 0 and pool.broken
    finally:
        pool.close()


def test_a_worker_answering_the_wrong_count_is_not_believed(batch, monkeypatch):
    trust, items, good_ids = batch
    pool = SignaturePool(workers=1)
    try:
        assert pool.wait_ready()
        w = pool.workers[0]
        real = w.send
        monkeypatch.setattr(w, "send", lambda part, *a: real(part[:-1], *a))  # one item short: the answer cannot be matched
        _check(client.verify_batch(items, trust, set(), None, pool), good_ids)
        assert pool.used == 0 and pool.broken
    finally:
        pool.close()


def test_workers_zero_means_no_pool(monkeypatch):
    from tooluse.registry import verifier

    monkeypatch.setenv(verifier.WORKERS_ENV, "0")
    assert verifier.default_workers() == 0 and verifier.shared_pool() is None
    monkeypatch.setenv(verifier.WORKERS_ENV, "3")
    assert verifier.default_workers() == 3
    monkeypatch.setenv(verifier.WORKERS_ENV, "auto")
    assert 1 <= verifier.default_workers() <= 4


@pytest.mark.parametrize("cores, load, workers", [(1, 0.0, 0), (2, 0.0, 1), (2, 1.6, 1), (2, 2.2, 0), (2, 7.0, 0),
                                                  (3, 0.5, 2), (3, 2.5, 1), (8, 6.5, 2), (16, 0.0, 4)])
def test_by_default_one_worker_per_free_core_beyond_the_syncing_process(monkeypatch, cores, load, workers):
    from tooluse.registry import verifier

    monkeypatch.delenv(verifier.WORKERS_ENV, raising=False)
    monkeypatch.setattr(verifier, "_cores", lambda: cores)
    monkeypatch.setattr(verifier, "_load", lambda: load)
    assert verifier.default_workers() == workers
    if workers == 0:
        assert verifier.shared_pool() is None
    monkeypatch.setenv(verifier.WORKERS_ENV, "auto")  # whatever the load
    assert verifier.default_workers() == max(1, min(4, cores - 1))


@pytest.fixture(scope="module")
def mixed(tmp_path_factory):
    """36 good envelopes, then one of each flaw (all in the workers' share of the batch)."""
    ident = load_identity(tmp_path_factory.mktemp("mixed"))
    good = [sign_skill(make_skill(f"yale/s{i:02d}", "1.0.0", seed=i), ident) for i in range(36)]
    bad_schema = make_skill("yale/pull", "1.0.0").model_dump(mode="json")
    bad_schema["trajectory"]["T_fs_prep_end"]["quaternion"] = [1.0, 1.0, 0.0, 0.0]
    rewritten = json.loads(sign_skill(make_skill("yale/wipe", "1.0.0"), ident).envelope)
    body = json.loads(base64.b64decode(rewritten["payload"]))
    rewritten["payload"] = base64.b64encode(json.dumps(body, indent=1).encode()).decode()  # re-serialised after signing
    listed = sign_skill(make_skill("yale/lift", "1.0.0"), ident)
    flawed = [
        ("bad-sig", _garbage_signature(sign_skill(make_skill("yale/stir", "1.0.0"), ident).envelope, 9), "signature does not verify"),
        ("bad-hash", seal(SKILL_TYPE, canonical(_wrong_hash("yale/push")), ident), "wrong content hash"),
        ("bad-schema", seal(SKILL_TYPE, canonical(bad_schema), ident), "schema violation"),
        ("rewritten", json.dumps(rewritten).encode(), "signature does not verify"),
        ("unowned", sign_skill(make_skill("mit/push", "1.0.0"), ident).envelope, "may not publish"),
        ("listed-otherwise", listed.envelope, "the index lists"),
    ]
    items = [(f"k{i}", g.envelope) for i, g in enumerate(good)] + [(k, e) for k, e, _ in flawed]
    covered = {listed.id: (ident.key_id, "yale/lift", "2.0.0")}
    return as_trust({ident.key_id: ("yale/*",)}), items, covered, {g.id for g in good}, {k: m for k, _, m in flawed}


def test_the_workers_make_every_check_of_their_share(mixed):
    trust, items, covered, good_ids, flaws = mixed
    pool = SignaturePool(workers=1)
    try:
        assert pool.wait_ready()
        assert pool.share(len(items)) >= len(flaws)  # every flawed item is in the workers' share
        good, refused, bad = client.verify_batch(items, trust, set(), covered, pool)
        assert pool.used == 1 and not pool.broken
    finally:
        pool.close()
    assert {g.id for g in good} == good_ids and len(bad) == len(flaws)
    for source, msg in flaws.items():
        assert any(f"source={source}" in r and msg in r for r in refused), (source, refused)
    # the same answers as every check made in this process
    alone = client.verify_batch(items, trust, set(), covered, None)
    assert sorted(refused) == sorted(alone[1]) and [g.id for g in good] == [g.id for g in alone[0]]
    assert [(g.name, g.version, g.author, g.envelope) for g in good] == [(g.name, g.version, g.author, g.envelope) for g in alone[0]]


def _answered(n, blob, count=None):
    """What the parent makes of a check answer ``blob`` (a pickle) for ``n`` items."""
    import os
    import pickle
    import time
    from types import SimpleNamespace

    from tooluse.registry.verifier import _LEN, _Worker

    r, w = os.pipe()
    data = pickle.dumps(blob) if not isinstance(blob, bytes) else blob
    os.write(w, _LEN.pack(n if count is None else count) + _LEN.pack(len(data)) + data)
    os.close(w)
    with os.fdopen(r, "rb", buffering=0) as out:
        fake = SimpleNamespace(proc=SimpleNamespace(stdout=out), _read=_Worker._read)
        return _Worker.receive_checks(fake, n, time.monotonic() + 5)


@pytest.mark.parametrize("blob", [[("yale/a", 1)], [("yale/a", "1.0", "x")], [None], ("yale/a", "1.0"), [b"refused"],
                                  [("yale/a", "1.0"), "refused"], b"not a pickle"])
def test_a_malformed_check_answer_is_not_believed(blob):
    with pytest.raises(OSError):
        _answered(1, blob)


def test_a_well_formed_check_answer_is_taken():
    assert _answered(2, [("yale/a", "1.0"), "refused: x"]) == [("yale/a", "1.0"), "refused: x"]
    with pytest.raises(OSError):
        _answered(2, [("yale/a", "1.0"), "refused: x"], count=3)


class _Writer:
    """What the sync's writer thread is handed, in order."""

    def __init__(self) -> None:
        self.batches: list[list] = []

    def put(self, good) -> None:
        self.batches.append(list(good))


def test_batches_in_flight_one_behind_another_give_the_serial_verdicts(batch):
    """The sync's :class:`client._Flight`: the workers check batch k while the next is parsed; every
    batch's flaws are still refused, a skill that two batches carry is committed once, and the
    verdicts are those of the batches verified one at a time in this process."""
    trust, items, good_ids = batch
    stream = items + items  # all again, as a second node would send them: batches of 34, 34, 16
    pool = SignaturePool(workers=1)
    try:
        assert pool.wait_ready()
        writer, held, refused_ids = _Writer(), set(), set()
        result = client.SyncResult()
        flight = client._Flight(writer, trust, held, result, refused_ids)
        pending = []
        for item in stream:
            pending.append(item)
            if len(pending) >= 34:  # >= the pool's smallest batch: every batch is shared with the worker
                flight.next(pending, None, pool)
                assert flight.flying is not None and not pending
        flight.next(pending, None, pool)
        flight.land()
        assert pool.used >= 2 and not pool.broken and flight.flying is None
    finally:
        pool.close()
    committed = [g.id for b in writer.batches for g in b]
    assert sorted(committed) == sorted(good_ids) and len(committed) == len(set(committed))
    assert held == good_ids
    assert any("source=bad-sig" in r for r in result.refused) and any("source=bad-hash" in r for r in result.refused)
    # the same verdicts as one batch at a time, every check in this process
    alone_held, alone_refused = set(), []
    for a in range(0, len(stream), 34):
        good, refused, _ = client.verify_batch(stream[a:a + 34], trust, alone_held, None, None)
        alone_held |= {g.id for g in good}
        alone_refused += refused
    assert alone_held == held and sorted(alone_refused) == sorted(result.refused)


# --- the signature check itself: libsodium (PyNaCl) against OpenSSL (cryptography, the signer) ---

from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402


@settings(max_examples=60, deadline=None)
@given(seed=st.binary(min_size=32, max_size=32), message=st.binary(max_size=3000),
       flip=st.integers(min_value=0, max_value=64 * 8 + 3000 * 8 - 1))
def test_libsodium_takes_every_openssl_signature_and_no_flipped_bit(seed, message, flip):
    """A sync's signatures are checked by libsodium, signed by OpenSSL: both agree on every honest
    signature (taken) and on every one-bit change of the signature or the message (refused)."""
    from cryptography.exceptions import InvalidSignature
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

    from tooluse.registry.identity import key_id_from_public, verify_signature

    private = Ed25519PrivateKey.from_private_bytes(seed)
    key, sig = key_id_from_public(private.public_key()), private.sign(message)
    assert verify_signature(key, sig, message)
    bit = flip % (8 * (64 + len(message)))
    sig2, msg2 = bytearray(sig), bytearray(message)
    if bit < 64 * 8:
        sig2[bit // 8] ^= 1 << (bit % 8)
    else:
        msg2[bit // 8 - 64] ^= 1 << (bit % 8)
    sig2, msg2 = bytes(sig2), bytes(msg2)
    try:
        private.public_key().verify(sig2, msg2)
        openssl = True
    except InvalidSignature:
        openssl = False
    assert openssl is False and verify_signature(key, sig2, msg2) is False


def test_a_signature_of_the_wrong_length_or_key_is_refused():
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

    from tooluse.registry.identity import key_id_from_public, verify_signature

    a, b = Ed25519PrivateKey.generate(), Ed25519PrivateKey.generate()
    sig = a.sign(b"data")
    assert verify_signature(key_id_from_public(a.public_key()), sig, b"data")
    assert not verify_signature(key_id_from_public(b.public_key()), sig, b"data")
    assert not verify_signature(key_id_from_public(a.public_key()), sig[:63], b"data")
    assert not verify_signature(key_id_from_public(a.public_key()), sig + b"\0", b"data")
    assert not verify_signature("ed25519:zz", sig, b"data")

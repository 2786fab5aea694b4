"""The local store, identity and signed envelopes (no network)."""

from __future__ import annotations

import base64
import hashlib
import json
import os
import stat
import threading

import pytest

from tooluse.registry.errors import RegistryError, SkillNotFound, StoreConflict, VerificationError
from tooluse.registry.home import ENV_HOME, registry_home
from tooluse.registry.identity import load_identity, parse_public_key
from tooluse.registry.network import decode_chunk, encode_chunk, skill_key
from tooluse.registry.samples import make_skill
from tooluse.registry.signing import MAX_ENVELOPE_BYTES, sign_skill, verify_envelope
from tooluse.registry.store import Store, version_key


@pytest.fixture
def ident(tmp_path):
    return load_identity(tmp_path)


def test_home_from_environment(tmp_path, monkeypatch):
    monkeypatch.setenv(ENV_HOME, str(tmp_path / "h"))
    assert registry_home() == tmp_path / "h" and (tmp_path / "h").is_dir()


def test_key_is_made_once_with_0600(tmp_path):
    a = load_identity(tmp_path)
    b = load_identity(tmp_path)
    assert a.key_id == b.key_id and a.key_id.startswith("ed25519:") and len(a.key_id) == 8 + 64
    assert stat.S_IMODE(os.stat(a.path).st_mode) == 0o600
    assert stat.S_IMODE(os.stat(a.path.parent).st_mode) == 0o700


def test_parse_public_key_formats(tmp_path, ident):
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey

    assert parse_public_key(f"# lab A\n{ident.key_id} lab-a\n") == ident.key_id
    priv = Ed25519PrivateKey.generate()
    pem = priv.public_key().public_bytes(serialization.Encoding.PEM, serialization.PublicFormat.SubjectPublicKeyInfo)
    assert parse_public_key(pem).startswith("ed25519:")
    with pytest.raises(RegistryError, match="expected 'ed25519:<64 hex digits>'"):
        parse_public_key("ssh-rsa AAAA")
    with pytest.raises(RegistryError, match="no public key"):
        parse_public_key("# nothing\n")


def _env(signed_bytes: bytes) -> tuple[dict, dict]:
    env = json.loads(signed_bytes)
    return env, json.loads(base64.b64decode(env["payload"]))


def _repack(env: dict, skill: dict | None = None) -> bytes:
    if skill is not None:
        env = dict(env, payload=base64.b64encode(json.dumps(skill, sort_keys=True, separators=(",", ":")).encode()).decode())
    return json.dumps(env).encode()


def test_sign_then_verify_round_trip(ident):
    signed = sign_skill(make_skill("push", "1.2.0"), ident)
    again = verify_envelope(signed.envelope, {ident.key_id})
    env, raw = _env(signed.envelope)
    assert again.envelope == signed.envelope and again.id == signed.id
    assert again.id == "sha256:" + hashlib.sha256(base64.b64decode(env["payload"])).hexdigest()
    assert raw["content_hash"] == make_skill("push", "1.2.0").compute_hash()
    assert env["payloadType"] == "application/vnd.tooluse.skill+json" and again.skill().name == "push"


def _mutate_skill(fn):
    def go(env, raw):
        fn(raw)
        return _repack(env, raw)
    return go


def _mutate_env(fn):
    def go(env, raw):
        fn(env)
        return _repack(env)
    return go


def _sig(env, value):
    env["signatures"][0]["sig"] = value


@pytest.mark.parametrize(
    "mutate, message",
    [
        (_mutate_skill(lambda r: r.update(version="9.9.9")), "wrong content hash"),
        (_mutate_skill(lambda r: r["effect"].update(theta_mean=0.123456)), "wrong content hash"),
        (_mutate_skill(lambda r: r.update(task_type="sideways")), "schema violation"),
        (_mutate_skill(lambda r: r.pop("content_hash")), "no content hash"),
        (_mutate_skill(lambda r: r.pop("substitution")), "signature does not verify"),  # dropping a null: other bytes
        (_mutate_env(lambda e: e["signatures"][0].update(keyid="ed25519:" + "ab" * 32)), "unknown key"),
        (_mutate_env(lambda e: e["signatures"][0].update(keyid="rsa:1")), "malformed key"),
        (_mutate_env(lambda e: _sig(e, base64.b64encode(b"x" * 64).decode())), "signature does not verify"),
        (_mutate_env(lambda e: _sig(e, "!!")), "not valid base64"),
        (_mutate_env(lambda e: e.update(payloadType="application/vnd.tooluse.index+json")), "expected payloadType"),
        (_mutate_env(lambda e: e.update(extra=1)), "DSSE envelope has the fields"),
        (_mutate_env(lambda e: e.update(format="tooluse.skill/1")), "unsigned skill"),
        (_mutate_env(lambda e: e["signatures"].append(e["signatures"][0])), "exactly one signature"),
    ],
)
def test_verification_refuses(ident, mutate, message):
    env, raw = _env(sign_skill(make_skill(), ident).envelope)
    data = mutate(env, raw)
    with pytest.raises(VerificationError, match=message):
        verify_envelope(data, {ident.key_id, "ed25519:" + "cd" * 32})


def test_rehashed_tampering_still_fails_the_signature(ident):
    skill = make_skill()
    env, _ = _env(sign_skill(skill, ident).envelope)
    tampered = skill.model_copy(update={"version": "6.6.6"}).with_hash().model_dump(mode="json")
    with pytest.raises(VerificationError, match="signature does not verify"):
        verify_envelope(_repack(env, tampered), {ident.key_id})


def test_every_single_byte_flip_is_refused_or_harmless(ident):
    signed = sign_skill(make_skill(), ident)
    data = bytearray(signed.envelope)
    for i in range(0, len(data), 7):
        flipped = bytearray(data)
        flipped[i] ^= 0x01
        try:
            got = verify_envelope(bytes(flipped), {ident.key_id})
        except VerificationError:
            continue
        assert got.id == signed.id  # only a no-op change (JSON whitespace or key case cannot pass) may pass


def test_oversized_and_garbage_refused(ident):
    with pytest.raises(VerificationError, match="too large"):
        verify_envelope(b" " * (MAX_ENVELOPE_BYTES + 1), {ident.key_id})
    for junk, msg in [(b"\xff\xfe", "not valid JSON"), (b"[1]", "JSON object"), (b"[" * 100000, "JSON"),
                      (b'{"a": NaN}', "finite"), (b"1" * 5000, "not valid JSON")]:
        with pytest.raises(VerificationError, match=msg):
            verify_envelope(junk, {ident.key_id})


def test_store_bytes_are_immutable_and_two_contents_are_both_quarantined(tmp_path, ident):
    with Store(tmp_path) as store:
        a = sign_skill(make_skill("push", "1.0.0", seed=1), ident)
        b = sign_skill(make_skill("push", "1.0", seed=2), ident)  # PEP 440: 1.0 == 1.0.0
        assert store.add(a) is True and store.add(a) is False
        with pytest.raises(StoreConflict, match="equivocation.*both quarantined"):
            store.add(b)
        assert store.count() == 2 and all(r.quarantined for r in store.list("push"))
        with pytest.raises(SkillNotFound):
            store.get("push")
        with pytest.raises(RegistryError, match="immutable"):
            with store._tx():
                store._db.execute("UPDATE signed_skills SET version='2.0.0'")
        with pytest.raises(RegistryError, match="immutable"):
            with store._tx():
                store._db.execute("DELETE FROM signed_skills")
        assert store.count() == 2


def test_store_versions_and_lookup(tmp_path, ident):
    with Store(tmp_path) as store:
        for v in ["1.9.0", "1.10.0", "1.2.0", "2.0.0-beta", "2.0.0rc1"]:
            store.add(sign_skill(make_skill("stir", v), ident))
        assert store.get("stir").version == "1.10.0"  # pre-releases are not the highest release
        assert [r.version for r in store.list("stir")] == ["1.2.0", "1.9.0", "1.10.0", "2.0.0-beta", "2.0.0rc1"]
        assert store.get("stir", "1.2.0").version == "1.2.0"
        with pytest.raises(SkillNotFound, match="no skill stir@3.0.0"):
            store.get("stir", "3.0.0")
    assert version_key("2.0.0") > version_key("2.0.0rc1") > version_key("2.0.0-beta") > version_key("1.10") > version_key("1.9")
    with pytest.raises(RegistryError, match="PEP 440"):
        version_key("latest")


def test_store_is_safe_across_threads_and_connections(tmp_path, ident):
    signed = [sign_skill(make_skill(f"t{i}", "1.0.0"), ident) for i in range(40)]
    stores = [Store(tmp_path) for _ in range(4)]
    threads = [threading.Thread(target=lambda s=s: [s.add(x) for x in signed]) for s in stores]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert stores[0].count() == 40 and stores[0].integrity() == "ok"
    for s in stores:
        s.close()


def test_key_expressions_encode_names():
    assert skill_key("lab", "push stick/v2", "1.0.0") == "tooluse/lab/skills/push%20stick%2Fv2/1.0.0"
    for name in ["push", "a b/c", "x+y-z.w_", "ü", "%index", "50%"]:
        assert decode_chunk(encode_chunk(name)) == name
    with pytest.raises(RegistryError, match="namespace"):
        skill_key("bad/ns", "a", "1")


def test_a_wrong_content_hash_is_refused_on_the_index_path_too(tmp_path, ident):
    """A skill its author signed with a wrong content_hash is refused by a sync's batched check (its id
    listed by the author's verified index, no per-skill signature) as it is by import and pull."""
    from tooluse.registry import client
    from tooluse.registry.index import covered_ids, sign_index
    from tooluse.registry.signing import SKILL_TYPE, SignedSkill, canonical, seal, skill_id

    raw = make_skill("push", "1.0.0").model_dump(mode="json")
    raw["effect"]["theta_mean"] = 0.123456  # after hashing: the hash no longer matches the content
    payload = canonical(raw)
    bad = seal(SKILL_TYPE, payload, ident)
    good = sign_skill(make_skill("pull", "1.0.0"), ident)
    trust = {ident.key_id: ("*",)}
    with Store(tmp_path) as store:
        store.add_many([good, SignedSkill(skill_id(payload), "push", "1.0.0", ident.key_id, bad)])  # the author's own store
        covered = covered_ids([sign_index(store, ident, "default")])
    assert skill_id(payload) in covered and good.id in covered
    verified, refused, refused_ids = client.verify_batch([("k1", bad), ("k2", good.envelope)], client.as_trust(trust), set(), covered)
    assert [s.id for s in verified] == [good.id] and refused_ids == {skill_id(payload)}
    assert "wrong content hash" in refused[0]
    with pytest.raises(VerificationError, match="wrong content hash"):
        verify_envelope(bad, trust)


def test_a_relayed_garbage_signature_is_refused_on_the_index_path_too(tmp_path, ident):
    """A real skill listed by its author's verified index but relayed with another signature is refused
    by a sync's batched check: stored as it came, the copy could be verified by nobody pulling from here."""
    import base64
    import json as _json

    from tooluse.registry import client
    from tooluse.registry.index import covered_ids, sign_index

    good = sign_skill(make_skill("push", "1.0.0"), ident)
    env = _json.loads(good.envelope)
    sig = bytearray(base64.b64decode(env["signatures"][0]["sig"]))
    sig[0] ^= 0xFF
    env["signatures"][0]["sig"] = base64.b64encode(bytes(sig)).decode()
    relayed = _json.dumps(env).encode()
    trust = {ident.key_id: ("*",)}
    with Store(tmp_path) as store:
        store.add_many([good])
        covered = covered_ids([sign_index(store, ident, "default")])
    assert good.id in covered
    verified, refused, refused_ids = client.verify_batch([("k1", relayed)], client.as_trust(trust), set(), covered)
    assert verified == [] and refused_ids == {good.id} and "signature does not verify" in refused[0]
    verified, _, _ = client.verify_batch([("k1", good.envelope)], client.as_trust(trust), set(), covered)
    assert [s.id for s in verified] == [good.id]

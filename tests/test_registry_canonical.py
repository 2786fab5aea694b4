"""The fast writer of a skill's content-hash bytes (``signing.content_bytes``) gives the core's
``canonical_json`` bytes exactly, or falls back to it; and the sync path still refuses what it must."""

from __future__ import annotations

import json
import math
import random
import struct

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from tooluse.core.documents import _drop_none, canonical_json
from tooluse.registry import client, signing
from tooluse.registry.identity import load_identity
from tooluse.registry.samples import make_skill
from tooluse.registry.signing import SKILL_TYPE, canonical, content_bytes, seal, sign_skill, skill_id
from tooluse.registry.trust import as_trust

PROPERTY = settings(max_examples=100, deadline=None, suppress_health_check=list(HealthCheck), derandomize=True)


def _python(data) -> bytes:
    return json.dumps(data, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode()


# floats of every magnitude: any bit pattern, and the decades around the places where the two
# writers switch to exponents (1e-5, 1e-4, 1e16)
finite = st.floats(allow_nan=False, allow_infinity=False)
around_switches = st.builds(lambda m, e: m * 10.0 ** e, st.floats(-10, 10, allow_nan=False), st.integers(-8, 22))
texts = st.text(st.characters(codec="utf-8"), max_size=12) | st.text(max_size=12)  # the second may hold lone surrogates
scalars = (st.none() | st.booleans() | st.integers(-2**70, 2**70) | finite | around_switches
           | st.sampled_from([0.0, -0.0, 1e-5, 1e-4, 9.99e-5, 1e16, 9999999999999998.0, 5e-324, 1.7976931348623157e308]) | texts)
documents = st.recursive(scalars, lambda c: st.lists(c, max_size=5) | st.dictionaries(texts, c, max_size=5), max_leaves=30)
# documents the fast path must answer for: floats written without an exponent, no None, text that
# cannot spell a marker (any other character, control characters and astral ones included)
plain_floats = st.floats(1e-4, 1e16, exclude_max=True) | st.floats(-1e16, -1e-4, exclude_min=True) | st.just(0.0)
plain_texts = st.text(st.characters(codec="utf-8", exclude_characters="e"), max_size=12)
plain = st.recursive(st.booleans() | st.integers(-2**63, 2**64 - 1) | plain_floats | plain_texts,
                     lambda c: st.lists(c, max_size=5) | st.dictionaries(plain_texts, c, max_size=5), max_leaves=30)


def _core(raw) -> bytes:
    return canonical_json(raw, exclude={"content_hash"})


@PROPERTY
@given(documents)
def test_fast_content_is_the_cores_bytes_or_nothing(doc):
    raw = {"doc": doc, "content_hash": "sha256:" + "0" * 64}
    fast = signing._fast_content(raw)
    try:
        slow = _core(raw)
    except (ValueError, TypeError):  # a lone surrogate cannot be encoded: the fast path must not answer
        assert fast is None
        return
    assert fast is None or fast == slow


@PROPERTY
@given(plain)
def test_fast_content_answers_for_plain_documents(doc):
    raw = {"doc": doc}
    assert signing._fast_content(raw) == _core(raw)


@settings(PROPERTY, max_examples=40)
@given(st.dictionaries(texts, documents, max_size=6))
def test_content_bytes_are_the_cores(raw):
    try:
        expected = _core(raw)
    except (ValueError, TypeError):
        with pytest.raises((ValueError, TypeError)):
            content_bytes(raw)
        return
    assert content_bytes(raw) == expected


def test_floats_of_every_bit_pattern_and_decade():
    rng = random.Random(17)
    values = [struct.unpack("<d", rng.getrandbits(64).to_bytes(8, "little"))[0] for _ in range(15_000)]
    values += [rng.uniform(-1, 1) * 10.0 ** rng.randint(-330, 308) for _ in range(15_000)]
    values += [rng.uniform(-1, 1) * 10.0 ** rng.randint(-7, 18) for _ in range(15_000)]
    values += [round(rng.uniform(-1, 1) * 10.0 ** rng.randint(-6, 17), rng.randint(0, 17)) for _ in range(15_000)]
    values = [v for v in values if math.isfinite(v)] + [0.0, -0.0, 1e-4, -1e-4, 1e16, 9999999999999998.0, 5e-324]
    for v in values:
        out = signing._fast_content({"v": [v]})
        assert out is None or out == _python({"v": [v]}), v
        if 1e-4 <= abs(v) < 1e16 or v == 0:  # written without an exponent by both: the fast path must answer
            assert out is not None, v


def test_the_sample_skills_take_the_fast_path():
    raw = make_skill("push", "1.0.0").model_dump(mode="json")
    assert signing._fast_content(raw) == _core(raw)


def test_an_infinite_number_is_refused_not_written_as_null():
    """``1e400`` parses to infinity; orjson would write ``null`` where json.dumps refuses."""
    from pydantic_core import from_json

    raw = from_json(b'{"a":1e400,"b":[-1e400]}', allow_inf_nan=False)
    assert signing._fast_content(raw) is None
    with pytest.raises(ValueError):
        content_bytes(raw)


@pytest.fixture()
def ident(tmp_path):
    return load_identity(tmp_path / "home")


def _signed_with_hash(ident, raw, hash_of: bytes) -> bytes:
    raw = dict(raw, content_hash="sha256:" + __import__("hashlib").sha256(hash_of).hexdigest())
    return seal(SKILL_TYPE, canonical(raw), ident)


@pytest.mark.parametrize("value", [3.25e-05, -1.5e-07, 2.5e+17])
def test_sync_path_decides_by_the_cores_bytes_where_orjson_differs(ident, value):
    """A float orjson writes otherwise than Python (``0.0000325`` against ``3.25e-05``): hashed over
    Python's bytes, the skill is taken; hashed over orjson's bytes (an author who hashed with another
    writer, or an attacker probing the fast path), it is refused as a wrong content hash."""
    import orjson

    raw = make_skill("push", "1.0.0").model_dump(mode="json")
    raw["effect"]["theta_mean"] = value
    body = _drop_none({k: v for k, v in raw.items() if k != "content_hash"})  # what the core hashes, before writing
    if orjson.dumps(body, option=orjson.OPT_SORT_KEYS) == _python(body):  # orjson 3.13 writes 2.5e+17 as Python does
        pytest.skip(f"this orjson ({orjson.__version__}) writes {value!r} as Python does")
    honest = _signed_with_hash(ident, raw, canonical_json(raw, exclude={"content_hash"}))
    other = _signed_with_hash(ident, raw, orjson.dumps(body, option=orjson.OPT_SORT_KEYS))
    trust = as_trust({ident.key_id: ("*",)})
    good, refused, bad = client.verify_batch([("k1", honest), ("k2", other)], trust, set())
    assert [g.id for g in good] == [skill_id(signing.open_envelope(honest).payload)]
    assert len(refused) == 1 and "wrong content hash" in refused[0]


def test_sync_path_refuses_wrong_hash_wrong_signature_and_a_rewritten_payload(ident):
    """The batched (sync) check refuses a wrong content hash, a garbage signature, and a payload
    re-written by another serialiser (other bytes than were signed), and takes the good one."""
    import base64

    good = sign_skill(make_skill("pull", "1.0.0"), ident)
    raw = make_skill("push", "1.0.0").model_dump(mode="json")
    raw["effect"]["theta_mean"] = 0.123456
    wrong_hash = seal(SKILL_TYPE, canonical(raw), ident)
    env = json.loads(sign_skill(make_skill("stir", "1.0.0"), ident).envelope)
    env["signatures"][0]["sig"] = base64.b64encode(bytes(64)).decode()
    garbage_sig = json.dumps(env).encode()
    env = json.loads(sign_skill(make_skill("cut", "1.0.0"), ident).envelope)
    spaced = json.dumps(json.loads(base64.b64decode(env["payload"])), sort_keys=True).encode()  # ", " and ": "
    env["payload"] = base64.b64encode(spaced).decode()
    rewritten = json.dumps(env).encode()
    trust = as_trust({ident.key_id: ("*",)})
    got, refused, _ = client.verify_batch([("a", wrong_hash), ("b", garbage_sig), ("c", rewritten), ("d", good.envelope)], trust, set())
    assert [g.id for g in got] == [good.id]
    assert sorted(r.split("refused: ")[1][:20] for r in refused) == sorted(
        ["wrong content hash (", "the signature does n", "the signature does n"])


# envelopes: the DSSE fields holding any JSON value, often strings; written by json.dumps in both of
# its escaping modes (lone surrogates only survive as \ud800 escapes)
envelope_values = documents | texts
envelopes = st.fixed_dictionaries({"payloadType": envelope_values, "payload": envelope_values,
                                   "signatures": st.lists(st.fixed_dictionaries({"keyid": envelope_values, "sig": envelope_values}),
                                                          max_size=2) | envelope_values},
                                  optional={"format": envelope_values, "extra": envelope_values})


@settings(PROPERTY, max_examples=30)  # the recursive documents are slow to draw; the string case is the next test
@given(envelopes, st.booleans())
def test_fast_envelope_parse_is_the_json_modules_or_nothing(env, ascii_only):
    try:
        raw = json.dumps(env, ensure_ascii=ascii_only).encode("utf-8", "surrogatepass")
    except ValueError:
        return
    fast = signing._fast_envelope(raw)
    if fast is not None:
        assert fast == signing._json(raw)  # (NaN never equal: json.dumps writes NaN, which neither takes)


@pytest.mark.parametrize("raw", [
    b'{"payloadType":"t","payload":"","signatures":[{"keyid":123456789012345678901234567890,"sig":""}]}',  # orjson: a float
    b'\xef\xbb\xbf{"payloadType":"t","payload":"","signatures":[{"keyid":"k","sig":""}]}',  # a BOM: json takes it
    b'{"payloadType":"\\ud800","payload":"","signatures":[{"keyid":"k","sig":""}]}',  # a lone surrogate
    b'{"payloadType":"t","payload":"","signatures":[{"keyid":"k","sig":""}],"signatures":[]}',  # a repeated key
    b'{"payloadType":"t","payload":"","signatures":[{"keyid":"k","sig":NaN}]}',
])
def test_fast_envelope_leaves_every_doubtful_case_to_the_json_module(raw):
    assert signing._fast_envelope(raw) is None


utf8_texts = st.text(st.characters(codec="utf-8"), max_size=40)


@PROPERTY
@given(utf8_texts, utf8_texts, utf8_texts, utf8_texts, st.booleans())
def test_fast_envelope_parse_answers_for_envelopes_of_strings(ptype, payload, keyid, sig, ascii_only):
    env = {"payloadType": ptype, "payload": payload, "signatures": [{"keyid": keyid, "sig": sig}]}
    raw = json.dumps(env, ensure_ascii=ascii_only).encode()
    assert signing._fast_envelope(raw) == signing._json(raw) == env

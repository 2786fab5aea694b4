"""Signed statements: DSSE envelopes over the exact bytes, and the skills they carry.

Everything the registry signs travels in a DSSE envelope (https://github.com/secure-systems-lab/dsse)::

    {"payloadType": "application/vnd.tooluse.skill+json",
     "payload": "<base64 of the exact payload bytes>",
     "signatures": [{"keyid": "ed25519:<hex>", "sig": "<base64 ed25519 signature>"}]}

The signature covers ``PAE(payloadType, payload)`` (DSSE's pre-authentication encoding), so the
type is signed too: a skill can never be replayed as an index or a receipt. The verifier checks
the bytes it received and never re-serialises them, so no canonical form is needed to verify.
A signer writes the payload with :func:`canonical` (sorted keys, no whitespace, ``null`` fields
kept), so the same document signed twice gives the same bytes. A skill's registry id is
``sha256:`` of the payload bytes: dropping a ``null`` field changes the bytes, hence the id, and
breaks the signature. (RFC 8785 was tried and not used: it writes ``1.0`` as ``1``, which changes
the core's content hash of a skill.)

The skill's own ``content_hash`` (the core's hash, nulls left out) is checked as well, but it is
not the registry's identity.
"""

from __future__ import annotations

import base64
import binascii
import gc
import hashlib
import json
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from functools import cached_property, lru_cache
from typing import TYPE_CHECKING, Any

from packaging.version import InvalidVersion, Version

try:  # a faster writer of the same canonical bytes (see _fast_content); without it, json.dumps
    import orjson as _orjson
except ImportError:  # pragma: no cover - orjson is a dependency
    _orjson = None

from .errors import RegistryError, VerificationError
from .identity import Identity, check_key_id, verify_signature
from .names import qualified_name, split_name
from .trust import Trust, as_trust

if TYPE_CHECKING:  # pydantic and the document models load where a skill is validated, not to open
    from tooluse.core.documents import Skill  # an envelope or check an index (`skills list` needs neither)

SKILL_TYPE = "application/vnd.tooluse.skill+json"
INDEX_TYPE = "application/vnd.tooluse.index+json"
RECEIPT_TYPE = "application/vnd.tooluse.receipt+json"
#: kept for readers of the old name: the envelope is DSSE now, see the module docstring
ENVELOPE_FORMAT = "dsse/1"
#: the largest envelope accepted from a file or a peer (bytes)
MAX_ENVELOPE_BYTES = 8 * 1024 * 1024
_ENVELOPE_KEYS = {"payloadType", "payload", "signatures"}


def canonical(obj: Any) -> bytes:
    """The bytes a signer writes: JSON with sorted keys, no whitespace, UTF-8, ``null`` kept, NaN
    refused. Python's float text is kept (``1.0`` stays ``1.0``, where RFC 8785 would write ``1``
    and so change the skill's content hash). Verifiers never recompute it: they check the
    signature over the bytes received."""
    try:
        return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode()
    except (TypeError, ValueError) as exc:
        raise RegistryError(f"cannot serialise: {exc}") from None


def pae(payload_type: str, payload: bytes) -> bytes:
    """DSSE's pre-authentication encoding ``DSSEv1 len(type) type len(payload) payload``."""
    t = payload_type.encode()
    return b"DSSEv1 %d %s %d %s" % (len(t), t, len(payload), payload)


def seal(payload_type: str, payload: bytes, identity: Identity) -> bytes:
    """The DSSE envelope bytes of ``payload`` signed by ``identity``."""
    sig = base64.b64encode(identity.sign(pae(payload_type, payload))).decode()
    env = {"payloadType": payload_type, "payload": base64.b64encode(payload).decode(),
           "signatures": [{"keyid": identity.key_id, "sig": sig}]}
    return json.dumps(env, sort_keys=True, separators=(",", ":")).encode()


@dataclass(frozen=True)
class Envelope:
    """An opened (not yet verified) DSSE envelope with exactly one signature."""

    payload_type: str
    payload: bytes
    keyid: str
    sig: bytes

    def signature_ok(self) -> bool:
        """True when ``sig`` is ``keyid``'s signature of PAE(type, payload)."""
        return verify_signature(self.keyid, self.sig, pae(self.payload_type, self.payload))

    def document(self, source: str) -> dict[str, Any]:
        """The payload parsed as a JSON object (NaN/Infinity refused)."""
        return _loads(self.payload, source)


def _reject_constant(name: str) -> float:
    raise ValueError(f"numbers must be finite, got {name}")


#: one decoder for every document (``json.loads`` with ``parse_constant`` builds a new one per call)
_DECODER = json.JSONDecoder(parse_constant=_reject_constant)


def _json(raw: bytes | str) -> Any:
    """``json.loads(raw, parse_constant=_reject_constant)``, step by step, with the shared decoder."""
    if isinstance(raw, str):
        if raw.startswith("\ufeff"):
            raise json.JSONDecodeError("Unexpected UTF-8 BOM (decode using utf-8-sig)", raw, 0)
        return _DECODER.decode(raw)
    return _DECODER.decode(bytes(raw).decode(json.detect_encoding(raw), "surrogatepass"))


def _loads(raw: bytes, source: str) -> dict[str, Any]:
    try:
        doc = _json(raw)
    except RecursionError:
        raise VerificationError("refused: not valid JSON (nested too deeply)", source=source) from None
    except (ValueError, UnicodeDecodeError) as exc:  # JSONDecodeError is a ValueError
        raise VerificationError(f"refused: not valid JSON ({exc})", source=source) from None
    if not isinstance(doc, dict):
        raise VerificationError(f"refused: expected a JSON object, got {type(doc).__name__}", source=source)
    return doc


def _fast_envelope(raw: bytes) -> dict[str, Any] | None:
    """``raw`` parsed by orjson (twice as fast) if it is a DSSE envelope of strings with one
    signature; None for anything else, which :func:`_loads` then parses and refuses with its own
    reason. For such a document both parsers give the same dict: orjson parses only valid UTF-8
    JSON and refuses NaN, lone surrogates and deep nesting (where ``json`` would differ); the
    one difference left, an integer beyond 64 bits read as a float, cannot occur among strings."""
    if _orjson is None:
        return None
    try:
        env = _orjson.loads(raw)
    except _orjson.JSONDecodeError:
        return None
    if type(env) is not dict or env.keys() != _ENVELOPE_KEYS:
        return None
    sigs = env["signatures"]
    if (type(env["payloadType"]) is not str or type(env["payload"]) is not str or type(sigs) is not list or len(sigs) != 1
            or type(sigs[0]) is not dict or sigs[0].keys() != {"keyid", "sig"} or type(sigs[0]["keyid"]) is not str
            or type(sigs[0]["sig"]) is not str):
        return None
    return env


def open_envelope(data: bytes | str, source: str = "<data>", max_bytes: int = MAX_ENVELOPE_BYTES) -> Envelope:
    """Parse a DSSE envelope (size, JSON, fields, one well-formed signature); signature not checked."""
    raw = data.encode() if isinstance(data, str) else bytes(data)
    if len(raw) > max_bytes:
        raise VerificationError(f"refused: document too large ({len(raw)} bytes, at most {max_bytes})", source=source)
    env = _fast_envelope(raw)
    if env is None:
        env = _loads(raw, source)
    if env.get("format") == "tooluse.skill/1":
        raise VerificationError("refused: an unsigned skill; sign and store your own skills with `tooluse skills push`", source=source)
    if env.get("format") == "tooluse.signed-skill/1":
        raise VerificationError("refused: a tooluse.signed-skill/1 envelope (before DSSE); its author must re-sign it with `tooluse skills push`", source=source)
    if set(env) != _ENVELOPE_KEYS:
        raise VerificationError(f"refused: a DSSE envelope has the fields {sorted(_ENVELOPE_KEYS)}, got {sorted(env)[:8]}", source=source)
    ptype, payload, sigs = env["payloadType"], env["payload"], env["signatures"]
    if not isinstance(ptype, str) or not isinstance(payload, str):
        raise VerificationError("refused: payloadType and payload must be strings", source=source)
    if not isinstance(sigs, list) or len(sigs) != 1 or not isinstance(sigs[0], dict) or set(sigs[0]) != {"keyid", "sig"}:
        raise VerificationError("refused: expected exactly one signature {keyid, sig}", source=source)
    keyid, sig = sigs[0]["keyid"], sigs[0]["sig"]
    try:
        check_key_id(keyid)
    except RegistryError:
        raise VerificationError(f"refused: malformed key id {str(keyid)[:80]!r}", source=source) from None
    try:
        body = base64.b64decode(payload, validate=True)
        sig_bytes = base64.b64decode(sig, validate=True) if isinstance(sig, str) else b""
    except (binascii.Error, ValueError):
        raise VerificationError("refused: payload or signature is not valid base64", source=source) from None
    if len(sig_bytes) != 64:
        raise VerificationError(f"refused: an ed25519 signature has 64 bytes, got {len(sig_bytes)}", source=source)
    return Envelope(ptype, body, keyid, sig_bytes)


@lru_cache(maxsize=4096)
def _version(version: str) -> Version:
    return Version(version)  # (immutable; a sync parses the same few versions a thousand times)


def parse_version(version: str) -> Version:
    """The PEP 440 version (``packaging``); :class:`VerificationError` if it is not one."""
    try:
        return _version(version)
    except (InvalidVersion, TypeError):
        raise VerificationError(f"refused: version {str(version)[:64]!r} is not a PEP 440 version (e.g. 1.2.0, 2.0.0rc1)") from None


@dataclass(frozen=True)
class SignedSkill:
    """A verified (or freshly signed) skill: its registry id and the exact envelope bytes."""

    id: str
    name: str
    version: str
    author: str
    envelope: bytes = field(repr=False)
    raw_dict: dict[str, Any] | None = field(default=None, repr=False, compare=False)
    payload: bytes = field(default=b"", repr=False, compare=False)

    @cached_property
    def raw(self) -> dict[str, Any]:
        """The signed skill document as a dict (parsed from the payload on first use)."""
        return self.raw_dict if self.raw_dict is not None else json.loads(self.payload)

    @property
    def namespace(self) -> str:
        """The owner namespace of the name (``default`` for a plain name)."""
        return split_name(self.name)[0]

    @property
    def qualified(self) -> str:
        """``namespace/name``."""
        return qualified_name(self.name)

    def skill(self) -> Skill:
        """The skill document as a model (validated again)."""
        from tooluse.core.documents import Skill

        return Skill.model_validate(self.raw)


@contextmanager
def paused_gc() -> Iterator[None]:
    """Python's cyclic garbage collector off for the block (on again after, if it was on).

    Validating a batch of skills allocates tens of thousands of container objects (about 17
    models per skill, their lists and dicts), which triggers collections that traverse the whole
    heap again and again: measured, they took more than half of the validation's time. Reference
    counting still frees everything without cycles at once; cycles wait for the next collection.
    Callers keep the block to one bounded batch."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def skill_id(payload: bytes) -> str:
    """The registry id of a skill: ``sha256:`` of its signed payload bytes."""
    return "sha256:" + hashlib.sha256(payload).hexdigest()


def sign_skill(skill: Skill, identity: Identity) -> SignedSkill:
    """Hash ``skill`` (its ``content_hash`` is recomputed), write it as RFC 8785 bytes and sign them."""
    hashed = skill.with_hash()
    split_name(hashed.name)  # a name the registry cannot own is refused before signing
    parse_version(hashed.version)
    raw = hashed.model_dump(mode="json")
    payload = canonical(raw)
    return SignedSkill(skill_id(payload), hashed.name, hashed.version, identity.key_id, seal(SKILL_TYPE, payload, identity), raw, payload)


def verify_envelope(data: bytes | str, trusted: Trust | Any, source: str = "<data>", max_bytes: int = MAX_ENVELOPE_BYTES) -> SignedSkill:
    """Check a signed skill: envelope, type, JSON, schema, name and version, content hash, the
    author trusted for this name, signature. Returns the :class:`SignedSkill` or raises
    :class:`VerificationError` with a one-line reason."""
    return verify_skill(open_envelope(data, source, max_bytes), data, as_trust(trusted), source)


def verify_skill(env: Envelope, data: bytes | str, trust: Trust, source: str = "<data>",
                 covered: "dict[str, tuple[str, str, str]] | None" = None, skill: Skill | None = None,
                 sid: str | None = None) -> SignedSkill:
    """:func:`checked_but_signature`, then the envelope's signature (see there)."""
    signed = checked_but_signature(env, data, trust, source, covered, skill, sid)
    if not env.signature_ok():
        raise signature_refusal(signed, source)
    return signed


def checked_but_signature(env: Envelope, data: bytes | str, trust: Trust, source: str = "<data>",
                          covered: "dict[str, tuple[str, str, str]] | None" = None, skill: Skill | None = None,
                          sid: str | None = None, doc: dict[str, Any] | None = None) -> SignedSkill:
    """Every check of :func:`verify_envelope` on an opened envelope but the signature, which the
    caller must check (:func:`verify_skill` does; a sync's batch has it checked by
    :mod:`.verifier` meanwhile, or in-process). ``covered`` maps ids to (author, name, version)
    as listed by verified namespace indexes (TUF's snapshot idea): a payload whose id is listed there
    by its signer must also have the listed name and version. Its own signature is checked all the
    same: the envelope is stored and served as it came, and a relay that swapped in a garbage
    signature would otherwise leave a copy nobody can verify from this node (a stored version that
    can never be replaced by the good one). ``sid``: :func:`skill_id` of ``env.payload``, and ``doc``:
    :func:`payload_dict` of it, if the caller has them. The payload is parsed once: its dict is
    validated (in Python mode, as :meth:`SignedSkill.skill` does at use) and hashed."""
    from pydantic import ValidationError

    from tooluse.core.documents import Skill

    sid = sid or skill_id(env.payload)
    entry = covered.get(sid) if covered else None
    by_index = entry is not None and entry[0] == env.keyid
    if env.payload_type != SKILL_TYPE:
        raise VerificationError(f"refused: expected payloadType {SKILL_TYPE!r}, got {env.payload_type[:80]!r}", source=source)
    if doc is None:
        doc = payload_dict(env.payload, source)
    try:
        if skill is None:  # (``skill``: already validated from this ``doc`` by the caller)
            skill = Skill.model_validate(doc)
    except ValidationError as exc:
        err = exc.errors()[0]
        where = ".".join(str(x) for x in err["loc"]) or "document"
        raise VerificationError(f"refused: schema violation: {where}: {err['msg']}", source=source) from None
    what = f"{skill.name}@{skill.version}"
    try:
        split_name(skill.name)
    except RegistryError as exc:
        raise VerificationError(f"refused: {exc.message}", source=source) from None
    parse_version(skill.version)
    if by_index and (entry[1], entry[2]) != (skill.name, skill.version):
        raise VerificationError(f"refused: the index lists {sid[:19]}... as {entry[1]}@{entry[2]}, not {what}", source=source)
    _check_content_hash(doc, skill, source, what)
    if not trust.known(env.keyid):
        raise VerificationError(f"refused: signed by an unknown key {env.keyid[:24]}...; trust it with `tooluse registry trust KEYFILE --names 'NS/*'`", source=source, skill=what)
    if not trust.allows(env.keyid, skill.name):
        raise VerificationError(
            f"refused: key {env.keyid[:24]}... may not publish {qualified_name(skill.name)} (trusted for {', '.join(trust.patterns(env.keyid)) or 'nothing'})",
            source=source, skill=what,
        )
    envelope = data.encode() if isinstance(data, str) else bytes(data)
    return SignedSkill(sid, skill.name, skill.version, env.keyid, envelope, payload=env.payload)


def check_batch(items: list[tuple[str, Envelope, str]], trust: Trust,
                covered: "dict[str, tuple[str, str, str]] | None" = None) -> list[tuple[str, str] | str]:
    """Every check of :func:`verify_envelope`, signature included, on many opened skill envelopes
    ``(source, envelope, id)``: first :func:`checked_but_signature` one skill after the other (its
    parsed payload still in the cache for its schema and its hash: measured faster than one
    pydantic call for the batch), then the signatures of those that passed, in one loop
    (measured faster than interleaved). Per item, in order, ``(name, version)`` if it passed or
    the one-line refusal. The same function runs in a sync's process and in its check workers
    (:mod:`.verifier`)."""
    with paused_gc():  # one bounded batch: see paused_gc
        out: list[Any] = []
        for source, env, sid in items:
            try:
                out.append(checked_but_signature(env, b"", trust, source, covered, None, sid))
            except VerificationError as exc:
                out.append(str(exc))
        for i, (source, env, _) in enumerate(items):
            signed = out[i]
            if type(signed) is not str:
                out[i] = (signed.name, signed.version) if env.signature_ok() else str(signature_refusal(signed, source))
        return out


def signature_refusal(signed: SignedSkill, source: str = "<data>") -> VerificationError:
    """The refusal of a skill whose envelope signature does not verify."""
    return VerificationError("refused: the signature does not verify", source=source, skill=f"{signed.name}@{signed.version}")


def payload_dict(payload: bytes, source: str = "<data>") -> dict[str, Any]:
    """The payload as a dict, for its schema and its content hash: parsed by pydantic's JSON
    parser (its numbers and strings are those ``json.loads`` gives, at a third of the time; NaN
    and Infinity refused)."""
    from pydantic_core import from_json

    try:
        doc = from_json(payload, allow_inf_nan=False)
    except ValueError as exc:
        raise VerificationError(f"refused: not valid JSON ({exc})", source=source) from None
    if not isinstance(doc, dict):
        raise VerificationError(f"refused: expected a JSON object, got {type(doc).__name__}", source=source)
    return doc


class _Unsure(Exception):
    """Raised inside :func:`_plain` where orjson's text could differ from ``json.dumps``'s."""


def _plain(obj: Any) -> Any:
    """``obj`` with every None-valued key of every nested object removed (lists keep their Nones,
    as ``canonical_json``); :class:`_Unsure` at a float that is not 0 and not in
    [1e-4, 1e16) in magnitude. Python writes those with an exponent (``1e-05``, ``1e+16``),
    orjson otherwise (``0.00001``, ``1e16``); NaN and infinity (which orjson would write as
    ``null``, where json.dumps refuses) fail the test as well. Containers are tested by exact
    type: parsed JSON has no subclasses. A container with nothing to remove is returned itself,
    not copied (a sync's skills have a few nulls in thousands of numbers: 21 against 36 us each)."""
    t = type(obj)
    if t is dict:
        out = None
        for k, v in obj.items():
            tv = type(v)
            if tv is float:
                if not (1e-4 <= abs(v) < 1e16 or v == 0.0):
                    raise _Unsure
            elif tv is dict or tv is list:
                w = _plain(v)
                if w is not v:
                    if out is None:
                        out = dict(obj)
                    out[k] = w
            elif v is None:
                if out is None:
                    out = dict(obj)
                del out[k]
        return obj if out is None else out
    if t is list:
        out = None
        for i, v in enumerate(obj):
            tv = type(v)
            if tv is float:
                if not (1e-4 <= abs(v) < 1e16 or v == 0.0):
                    raise _Unsure
            elif tv is dict or tv is list:
                w = _plain(v)
                if w is not v:
                    if out is None:
                        out = list(obj)
                    out[i] = w
        return obj if out is None else out
    if t is float and not (1e-4 <= abs(obj) < 1e16 or obj == 0.0):
        raise _Unsure
    return obj



def _fast_content(raw: dict[str, Any]) -> bytes | None:
    """``canonical_json(raw, exclude={"content_hash"})`` written by orjson (5-10x faster: Python's
    float ``repr`` is most of json.dumps's cost), or None where the two could differ: orjson
    missing or refusing (an integer beyond 64 bits, a lone surrogate, a key that is not a
    string, nesting deeper than 255) or a float :func:`_plain` is unsure of. For the rest the
    bytes are the same: both write the shortest digits that round-trip, keys sorted by code
    point, the same characters escaped (tests/test_registry_canonical.py compares the two over
    random documents, and over floats of every magnitude). Meant for parsed JSON (dict, list,
    str, int, float, bool, None)."""
    if _orjson is None or type(raw) is not dict:
        return None
    try:
        return _orjson.dumps(_plain({k: v for k, v in raw.items() if k != "content_hash"}), option=_orjson.OPT_SORT_KEYS)
    except (_Unsure, TypeError, RecursionError):  # orjson.JSONEncodeError is a TypeError
        return None


def content_bytes(raw: dict[str, Any]) -> bytes:
    """The bytes a skill's ``content_hash`` is the sha256 of: ``canonical_json(raw,
    exclude={"content_hash"})`` (sorted keys, no whitespace, nulls left out), by
    :func:`_fast_content` where it can be shown to give the same bytes, else by the core itself."""
    from tooluse.core.documents import canonical_json

    fast = _fast_content(raw)
    return fast if fast is not None else canonical_json(raw, exclude={"content_hash"})


def _check_content_hash(raw: dict[str, Any], skill: Skill, source: str, what: str) -> None:
    try:
        actual = "sha256:" + hashlib.sha256(content_bytes(raw)).hexdigest()
    except (ValueError, TypeError) as exc:
        raise VerificationError(f"refused: cannot canonicalise the skill ({exc})", source=source) from None
    if skill.content_hash is None:
        raise VerificationError("refused: the skill carries no content hash", source=source)
    if skill.content_hash != actual:
        raise VerificationError(f"refused: wrong content hash (says {skill.content_hash[:19]}..., content is {actual[:19]}...)", source=source, skill=what)

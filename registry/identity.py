"""Identity and trust: the installation's ed25519 key pair and the public keys it trusts.

A public key is written ``ed25519:<64 hex digits>`` (the raw 32-byte key). The private key is a
PKCS#8 PEM file created on first use with mode 0600 in a 0700 folder; it is never overwritten.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

from cryptography.hazmat.primitives import serialization
from cryptography.hazmat.primitives.asymmetric.ed25519 import Ed25519PrivateKey, Ed25519PublicKey

from .errors import RegistryError
from .home import key_path

KEY_PREFIX = "ed25519:"
_KEY_RE = re.compile(r"ed25519:([0-9a-f]{64})")
#: the largest key file `registry trust` reads
MAX_KEY_FILE_BYTES = 64 * 1024


def key_id_from_public(public: Ed25519PublicKey) -> str:
    """``ed25519:<hex>`` of a public key."""
    raw = public.public_bytes(serialization.Encoding.Raw, serialization.PublicFormat.Raw)
    return KEY_PREFIX + raw.hex()


def check_key_id(key: str) -> str:
    """Return ``key`` if it is ``ed25519:`` and 64 lowercase hex digits; :class:`RegistryError` otherwise."""
    if not isinstance(key, str) or _KEY_RE.fullmatch(key) is None:
        raise RegistryError(f"expected a public key 'ed25519:<64 hex digits>', got {str(key)[:80]!r}")
    return key


_VERIFY: dict[str, object] = {}


def _verify_key(key: str):
    """``key``'s libsodium verify key (:class:`nacl.signing.VerifyKey`), made once per process (a
    sync checks 1,000 signatures of a few keys)."""
    vk = _VERIFY.get(key)
    if vk is None:
        from nacl.signing import VerifyKey

        vk = VerifyKey(bytes.fromhex(check_key_id(key)[len(KEY_PREFIX):]))
        if len(_VERIFY) < 4096:
            _VERIFY[key] = vk
    return vk


def verify_signature(key: str, signature: bytes, data: bytes) -> bool:
    """True when ``signature`` is ``key``'s ed25519 signature of ``data``.

    Checked by libsodium (PyNaCl's ``VerifyKey``), not by ``cryptography`` (OpenSSL), which signs and
    stores the keys: on this machine it verifies in 69 us against OpenSSL's 122 us, the largest single
    cost of a sync (docs/registry.md, "Speed"). libsodium is the stricter of the two (it also refuses
    small-order public keys and R points and a non-canonical S, where OpenSSL refuses only the
    last), so every signature OpenSSL's signer makes verifies here, and a crafted one that OpenSSL
    would take may be refused; every node runs the same check (PyNaCl is a dependency, with no
    fallback), so no two nodes disagree on a signature."""
    from nacl.exceptions import BadSignatureError

    if type(signature) is not bytes or len(signature) != 64:
        return False
    try:
        _verify_key(key).verify(data, signature)
    except (BadSignatureError, ValueError, RegistryError):  # (PyNaCl's ValueError is one)
        return False
    return True


class Identity:
    """This installation's signing key (see :func:`load_identity`)."""

    def __init__(self, private: Ed25519PrivateKey, path: Path | None = None) -> None:
        self._private = private
        self.path = path
        self.key_id = key_id_from_public(private.public_key())

    def sign(self, data: bytes) -> bytes:
        """The 64-byte ed25519 signature of ``data``."""
        return self._private.sign(data)

    def public_text(self) -> str:
        """The one-line public key, as ``registry keys --public`` prints it."""
        return self.key_id


#: environment variable holding the passphrase of an encrypted private key
ENV_PASSPHRASE = "TOOLUSE_KEY_PASSPHRASE"


def _passphrase(passphrase: str | bytes | None) -> bytes | None:
    if passphrase is None:
        passphrase = os.environ.get(ENV_PASSPHRASE) or None
    if isinstance(passphrase, str):
        passphrase = passphrase.encode()
    return passphrase or None


def _pem(private: Ed25519PrivateKey, passphrase: bytes | None) -> bytes:
    enc = serialization.BestAvailableEncryption(passphrase) if passphrase else serialization.NoEncryption()
    return private.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, enc)


def write_key_file(path: Path, data: bytes) -> bool:
    """Write ``data`` to ``path`` atomically if ``path`` does not exist: a temporary file in the same
    folder (0600, fsynced), then ``os.link`` into place, which fails if another process got there
    first. True if this call created it, False if the file was already there (left untouched)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), 0o600)
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        try:
            os.link(tmp, path)
        except FileExistsError:
            return False
        dfd = os.open(path.parent, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
        return True
    finally:
        os.unlink(tmp)


def load_identity(home: str | os.PathLike[str] | None = None, passphrase: str | bytes | None = None) -> Identity:
    """Load this installation's key pair, creating it on first use (atomically, mode 0600; see
    :func:`write_key_file`), encrypted with ``passphrase`` (else ``$TOOLUSE_KEY_PASSPHRASE``) if one is
    given. Concurrent first uses all end with the same key. An empty key file (left by an older
    version killed while creating it: it holds no secret) is moved aside and a new key made."""
    path = key_path(home)
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    secret = _passphrase(passphrase)
    try:
        if path.lstat().st_size == 0 and path.is_file() and not path.is_symlink():
            os.replace(path, path.with_name(f"{path.name}.empty-{os.getpid()}"))
    except FileNotFoundError:
        pass
    if not path.exists():
        write_key_file(path, _pem(Ed25519PrivateKey.generate(), secret))
    if path.is_symlink():
        raise RegistryError("the private key file is a symbolic link; refusing to use it", file=str(path))
    data = path.read_bytes()
    encrypted = b"ENCRYPTED" in data
    if encrypted and secret is None:
        raise RegistryError(f"the private key is encrypted: set {ENV_PASSPHRASE}", file=str(path))
    try:
        private = serialization.load_pem_private_key(data, password=secret if encrypted else None)
    except (OSError, ValueError, TypeError) as exc:
        reason = "wrong passphrase" if encrypted else str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise RegistryError(f"cannot load the private key: {reason}", file=str(path)) from None
    if not isinstance(private, Ed25519PrivateKey):
        raise RegistryError("the private key is not an ed25519 key", file=str(path))
    if path.stat().st_mode & 0o077:
        os.chmod(path, 0o600)
    return Identity(private, path)


def encrypt_identity(home: str | os.PathLike[str] | None, passphrase: str | bytes, old: str | bytes | None = None) -> Path:
    """Re-write the private key encrypted with ``passphrase`` (same key; atomic replace)."""
    ident = load_identity(home, old)
    path = key_path(home)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            os.fchmod(f.fileno(), 0o600)
            f.write(_pem(ident._private, _passphrase(passphrase)))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        os.unlink(tmp)
        raise
    return path


def parse_public_key(text: str | bytes, source: str = "<key>") -> str:
    """The key id in a key file: an ``ed25519:<hex>`` line (as ``registry keys --public`` prints)
    or a PEM ed25519 public key; :class:`RegistryError` otherwise."""
    raw = text.encode() if isinstance(text, str) else text
    if len(raw) > MAX_KEY_FILE_BYTES:
        raise RegistryError(f"key file too large: {len(raw)} bytes", file=source)
    if b"-----BEGIN PUBLIC KEY-----" in raw:
        try:
            public = serialization.load_pem_public_key(raw)
        except (ValueError, TypeError) as exc:
            raise RegistryError(f"not a valid PEM public key: {exc}", file=source) from None
        if not isinstance(public, Ed25519PublicKey):
            raise RegistryError("the PEM public key is not an ed25519 key", file=source)
        return key_id_from_public(public)
    try:
        decoded = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise RegistryError("key file is not UTF-8 text", file=source) from None
    for line in decoded.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        token = line.split()[0]
        if _KEY_RE.fullmatch(token):
            return token
        raise RegistryError(f"expected 'ed25519:<64 hex digits>', found {token[:80]!r}", file=source)
    raise RegistryError("no public key found in the file", file=source)

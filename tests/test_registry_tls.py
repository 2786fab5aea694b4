"""TLS and user/password authentication on the listening node (see docs/registry.md)."""

from __future__ import annotations

import datetime as dt
import ipaddress
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

from tooluse.registry import client
from tooluse.registry.errors import PeerUnavailable, RegistryError
from tooluse.registry.identity import load_identity
from tooluse.registry.network import NetworkConfig, free_port, open_session
from tooluse.registry.node import RegistryNode
from tooluse.registry.samples import make_skill
from tooluse.registry.signing import sign_skill
from tooluse.registry.store import Store


def _write_pem(path: Path, data: bytes) -> str:
    path.write_bytes(data)
    path.chmod(0o600)
    return str(path)


def make_test_pki(folder: Path) -> dict[str, str]:
    """A CA and a server certificate for 127.0.0.1/localhost (PEM files), made with cryptography."""
    now = dt.datetime.now(dt.timezone.utc)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "tooluse test CA")])
    ca = (
        x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name).public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number()).not_valid_before(now - dt.timedelta(minutes=5))
        .not_valid_after(now + dt.timedelta(days=1))
        .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
        .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True, content_commitment=False,
                                     key_encipherment=False, data_encipherment=False, key_agreement=False,
                                     encipher_only=False, decipher_only=False), critical=True)
        .sign(ca_key, hashes.SHA256())
    )
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (
        x509.CertificateBuilder().subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "localhost")]))
        .issuer_name(ca_name).public_key(key.public_key()).serial_number(x509.random_serial_number())
        .not_valid_before(now - dt.timedelta(minutes=5)).not_valid_after(now + dt.timedelta(days=1))
        .add_extension(x509.SubjectAlternativeName([x509.DNSName("localhost"), x509.IPAddress(ipaddress.ip_address("127.0.0.1"))]), critical=False)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .sign(ca_key, hashes.SHA256())
    )
    pem = serialization.Encoding.PEM
    return {
        "ca": _write_pem(folder / "ca.pem", ca.public_bytes(pem)),
        "cert": _write_pem(folder / "node.pem", cert.public_bytes(pem)),
        "key": _write_pem(folder / "node.key", key.private_bytes(pem, serialization.PrivateFormat.PKCS8, serialization.NoEncryption())),
    }


@pytest.fixture(scope="module")
def secure_node(tmp_path_factory):
    """A node on tls/127.0.0.1:PORT with a certificate and a user/password dictionary."""
    folder = tmp_path_factory.mktemp("tls")
    pki = make_test_pki(folder)
    users = folder / "users.txt"
    users.write_text("alice:correct-horse\n")
    users.chmod(0o600)
    home = folder / "node"
    ident = load_identity(home)
    store = Store(home)
    store.add(sign_skill(make_skill("push", "1.0.0"), ident))
    port = free_port()
    net = NetworkConfig(listen=[f"tls/127.0.0.1:{port}"], tls_certificate=pki["cert"], tls_private_key=pki["key"],
                        auth_dictionary=str(users))
    node = RegistryNode(store, ident, net).start()
    yield port, pki, ident
    node.close()
    store.close()


def _try_pull(tmp_path: Path, net: NetworkConfig, author, wait: float = 3.0) -> tuple[Store, object]:
    store = Store(tmp_path / "puller")
    store.trust(author.key_id)
    session = open_session(net)
    try:
        return store, client.pull(session, store, {author.key_id}, "default", "push", wait=wait, timeout=2.0)
    finally:
        session.close()


def test_tls_with_password_pulls(secure_node, tmp_path):
    port, pki, author = secure_node
    net = NetworkConfig(listen=["tcp/127.0.0.1:0"], connect=[f"tls/127.0.0.1:{port}"], tls_root_ca=pki["ca"],
                        user="alice", password="correct-horse")
    store, r = _try_pull(tmp_path, net, author)
    assert r.added and store.get("push").id == r.skill.id


@pytest.mark.parametrize(
    "overrides",
    [
        {"password": "wrong"},  # wrong password
        {"user": None, "password": None},  # no credentials
        {"tls_root_ca": None},  # cannot verify the node's certificate
        {"connect": "tcp"},  # plain TCP to the TLS port
    ],
    ids=["wrong-password", "no-credentials", "unknown-ca", "plain-tcp"],
)
def test_refused_without_the_right_credentials(secure_node, tmp_path, overrides):
    port, pki, author = secure_node
    kw = dict(listen=["tcp/127.0.0.1:0"], connect=[f"tls/127.0.0.1:{port}"], tls_root_ca=pki["ca"],
              user="alice", password="correct-horse")
    kw.update(overrides)
    if kw["connect"] == "tcp":
        kw["connect"] = [f"tcp/127.0.0.1:{port}"]
    with pytest.raises(PeerUnavailable):
        _try_pull(tmp_path, NetworkConfig(**kw), author, wait=1.0)
    assert Store(tmp_path / "puller").count() == 0


def test_config_errors_are_one_line(tmp_path):
    with pytest.raises(RegistryError, match="file not found"):
        NetworkConfig(tls_root_ca=str(tmp_path / "nope.pem")).zenoh()
    with pytest.raises(RegistryError, match="both a user and a password"):
        NetworkConfig(user="alice").zenoh()
    with pytest.raises(RegistryError, match=r"^--listen: expected a Zenoh locator .* got 'nonsense'$"):
        NetworkConfig(listen=["nonsense"]).zenoh()  # refused before Zenoh sees it, naming the option
    with pytest.raises(RegistryError, match="^invalid network configuration: error parsing number$"):
        NetworkConfig(max_message_size="x").zenoh()  # Zenoh's own refusal, without its Rust wrapping

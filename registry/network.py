"""Zenoh configuration and key expressions of the registry.

Key expressions (``NS`` is the namespace, default ``default``):

- ``tooluse/NS/skills/<name>/<version>``: a skill; nodes announce new skills here (put) and answer
  queries on ``tooluse/NS/skills/**`` from their store. Names are percent-encoded into one chunk
  (``/`` and space become ``%2F`` and ``%20``).
- ``tooluse/NS/skills/%index/<owner>/<author hex>``: the signed index of an owner namespace by
  one key (:mod:`.index`).
- ``tooluse/NS/skills/%receipt/<zid>``: a node's signed receipt for one sync or push (:mod:`.receipts`).
- ``tooluse/NS/nodes/<zid>/<key hex>``: a node's liveliness token, naming the key its receipts are signed with.

``NS`` here is the network partition (``--namespace``); the owner namespace of a skill is the
first part of its name (:mod:`.names`).
"""

from __future__ import annotations

import json
import re
import socket
from urllib.parse import quote, unquote
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import RegistryError

if TYPE_CHECKING:  # imported on first use (NetworkConfig.zenoh, open_session): local commands never load zenoh
    import zenoh

DEFAULT_NAMESPACE = "default"
_NS_RE = re.compile(r"[A-Za-z0-9_\-]{1,64}")
INDEX_CHUNK = "%index"
RECEIPT_CHUNK = "%receipt"
#: Zenoh's largest message (``transport/link/rx/max_message_size``): one envelope plus headroom
#: for a sync query's list of held ids; Zenoh drops a larger message while it is still arriving
MAX_MESSAGE_BYTES = 8 * 1024 * 1024 + 2 * 1024 * 1024


def check_namespace(ns: str) -> str:
    """Return ``ns`` if it is 1-64 letters, digits, ``_`` or ``-``; :class:`RegistryError` otherwise."""
    if not isinstance(ns, str) or _NS_RE.fullmatch(ns) is None:
        raise RegistryError(f"a namespace is 1-64 letters, digits, '_' or '-', got {str(ns)[:80]!r}")
    return ns


def encode_chunk(text: str) -> str:
    """Percent-encode ``text`` (UTF-8, :func:`urllib.parse.quote`) into one key-expression chunk:
    ``/``, ``*``, ``$``, ``?``, ``#``, ``%`` and spaces are escaped."""
    return quote(text, safe="+")


def decode_chunk(chunk: str) -> str:
    """Inverse of :func:`encode_chunk`."""
    return unquote(chunk)


def skills_prefix(ns: str) -> str:
    """``tooluse/NS/skills``."""
    return f"tooluse/{check_namespace(ns)}/skills"


def skill_key(ns: str, name: str, version: str) -> str:
    """``tooluse/NS/skills/<name>/<version>`` with the name percent-encoded."""
    return f"{skills_prefix(ns)}/{encode_chunk(name)}/{encode_chunk(version)}"


def index_key(ns: str, owner: str = "*", author: str = "*") -> str:
    """``tooluse/NS/skills/%index/<owner namespace>/<author hex>``: a namespace index."""
    if author != "*":
        author = author.split(":", 1)[-1]
    return f"{skills_prefix(ns)}/{INDEX_CHUNK}/{encode_chunk(owner) if owner != '*' else '*'}/{author}"


def receipt_key(ns: str, zid: str = "*") -> str:
    """``tooluse/NS/skills/%receipt/<zid>``: a node's signed receipt for one request."""
    return f"{skills_prefix(ns)}/{RECEIPT_CHUNK}/{zid}"


def node_key(ns: str, zid: str = "*", key: str | None = None) -> str:
    """``tooluse/NS/nodes/<zid>/<key hex>``: a node's liveliness token (``**`` below nodes for all)."""
    if zid == "*":
        return f"tooluse/{check_namespace(ns)}/nodes/**"
    return f"tooluse/{check_namespace(ns)}/nodes/{zid}/{(key or '').split(':', 1)[-1]}"


def parse_node_key(key: str) -> tuple[str, str] | None:
    """``(zid, ed25519:<hex>)`` of a liveliness key, or None if it is not one."""
    parts = str(key).split("/")
    if len(parts) != 5 or parts[2] != "nodes" or len(parts[4]) != 64:
        return None
    return parts[3], "ed25519:" + parts[4]


def free_port(host: str = "127.0.0.1") -> int:
    """A TCP port free on ``host`` right now (for tests and demos)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


#: a Zenoh locator as the CLI takes it: ``<protocol>/<address>[?<metadata>][#<config>]``
_LOCATOR = re.compile(r"^[a-z][a-z0-9-]*/[^\s/?#][^\s]*$")


def _zenoh_reason(exc: BaseException) -> str:
    """Zenoh's own message of ``exc`` without the Rust debug wrapping (``Json5Err(Message { msg: ...``)
    and the source location, on one line."""
    text = " ".join(str(exc).split())
    m = re.search(r'msg: "(.*?)"(?:, location|\s*\})', text)
    text = m.group(1) if m else text
    return re.sub(r"\s+at /\S+\.rs:\d+\.?", "", text).strip()[:300]


@dataclass
class NetworkConfig:
    """How a registry session joins the network.

    ``listen``/``connect`` are Zenoh locators (``tcp/127.0.0.1:7447``, ``tls/host:7447``).
    TLS: a listening node gives ``tls_certificate`` and ``tls_private_key`` (PEM files); a
    connecting one gives ``tls_root_ca`` to verify the node's certificate. User/password: the
    listening node gives ``auth_dictionary`` (a file of ``user:password`` lines); a connecting one
    gives ``user`` and ``password``. ``zenoh_config`` is a Zenoh JSON5 file applied first.
    """

    listen: list[str] = field(default_factory=list)
    connect: list[str] = field(default_factory=list)
    namespace: str = DEFAULT_NAMESPACE
    mode: str = "peer"
    multicast: bool = False
    tls_root_ca: str | None = None
    tls_certificate: str | None = None
    tls_private_key: str | None = None
    user: str | None = None
    password: str | None = None
    auth_dictionary: str | None = None
    zenoh_config: str | None = None
    max_message_size: int = MAX_MESSAGE_BYTES

    def zenoh(self) -> zenoh.Config:
        """The :class:`zenoh.Config` of this configuration; :class:`RegistryError` if invalid."""
        import zenoh

        check_namespace(self.namespace)
        if self.mode not in ("peer", "client", "router"):
            raise RegistryError(f"mode is peer, client or router, got {self.mode!r}")
        for path in (self.tls_root_ca, self.tls_certificate, self.tls_private_key, self.auth_dictionary, self.zenoh_config):
            if path is not None and not Path(path).is_file():
                raise RegistryError("file not found", file=path)
        if (self.user is None) != (self.password is None):
            raise RegistryError("give both a user and a password, or neither")
        for option, endpoints in (("--listen", self.listen), ("--connect", self.connect)):
            for ep in endpoints:
                if not isinstance(ep, str) or not _LOCATOR.match(ep):
                    raise RegistryError(f"{option}: expected a Zenoh locator <protocol>/<address> such as "
                                        f"tcp/127.0.0.1:7447, got {ep!r}")
        try:
            cfg = zenoh.Config.from_file(self.zenoh_config) if self.zenoh_config else zenoh.Config()
            settings: dict[str, object] = {
                "mode": self.mode,
                "scouting/multicast/enabled": self.multicast,
                "listen/endpoints": list(self.listen),
                "connect/endpoints": list(self.connect),
                "transport/link/tls/root_ca_certificate": self.tls_root_ca,
                "transport/link/tls/listen_certificate": self.tls_certificate,
                "transport/link/tls/listen_private_key": self.tls_private_key,
                "transport/auth/usrpwd/user": self.user,
                "transport/auth/usrpwd/password": self.password,
                "transport/auth/usrpwd/dictionary_file": self.auth_dictionary,
                "transport/link/rx/max_message_size": self.max_message_size,
                # shared memory would hand a local peer's buffers over outside the message limit
                "transport/shared_memory/enabled": False,
            }
            for key, value in settings.items():
                if value is None or (key.endswith("endpoints") and not value and self.zenoh_config):
                    continue
                cfg.insert_json5(key, json.dumps(value))
        except (zenoh.ZError, ValueError, TypeError) as exc:
            raise RegistryError(f"invalid network configuration: {_zenoh_reason(exc)}") from None
        return cfg


def open_session(net: NetworkConfig) -> zenoh.Session:
    """Open a Zenoh session for ``net``; :class:`RegistryError` with a one-line reason on failure."""
    import zenoh

    cfg = net.zenoh()
    try:
        return zenoh.open(cfg)
    except zenoh.ZError as exc:
        raise RegistryError(f"cannot open a Zenoh session: {_zenoh_reason(exc)}") from None

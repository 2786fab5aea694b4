"""The checks of a sync's batches in helper processes, so that a second core shares them.

Checking one received skill costs about 330 us here (signature 130, schema 60, content hash
50, opening 20, ...), all of it in code that holds the GIL (``cryptography``, pydantic,
orjson), so threads do not help. A :class:`SignaturePool` runs ``workers`` child processes
(``python -m tooluse.registry.verifier``); a sync gives them most of each batch
(:meth:`SignaturePool.share`) and checks the rest itself meanwhile. A child runs
:func:`tooluse.registry.signing.check_batch`, the very function the syncing process runs:
every check, the signature included, under the trust and index entries the parent sends.

By default there is one worker per core the load average leaves free when the pool starts (at
most four; none on one core or a busy machine: see :func:`default_workers`);
``TOOLUSE_REGISTRY_WORKERS=N`` sets the number, 0 turns them off. A child imports the
document models before it says it is ready (about half a second), and the pool is started at a
sync's first full batch, so a small sync never starts it and the first half second of a large
one is checked in-process. The pool is kept for the process's later syncs (a node's).

The pool answers None whenever it cannot vouch for a whole part (a worker not ready yet, dead,
slow past ``timeout``, or an answer of the wrong length or shape); the caller then checks that
part in its own process. A child exits when its stdin closes, so it never outlives the process
that started it (a ``kill -9`` included). The older signature-only job (:meth:`SignaturePool.submit`)
is kept: it checks the exact bytes (key id, signature, DSSE PAE bytes), one flag per item.

Wire format, parent to child: 4-byte big-endian length, then a pickle of ``(kind, context,
items)`` (the child trusts its parent). Child to parent: ``b"R"`` once ready, then per job a
4-byte count and either one byte 0/1 per item (signatures) or a 4-byte length and a pickle of
the answers (checks: ``(name, version)`` or the refusal), checked for shape before use.
"""

from __future__ import annotations

import atexit
import fcntl
import math
import os
import pickle
import select
import struct
import subprocess
import sys
import threading
import time
from collections.abc import Sequence

_LEN = struct.Struct(">I")
_F_SETPIPE_SZ = getattr(fcntl, "F_SETPIPE_SZ", 1031)  # Linux
_PIPE_BYTES = 1 << 20
#: batches smaller than this are checked in-process (sending them costs more than it saves)
MIN_BATCH = 32
_SIGNATURES, _CHECKS = "sig", "check"


def _well_formed(result: object) -> bool:
    """A check's answer: ``(name, version)`` (two strings) or a refusal (a string)."""
    if type(result) is str:
        return True
    return type(result) is tuple and len(result) == 2 and type(result[0]) is str and type(result[1]) is str


def _read_exact(stream, n: int) -> bytes:
    buf = b""
    while len(buf) < n:
        chunk = stream.read(n - len(buf))
        if not chunk:
            raise EOFError
        buf += chunk
    return buf


def _serve() -> None:
    """The child's loop: read jobs from stdin, answer them on stdout, exit at EOF. Everything a
    job needs is imported (and pydantic's validator built) before the child says it is ready."""
    from .identity import verify_signature
    from .samples import make_skill
    from .signing import Envelope, check_batch
    from .trust import Trust

    make_skill()  # builds pydantic's validators of the skill documents (deferred until first use)
    inp, out = sys.stdin.buffer, sys.stdout.buffer
    out.write(b"R")
    out.flush()
    while True:
        try:
            (size,) = _LEN.unpack(_read_exact(inp, _LEN.size))
            kind, context, items = pickle.loads(_read_exact(inp, size))
        except EOFError:
            return
        if kind == _SIGNATURES:
            flags = bytes(1 if verify_signature(k, s, d) else 0 for k, s, d in items)
            out.write(_LEN.pack(len(flags)) + flags)
        else:
            keys, covered = context
            batch = [(src, Envelope(ptype, payload, keyid, sig), sid) for src, ptype, payload, keyid, sig, sid in items]
            blob = pickle.dumps(check_batch(batch, Trust(keys), covered), protocol=pickle.HIGHEST_PROTOCOL)
            out.write(_LEN.pack(len(items)) + _LEN.pack(len(blob)) + blob)
        out.flush()


class _Worker:
    def __init__(self) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "tooluse.registry.verifier"], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, bufsize=0, close_fds=True)
        self.ready = False
        for pipe in (self.proc.stdin, self.proc.stdout):  # a batch fits: writing it never waits for the child
            try:
                fcntl.fcntl(pipe.fileno(), _F_SETPIPE_SZ, _PIPE_BYTES)
            except (OSError, AttributeError):
                pass

    def check_ready(self) -> bool:
        if not self.ready and self.proc.poll() is None:
            r, _, _ = select.select([self.proc.stdout], [], [], 0)
            if r and self.proc.stdout.read(1) == b"R":
                self.ready = True
        return self.ready and self.proc.poll() is None

    def send(self, items: Sequence[tuple], kind: str = _SIGNATURES, context: object = None) -> None:
        blob = pickle.dumps((kind, context, list(items)), protocol=pickle.HIGHEST_PROTOCOL)
        self.proc.stdin.write(_LEN.pack(len(blob)) + blob)

    def receive(self, n: int, deadline: float) -> bytes:
        fd = self.proc.stdout
        head = self._read(fd, _LEN.size, deadline)
        (count,) = _LEN.unpack(head)
        if count != n:
            raise OSError(f"answered {count} flags for {n} items")
        flags = self._read(fd, n, deadline)
        if any(f > 1 for f in flags):
            raise OSError("malformed answer")
        return flags

    def receive_checks(self, n: int, deadline: float) -> list[tuple[str, str] | str]:
        fd = self.proc.stdout
        (count,) = _LEN.unpack(self._read(fd, _LEN.size, deadline))
        if count != n:
            raise OSError(f"answered {count} results for {n} items")
        (size,) = _LEN.unpack(self._read(fd, _LEN.size, deadline))
        try:
            results = pickle.loads(self._read(fd, size, deadline))
        except Exception as exc:  # any malformed answer: not believed
            raise OSError(f"malformed answer: {exc}") from None
        if type(results) is not list or len(results) != n or not all(_well_formed(r) for r in results):
            raise OSError("malformed answer")
        return results

    @staticmethod
    def _read(fd, n: int, deadline: float) -> bytes:
        buf = b""
        while len(buf) < n:
            r, _, _ = select.select([fd], [], [], max(0.0, deadline - time.monotonic()))
            if not r:
                raise TimeoutError
            chunk = os.read(fd.fileno(), n - len(buf))
            if not chunk:
                raise EOFError
            buf += chunk
        return buf

    def stop(self) -> None:
        try:
            self.proc.stdin.close()
        except OSError:
            pass
        try:
            self.proc.wait(2)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()


class SignaturePool:
    """``workers`` child processes checking received skills, or their signatures only (see the
    module docstring)."""

    def __init__(self, workers: int | None = None, timeout: float = 30.0) -> None:
        self.timeout = timeout
        self.broken = False
        self.used = 0  # batches answered by the workers (for tests and figures)
        self._lock = threading.Lock()
        self.workers = [_Worker() for _ in range(max(1, workers or default_workers()))]

    def ready(self) -> bool:
        """True when every worker has started and none has died (a dead one breaks the pool)."""
        if not self.broken and any(w.proc.poll() is not None for w in self.workers):
            self._break()
        return not self.broken and all(w.check_ready() for w in self.workers)

    def wait_ready(self, timeout: float = 30.0) -> bool:
        """Wait until :meth:`ready` (for tests); False after ``timeout`` s."""
        end = time.monotonic() + timeout
        while not self.ready():
            if self.broken or time.monotonic() > end or any(w.proc.poll() is not None for w in self.workers):
                return False
            time.sleep(0.01)
        return True

    def submit(self, items: Sequence[tuple[str, bytes, bytes]]) -> list[tuple[_Worker, int]] | None:
        """Send ``items`` (keyid, signature, signed bytes) to the workers, split evenly; a ticket for
        :meth:`collect`, or None (then check in-process) if the pool is not ready or broke."""
        if len(items) < MIN_BATCH:
            return None
        return self._dispatch(items, lambda w, part: w.send(part))

    def collect(self, ticket: list[tuple[_Worker, int]]) -> list[bool] | None:
        """The flags of a submitted batch, in order; None (then check in-process) if any worker
        failed to answer all of its part within ``timeout`` s."""
        flags = self._gather(ticket, _Worker.receive)
        return None if flags is None else [f == 1 for f in flags]

    def share(self, n: int) -> int:
        """How many of a batch of ``n`` skills to give the workers: none below :data:`MIN_BATCH`
        or while the pool is not ready; else all but the syncing process's own part, a share
        of ``1 / (workers + 2)`` (it also receives, opens and stores every skill)."""
        if n < MIN_BATCH or self.broken or not self.ready():
            return 0
        return n - n // (len(self.workers) + 2)

    def submit_checks(self, items: Sequence[tuple[str, object, str]], trust: object,
                      covered: dict[str, tuple[str, str, str]] | None = None) -> list[tuple[_Worker, int]] | None:
        """Send opened skill envelopes ``(source, Envelope, id)`` to the workers, split evenly, to
        be checked as :func:`~.signing.check_batch` does (every check, signature included, under
        ``trust`` and the ``covered`` entries of their ids); a ticket for :meth:`collect_checks`,
        or None (then check in-process) if the pool is not ready or broke."""
        if not items:
            return None
        keys = dict(trust.keys)  # type: ignore[attr-defined]

        def send(w: _Worker, part: Sequence[tuple]) -> None:
            cover = {sid: covered[sid] for _, _, sid in part if sid in covered} if covered else None
            w.send([(src, env.payload_type, env.payload, env.keyid, env.sig, sid) for src, env, sid in part], _CHECKS, (keys, cover))

        return self._dispatch(items, send)

    def collect_checks(self, ticket: list[tuple[_Worker, int]]) -> list[tuple[str, str] | str] | None:
        """The answers of :meth:`submit_checks`, in order; None (then check in-process) if any
        worker failed to answer all of its part, well formed, within ``timeout`` s."""
        return self._gather(ticket, _Worker.receive_checks)

    def _dispatch(self, items: Sequence[tuple], send) -> list[tuple[_Worker, int]] | None:
        """Split ``items`` evenly over the workers, ``send(worker, part)`` each; the ticket, or None
        (the pool busy, not ready or broken: the caller checks in-process)."""
        if not self._lock.acquire(blocking=False):
            return None
        try:
            if not self.ready():
                self._lock.release()
                return None
            step = -(-len(items) // len(self.workers))
            ticket = []
            for i, w in enumerate(self.workers):
                part = items[i * step:(i + 1) * step]
                if part:
                    send(w, part)
                    ticket.append((w, len(part)))
            return ticket
        except OSError:
            self._break()
            self._lock.release()
            return None

    def _gather(self, ticket: list[tuple[_Worker, int]], receive) -> list | None:
        """Every worker's answer to its part of ``ticket`` (``receive(worker, n, deadline)``), in
        order; None, and the pool broken, if any of them failed."""
        try:
            deadline = time.monotonic() + self.timeout
            answers = [a for w, n in ticket for a in receive(w, n, deadline)]
            self.used += 1
            return answers
        except (OSError, EOFError, TimeoutError, struct.error):
            self._break()
            return None
        finally:
            self._lock.release()

    def _break(self) -> None:
        self.broken = True
        for w in self.workers:
            w.stop()

    def close(self) -> None:
        """Stop the workers (they also stop by themselves when this process ends)."""
        self.broken = True
        for w in self.workers:
            w.stop()


    def cpu_seconds(self) -> float | None:
        """CPU seconds the workers have used so far (Linux ``/proc``; None elsewhere)."""
        total = 0.0
        try:
            for w in self.workers:
                with open(f"/proc/{w.proc.pid}/stat", "rb") as f:
                    fields = f.read().rsplit(b")", 1)[1].split()
                total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, ValueError, IndexError):
            return None
        return total


#: environment variable: the number of check workers (0: every check in-process)
WORKERS_ENV = "TOOLUSE_REGISTRY_WORKERS"


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def _load() -> float:
    """The 1-minute load average (runnable processes; 0 where the system does not say)."""
    try:
        return os.getloadavg()[0]
    except (OSError, AttributeError):
        return 0.0


def default_workers() -> int:
    """``$TOOLUSE_REGISTRY_WORKERS``: a number (0: every check in-process), or ``auto`` (one per
    core beyond the syncing process's own, at least one, at most four). Unset: one per core the
    1-minute load average leaves free, the syncing process itself counted in it (``cores -
    max(1, load)`` rounded up; at most four, at most one per core beyond the syncing process's
    own): so one on a 2-core machine below load 2, none on one core or a busy machine. Measured on
    2 cores (docs/status/i17.md, session 5): with a core free, a worker takes half of a sync's
    checks off the syncing process; with none free (load 7-10) it made syncs slower, its start
    (about 0.7 s of CPU) and its share competing with the syncing process."""
    value = os.environ.get(WORKERS_ENV, "").strip().lower()
    if value == "auto":
        return max(1, min(4, _cores() - 1))
    if value == "":
        cores = _cores()
        return max(0, min(4, cores - 1, math.ceil(cores - max(1.0, _load()))))
    try:
        return max(0, int(value))
    except ValueError:
        return 0


_POOL: SignaturePool | None = None
_POOL_LOCK = threading.Lock()


def shared_pool() -> SignaturePool | None:
    """This process's pool, started on first use and kept (it is started again after it broke);
    None with no workers (``$TOOLUSE_REGISTRY_WORKERS`` 0, or one core) or where child
    processes cannot be started."""
    global _POOL
    if default_workers() == 0:
        return None
    with _POOL_LOCK:
        if _POOL is None or _POOL.broken:
            try:
                _POOL = SignaturePool()
            except OSError:
                return None
            atexit.register(_POOL.close)
        return _POOL


if __name__ == "__main__":
    _serve()

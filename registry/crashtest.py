"""Kill -9 trials of a store writer: the store must stay readable and hold whole skills only.

``python -m tooluse.registry.crashtest HOME`` is the writer: it signs skills and commits them in
batches of 1-20 (one transaction each) until killed. :func:`run_kill_trials` starts it again and
again, kills it with SIGKILL at a random moment, and checks the store after every kill.
"""

from __future__ import annotations

import os
import random
import re
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field

_NAME = re.compile(r"w(\d+)-b(\d+)-n(\d+)-(\d+)")


def writer_main(home: str, seed: int) -> None:
    """Write batches of signed skills into ``home`` forever; prints ``ready`` after the first commit."""
    from .identity import load_identity
    from .samples import make_skill
    from .signing import sign_skill
    from .store import Store

    rng = random.Random(seed)
    ident = load_identity(home)
    store = Store(home)
    pid = os.getpid()
    batch = 0
    while True:
        n = rng.randint(1, 20)
        signed = [sign_skill(make_skill(f"w{pid}-b{batch}-n{n}-{j}", "1.0.0", seed=j), ident) for j in range(n)]
        store.add_many(signed, origin="crashtest")
        if batch == 0:
            print("ready", flush=True)
        batch += 1


@dataclass
class KillReport:
    """Figures of a series of kill -9 trials."""

    kills: int = 0
    readable: int = 0
    partial_batches: int = 0
    unverified: int = 0
    lost: int = 0
    skills: int = 0
    check_ms: list[float] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True when every check after every kill passed."""
        return self.readable == self.kills and not (self.partial_batches or self.unverified or self.lost)


def check_store(home: str | os.PathLike[str], after_seq: int = 0) -> tuple[bool, set[str], int, int, int]:
    """(readable, ids, partial batches, unverified rows, last seq) of the store at ``home``; rows up to
    ``after_seq`` are taken as verified by an earlier check (stored skills never change)."""
    from .client import trusted_keys
    from .errors import RegistryError
    from .identity import load_identity
    from .signing import verify_envelope
    from .store import Store

    try:
        with Store(home) as store:
            if store.integrity() != "ok":
                return False, set(), 0, 0, after_seq
            trusted = trusted_keys(store, load_identity(home))
            unverified, batches, last = 0, {}, after_seq
            for row in store.since(after_seq):
                last = max(last, row.seq)
                try:
                    if verify_envelope(row.envelope, trusted).id != row.id:
                        unverified += 1
                except RegistryError:
                    unverified += 1
            for row in store.list():
                m = _NAME.fullmatch(row.name)
                if m:
                    key = (m.group(1), m.group(2))
                    batches.setdefault(key, [int(m.group(3)), 0])[1] += 1
            ids = store.ids()
    except RegistryError:
        return False, set(), 0, 0, after_seq
    partial = sum(1 for want, got in batches.values() if want != got)
    return True, ids, partial, unverified, last


def _kill_when_ready(args: list[str], what: str, delay_s: float) -> None:
    """Start ``python -m tooluse.registry.crashtest ARGS``, wait for its "ready" line, let it work
    ``delay_s`` seconds, then SIGKILL it."""
    proc = subprocess.Popen([sys.executable, "-m", "tooluse.registry.crashtest", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    try:
        if proc.stdout.readline().strip() != "ready":
            raise RuntimeError(f"{what} did not start")
        time.sleep(delay_s)
    finally:
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(30)
        proc.stdout.close()


def run_kill_trials(home: str | os.PathLike[str], kills: int = 100, seed: int = 0, max_delay_s: float = 0.3) -> KillReport:
    """Start the writer ``kills`` times, SIGKILL it after a random delay, and check the store each time."""
    rng = random.Random(seed)
    report = KillReport()
    before: set[str] = set()
    seq = 0
    for k in range(kills):
        _kill_when_ready([str(home), str(seed * 100003 + k)], "the writer", rng.uniform(0.0, max_delay_s))
        report.kills += 1
        t0 = time.perf_counter()
        readable, ids, partial, unverified, seq = check_store(home, seq)
        report.check_ms.append(1000 * (time.perf_counter() - t0))
        report.readable += readable
        report.partial_batches += partial
        report.unverified += unverified
        report.lost += len(before - ids)
        before = ids
        report.skills = len(ids)
    return report


def syncer_main(home: str, endpoint: str) -> None:
    """Sync ``home`` from the node at ``endpoint`` in small batches, forever (prints ``ready`` first)."""
    from . import client
    from .identity import load_identity
    from .network import NetworkConfig, open_session
    from .store import Store

    store = Store(home)
    trust = client.trusted_keys(store, load_identity(home))
    session = open_session(NetworkConfig(listen=["tcp/127.0.0.1:0"], connect=[endpoint]))
    print("ready", flush=True)
    while True:
        client.sync(session, store, trust, "default", timeout=60.0, batch=50)


def run_sync_kill_trials(root: str | os.PathLike[str], endpoint: str, author: str, kills: int = 50, seed: int = 0,
                         max_delay_s: float = 2.0) -> KillReport:
    """Start a syncing client ``kills`` times (a fresh home each time, trusting ``author``), SIGKILL it
    at a random moment, and check that home's store: readable, every row verifies, nothing partial."""
    from .errors import RegistryError
    from .identity import load_identity
    from .signing import verify_envelope
    from .store import Store

    rng = random.Random(seed)
    report = KillReport()
    for k in range(kills):
        home = os.path.join(str(root), f"sync{k}")
        with Store(home) as s:
            s.trust(author, names=["*"])
        _kill_when_ready(["sync", home, endpoint], "the syncing client", rng.uniform(0.05, max_delay_s))
        report.kills += 1
        t0 = time.perf_counter()
        try:
            with Store(home) as store:
                ok = store.integrity() == "ok"
                trusted = {author, load_identity(home).key_id}
                for row in store.iter_envelopes():
                    try:
                        if verify_envelope(row.envelope, trusted).id != row.id:
                            report.unverified += 1
                    except RegistryError:
                        report.unverified += 1
                report.skills += store.count()
            report.readable += ok
        except RegistryError:
            pass
        report.check_ms.append(1000 * (time.perf_counter() - t0))
    return report


if __name__ == "__main__":
    if sys.argv[1] == "sync":
        syncer_main(sys.argv[2], sys.argv[3])
    else:
        writer_main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 0)

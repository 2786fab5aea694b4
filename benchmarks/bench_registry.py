"""Registry figures on loopback, all in one run so they share the machine's load.

``python benchmarks/bench_registry.py [--skills 1000] [--pulls 300] [--trials 5] [--router-skills 10000]
[--sync-kills 50] [--kills 100]`` prints:

- the CPU per skill of the content-hash bytes (the core's ``canonical_json`` against the registry's
  ``content_bytes``) and of one signature check (``--only hash``);
- pull of one skill by name (signed index, then the skill) and by version: p50 / p95 / p99;
- a 1,000-skill sync against a bare Zenoh get of the same bytes (same node, same selector and
  payload, replies only collected), alternated ``--trials`` times: each one's median, spread, ratio;
  the CPU of this process (split: syncing thread, its checks, writer thread, Zenoh's threads) and
  of the check workers; ``--workers 0 --workers default`` runs
  both in each trial, in turns (``TOOLUSE_REGISTRY_WORKERS=0``: no workers);
- a 10,000-skill sync through a ``tooluse registry router`` process (node and puller are Zenoh clients);
- kill -9 of a syncing client at a random moment ``--sync-kills`` times, the store checked after each;
- kill -9 of a store writer ``--kills`` times (the earlier figure).

Asserts nothing. Nodes run in "spawn" processes on tcp/127.0.0.1 with multicast scouting off.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import secrets
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tooluse.registry import client
from tooluse.registry.crashtest import run_kill_trials, run_sync_kill_trials
from tooluse.registry.identity import load_identity
from tooluse.registry.network import NetworkConfig, free_port, open_session
from tooluse.registry.node import run_node
from tooluse.registry.samples import make_skills
from tooluse.registry.signing import sign_skill
from tooluse.registry.store import Store

try:  # the check workers of a sync (absent in the registry before them, for A/B runs)
    from tooluse.registry import verifier
except ImportError:
    verifier = None


WORKERS = "TOOLUSE_REGISTRY_WORKERS"


def _worker_cpu() -> float:
    """CPU seconds used so far by this process's check workers (0 without them)."""
    pool = verifier._POOL if verifier is not None else None
    return (pool.cpu_seconds() or 0.0) if pool is not None else 0.0


def percentile(values: list[float], q: float) -> float:
    """The ``q`` quantile (0..1) of ``values`` (nearest rank)."""
    s = sorted(values)
    return s[min(len(s) - 1, max(0, round(q * (len(s) - 1))))]


def _spread(values: list[float]) -> str:
    return f"median {statistics.median(values):.3f} s (min {min(values):.3f}, max {max(values):.3f}, n={len(values)})"


def _prepare(home: Path, count: int, prefix: str = "skill", versions: int = 1) -> str:
    author = load_identity(home)
    with Store(home) as store:
        store.add_many([sign_skill(s, author) for s in make_skills(count, prefix=prefix, versions=versions)])
    return author.key_id


def _start_node(ctx, home: Path, net: NetworkConfig):
    ready, stop = ctx.Event(), ctx.Event()
    proc = ctx.Process(target=run_node, args=(str(home), net, ready, stop, 1800.0), daemon=True)
    proc.start()
    if not ready.wait(60):
        raise RuntimeError("node did not start")
    return proc, stop


def bare_get(session, n_expected: int, cpu: list[float] | None = None) -> tuple[float, int]:
    """Seconds for one Zenoh get of every skill (the sync's selector and payload), replies only
    collected; the CPU seconds this process spent are appended to ``cpu``."""
    query = json.dumps({"have": [], "nonce": secrets.token_hex(16)}).encode()
    t, c = time.perf_counter(), time.process_time()
    got = sum(len(p) for _, p in client.iter_replies(session, "tooluse/default/skills/**", payload=query, timeout=60))
    if cpu is not None:
        cpu.append(time.process_time() - c)
    return time.perf_counter() - t, got


class _CpuSplit:
    """Where a sync's CPU goes in this process: the syncing thread (and, of it, the checks: the
    client's ``_open_batch``, ``_start_batch`` and ``_finish_batch``, which the sync's batches in
    flight go through), the writer thread; the rest is Zenoh's threads. Wraps those functions with
    per-thread CPU clocks while installed."""

    CHECKS = ("_open_batch", "_start_batch", "_finish_batch")

    def __init__(self) -> None:
        self.verify = self.writer = 0.0
        self._saved = tuple(getattr(client, n) for n in self.CHECKS) + (client._Writer._run,)

    def __enter__(self) -> "_CpuSplit":
        *checks, run = self._saved

        def timed(f):
            def wrapped(*a, **k):
                c = time.thread_time()
                try:
                    return f(*a, **k)
                finally:
                    self.verify += time.thread_time() - c
            return wrapped

        def timed_run(writer):
            c = time.thread_time()
            try:
                return run(writer)
            finally:
                self.writer += time.thread_time() - c

        for name, f in zip(self.CHECKS, checks):
            setattr(client, name, timed(f))
        client._Writer._run = timed_run
        return self

    def __exit__(self, *exc) -> None:
        *checks, run = self._saved
        for name, f in zip(self.CHECKS, checks):
            setattr(client, name, f)
        client._Writer._run = run


def bench_pull_and_sync(ctx, root: Path, args) -> None:
    home_a = root / "a"
    t0 = time.perf_counter()
    author = _prepare(home_a, args.skills)
    print(f"prepared {args.skills} signed skills in {time.perf_counter() - t0:.2f} s")
    port = free_port()
    proc, stop = _start_node(ctx, home_a, NetworkConfig(listen=[f"tcp/127.0.0.1:{port}"]))
    session = open_session(NetworkConfig(listen=["tcp/127.0.0.1:0"], connect=[f"tcp/127.0.0.1:{port}"]))
    try:
        store_b = Store(root / "b")
        store_b.trust(author)
        trusted = client.trusted_keys(store_b, load_identity(root / "b"))
        client.pull(session, store_b, trusted, "default", "skill-0000")  # routes formed
        for label, version in (("by name (signed index, then the skill)", None), ("by version", "1.0.0")):
            lat = []
            for i in range(args.pulls):
                t = time.perf_counter()
                client.pull(session, store_b, trusted, "default", f"skill-{(i * 7 + 1) % args.skills:04d}", version)
                lat.append(1000 * (time.perf_counter() - t))
            print(f"pull one skill {label}: p50 {percentile(lat, 0.5):.2f} ms, p95 {percentile(lat, 0.95):.2f} ms, "
                  f"p99 {percentile(lat, 0.99):.2f} ms over {len(lat)} pulls")
        variants = args.workers or [os.environ.get(WORKERS, "default")]
        bare, sizes, bare_cpu = [], set(), []
        runs = {v: {"wall": [], "cpu": [], "workers": [], "main": [], "verify": [], "writer": []} for v in variants}
        for k in range(args.trials):
            dt, size = bare_get(session, args.skills, bare_cpu)
            bare.append(dt)
            sizes.add(size)
            for j in range(len(variants)):  # each trial: the bare get, then every variant (order rotated)
                v = variants[(k + j) % len(variants)]
                if v == "default":
                    os.environ.pop(WORKERS, None)
                else:
                    os.environ[WORKERS] = v
                home = root / f"c{k}-{v}"
                store_c = Store(home)
                store_c.trust(author)
                trusted_c = client.trusted_keys(store_c, load_identity(home))
                with _CpuSplit() as split:
                    t, c, w, m = time.perf_counter(), time.process_time(), _worker_cpu(), time.thread_time()
                    r = client.sync(session, store_c, trusted_c, "default")
                    runs[v]["wall"].append(time.perf_counter() - t)
                    runs[v]["cpu"].append(time.process_time() - c)
                    runs[v]["main"].append(time.thread_time() - m)
                    runs[v]["workers"].append(_worker_cpu() - w)
                runs[v]["verify"].append(split.verify)
                runs[v]["writer"].append(split.writer)
                assert r.complete and r.added == args.skills, (r.added, r.nodes_finished, r.missing)
                store_c.close()
        print(f"bare Zenoh get of the same {args.skills} skills ({max(sizes) / 1e6:.1f} MB): {_spread(bare)}; "
              f"CPU of this process {_spread(bare_cpu)}")
        for v, run in runs.items():
            syncs = run["wall"]
            ratio = [s / b for s, b in zip(syncs, bare)]
            total = [a + b for a, b in zip(run["cpu"], run["workers"])]
            print(f"[check workers: {v}] sync of {args.skills} skills (verified, stored, signed receipt checked): {_spread(syncs)}")
            print(f"[check workers: {v}] sync / bare get: median {statistics.median(ratio):.1f}x (min {min(ratio):.1f}, "
                  f"max {max(ratio):.1f}); median sync / median bare {statistics.median(syncs) / statistics.median(bare):.1f}x; aim < 10x")
            print(f"[check workers: {v}] CPU: this process (all its threads) {_spread(run['cpu'])}; the workers "
                  f"{_spread(run['workers'])}; both {_spread(total)}")
            med = {k: statistics.median(run[k]) for k in ("cpu", "main", "verify", "writer")}
            print(f"[check workers: {v}] CPU of this process, medians: syncing thread {med['main']:.3f} s (of it the checks in "
                  f"the batches' checks {med['verify']:.3f} s), writer thread {med['writer']:.3f} s, Zenoh's threads and the rest "
                  f"{med['cpu'] - med['main'] - med['writer']:.3f} s")
        print(f"load average at the end: {os.getloadavg()[0]:.1f}")
    finally:
        session.close()
        stop.set()
        proc.join(10)


def bench_router(ctx, root: Path, count: int) -> None:
    home = root / "router-src"
    t0 = time.perf_counter()
    author = _prepare(home, count, prefix="big")
    print(f"prepared {count} signed skills in {time.perf_counter() - t0:.1f} s")
    port = free_port()
    router = subprocess.Popen([sys.executable, "-m", "tooluse.registry", "registry", "router", "--listen", f"tcp/127.0.0.1:{port}"],
                              stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    assert router.stdout.readline().startswith("routing")
    ep = [f"tcp/127.0.0.1:{port}"]
    proc, stop = _start_node(ctx, home, NetworkConfig(connect=ep, mode="client"))
    session = open_session(NetworkConfig(connect=ep, mode="client"))
    try:
        store = Store(root / "router-dst")
        store.trust(author)
        trusted = client.trusted_keys(store, load_identity(root / "router-dst"))
        dt_bare, size = bare_get(session, count)
        t = time.perf_counter()
        r = client.sync(session, store, trusted, "default", timeout=300)
        dt = time.perf_counter() - t
        print(f"through a router: bare get of {count} skills ({size / 1e6:.1f} MB) {dt_bare:.2f} s; sync {dt:.2f} s "
              f"({r.added} added, complete={r.complete}, {r.added / dt:.0f} skills/s, {dt / dt_bare:.1f}x the bare get)")
        store.close()
    finally:
        session.close()
        stop.set()
        proc.join(10)
        router.terminate()
        router.wait(15)


def bench_sync_kills(ctx, root: Path, kills: int) -> None:
    home = root / "kill-src"
    author = _prepare(home, 3000, prefix="k")
    port = free_port()
    proc, stop = _start_node(ctx, home, NetworkConfig(listen=[f"tcp/127.0.0.1:{port}"]))
    try:
        t = time.perf_counter()
        rep = run_sync_kill_trials(root / "sync-kill", f"tcp/127.0.0.1:{port}", author, kills=kills, seed=0)
        print(f"kill -9 of a syncing client {rep.kills} times (fresh home each, 3,000 skills offered): readable "
              f"{rep.readable}/{rep.kills}, unverified rows {rep.unverified}; {rep.skills} skills held in total after the kills "
              f"(mean {rep.skills / max(1, rep.kills):.0f} per trial); store check p50 {percentile(rep.check_ms, 0.5):.0f} ms; "
              f"{time.perf_counter() - t:.0f} s")
    finally:
        stop.set()
        proc.join(10)


def bench_content_hash(count: int = 1000, repeats: int = 5) -> None:
    """CPU per skill of the content-hash bytes: the core's ``canonical_json`` against
    ``signing.content_bytes`` (orjson where provably the same bytes), and of one signature check."""
    from pydantic_core import from_json

    from tooluse.core.documents import canonical_json
    from tooluse.registry import signing

    with tempfile.TemporaryDirectory() as tmp:
        author = load_identity(Path(tmp))
        signed = [sign_skill(s, author) for s in make_skills(count)]
    raws = [from_json(s.payload) for s in signed]
    envs = [signing.open_envelope(s.envelope) for s in signed]

    def best(fn) -> float:
        times = []
        for _ in range(repeats):
            c = time.process_time()
            fn()
            times.append(time.process_time() - c)
        return 1e6 * min(times) / count

    core = best(lambda: [canonical_json(r, exclude={"content_hash"}) for r in raws])
    fast = best(lambda: [signing.content_bytes(r) for r in raws]) if hasattr(signing, "content_bytes") else float("nan")
    sig = best(lambda: [e.signature_ok() for e in envs])
    print(f"content-hash bytes of {count} sample skills, CPU per skill (best of {repeats}): core canonical_json {core:.1f} us, "
          f"content_bytes {fast:.1f} us; one ed25519 signature check {sig:.1f} us")


def main() -> None:
    """Run the benchmarks and print their figures."""
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--skills", type=int, default=1000)
    ap.add_argument("--pulls", type=int, default=300)
    ap.add_argument("--trials", type=int, default=5)
    ap.add_argument("--router-skills", type=int, default=10000)
    ap.add_argument("--sync-kills", type=int, default=50)
    ap.add_argument("--kills", type=int, default=100)
    ap.add_argument("--workers", action="append", metavar="N",
                    help="check workers of the sync: a number (0: none), 'auto' or 'default'; repeat to compare them "
                         "in the same trials (default: as $TOOLUSE_REGISTRY_WORKERS says)")
    ap.add_argument("--only", choices=["hash", "sync", "router", "sync-kills", "kills"], action="append")
    args = ap.parse_args()
    only = set(args.only or ["hash", "sync", "router", "sync-kills", "kills"])
    ctx = mp.get_context("spawn")
    with tempfile.TemporaryDirectory(prefix="bench-registry-") as tmp:
        root = Path(tmp)
        if "hash" in only:
            bench_content_hash()
        if "sync" in only:
            bench_pull_and_sync(ctx, root, args)
        if "router" in only and args.router_skills:
            bench_router(ctx, root, args.router_skills)
        if "sync-kills" in only and args.sync_kills:
            bench_sync_kills(ctx, root, args.sync_kills)
        if "kills" in only and args.kills:
            t = time.perf_counter()
            rep = run_kill_trials(root / "kill", kills=args.kills, seed=0)
            print(f"kill -9 of a writer {rep.kills} times at random moments: readable {rep.readable}/{rep.kills}, "
                  f"partial batches {rep.partial_batches}, unverified rows {rep.unverified}, lost skills {rep.lost}; "
                  f"{rep.skills} skills written in total; store check p50 {percentile(rep.check_ms, 0.5):.0f} ms; "
                  f"{time.perf_counter() - t:.0f} s")


if __name__ == "__main__":
    main()

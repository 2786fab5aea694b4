"""Start-up time of the command line: median of N fresh processes, and the import-time top 10.

Run: ``python benchmarks/bench_startup.py [--runs 10] [--top 10] [--skills 20]``. Each command runs
in a fresh interpreter (``python -m tooluse.core ARGS``, the same code as the ``tooluse`` script) with
a ``TOOLUSE_HOME`` whose store holds ``--skills`` signed skills (two namespaces, one of them yanked),
so ``skills list`` lists them. An unknown command is timed too (it must answer exit 2). Besides the
medians it prints which of numpy, pydantic, typer and the heavy libraries each command imported
(those a light command must not import: ``tests/test_cli.py`` checks it). The import-time table comes from
``python -X importtime`` of the same command: the modules with the largest cumulative time that are
direct children of the top level (what the command imports, not what those import). Figures only.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

#: (arguments, expected exit code)
COMMANDS = ((["--help"], 0), (["skills", "list"], 0), (["robots"], 0), (["learn", "--help"], 0),
            (["eval", "--help"], 0), (["substitute", "--help"], 0), (["plan", "--help"], 0),
            (["handover", "--help"], 0), (["skills", "sync", "--help"], 0), (["no-such-command"], 2))
HEAVY = ("open3d", "pybullet", "sklearn", "trimesh", "scipy", "pandas", "matplotlib", "zenoh", "numpy", "pydantic",
         "typer", "cryptography")


def _env(home: str) -> dict[str, str]:
    return dict(os.environ, TOOLUSE_HOME=home, COLUMNS="100")


def fill_store(home: str, count: int) -> None:
    """Sign ``count`` sample skills with a fresh key in ``home``'s store (yale/ and lab/ names),
    and yank one, so ``skills list`` has rows of two statuses to show."""
    from tooluse.registry import Store, load_identity, publish, sign_index, sign_skill
    from tooluse.registry.samples import make_skill

    ident = load_identity(home)
    signed = [sign_skill(make_skill(f"{'yale' if i % 2 else 'lab'}/skill-{i:02d}", "1.0.0", seed=i), ident)
              for i in range(count)]
    with Store(home) as store:
        publish(store, ident, signed)
        if signed:
            s = signed[0]
            sign_index(store, ident, s.namespace, yank=[(s.id, s.name, s.version, "benchmark")])


def time_command(args: list[str], runs: int, home: str, code: int = 0) -> tuple[list[float], list[float]]:
    """Wall times and CPU times (user + system, s) of ``runs`` fresh processes of ``tooluse ARGS``
    (the CPU time is what the command costs; the wall time also counts waiting for a busy machine)."""
    wall, cpu = [], []
    for _ in range(runs):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        r = subprocess.run([sys.executable, "-m", "tooluse.core", *args], capture_output=True, env=_env(home))
        wall.append(time.perf_counter() - t0)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu.append(after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime)
        if r.returncode != code:
            raise SystemExit(f"tooluse {' '.join(args)} exited {r.returncode}: {r.stderr.decode()[-300:]}")
    return wall, cpu


#: runs the command in-process and writes the heavy libraries in sys.modules at exit to argv[1]
PROBE = ("import atexit, sys\n"
         "out, heavy = sys.argv[1], set(sys.argv[2].split(','))\n"
         "atexit.register(lambda: open(out, 'w').write(' '.join(sorted({m.split('.')[0] for m in sys.modules} & heavy))))\n"
         "sys.argv = ['tooluse'] + sys.argv[3:]\n"
         "from tooluse.core.cli import main\n"
         "main()\n")


def heavy_imports(args: list[str], home: str) -> list[str]:
    """The heavy libraries a fresh ``tooluse ARGS`` process has in ``sys.modules`` when it exits
    (``-X importtime`` misses those imported while stderr is silenced, like pybullet)."""
    with tempfile.NamedTemporaryFile("r", suffix=".txt") as f:
        subprocess.run([sys.executable, "-c", PROBE, f.name, ",".join(HEAVY), *args], capture_output=True, env=_env(home))
        return f.read().split()


def importtime(args: list[str], home: str) -> list[tuple[float, str]]:
    """Imports made by the top level, by cumulative time (s), largest first."""
    r = subprocess.run([sys.executable, "-X", "importtime", "-m", "tooluse.core", *args], capture_output=True,
                       text=True, env=_env(home))
    rows = []
    for line in r.stderr.splitlines():
        if not line.startswith("import time:") or "cumulative" in line:
            continue
        _, cum_us, name = line[len("import time:"):].split("|")
        if len(name) - len(name.lstrip(" ")) == 1:  # one space after the bar: imported by the top level
            rows.append((int(cum_us) / 1e6, name.strip()))
    rows.sort(reverse=True)
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=10, help="fresh processes per command")
    ap.add_argument("--top", type=int, default=10, help="rows of the import-time table")
    ap.add_argument("--skills", type=int, default=20, help="signed skills in the store that `skills list` lists")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as home:
        fill_store(home, a.skills)
        for args, code in COMMANDS:
            ts, cpu = time_command(args, a.runs, home, code)
            q = statistics.quantiles(ts, n=4) if len(ts) > 1 else [ts[0]] * 3
            print(f"tooluse {' '.join(args):16s} wall median {statistics.median(ts):.3f} s "
                  f"(quartiles {q[0]:.3f}-{q[2]:.3f}, min {min(ts):.3f}, max {max(ts):.3f}); "
                  f"CPU median {statistics.median(cpu):.3f} s (min {min(cpu):.3f}, max {max(cpu):.3f}); {a.runs} runs; "
                  f"load average {os.getloadavg()[0]:.1f}")
        for args, _ in COMMANDS:
            rows, heavy = importtime(args, home), heavy_imports(args, home)
            print(f"\nimport time, tooluse {' '.join(args)}: imported of {', '.join(HEAVY)}: {', '.join(heavy) or 'none'}")
            for cum, name in rows[: a.top]:
                print(f"  {cum:7.3f} s  {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""A Ray cluster of several nodes on this machine's loopback: for tests, benchmarks and trying ``--ray``.

>>> with LoopbackCluster(nodes=2) as address:      # a head and a worker node on 127.0.0.1
...     run_eval("push", trials=4, ray=address)       # or: tooluse eval --ray ADDRESS (same env)

Each node is ``ray start --block`` in a process of its own (this Python, so the nodes import this
installation of tooluse), with a fresh authentication token in a private temporary folder
(``RAY_AUTH_TOKEN_PATH``, set in this process's environment while the cluster is up). Leaving the
block stops the nodes this cluster started, and no others (``ray stop`` would stop every Ray
process on the machine).
"""

from __future__ import annotations

import os
import secrets
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _listening(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(0.2)
        return s.connect_ex(("127.0.0.1", port)) == 0


class LoopbackCluster:
    """``nodes`` Ray nodes with ``cpus`` CPUs each on 127.0.0.1; the context value is the head's
    ``host:port``. ``timeout_s``: how long a node may take to come up."""

    ENV = ("RAY_AUTH_TOKEN_PATH", "RAY_USAGE_STATS_ENABLED")

    def __init__(self, nodes: int = 2, cpus: int = 1, timeout_s: float = 120.0) -> None:
        if nodes < 1 or cpus < 1:
            raise ValueError(f"nodes and cpus: expected at least 1, got {nodes} and {cpus}")
        self.nodes, self.cpus, self.timeout_s = nodes, cpus, timeout_s
        self.procs: list[subprocess.Popen] = []
        self.address = ""

    def _start(self, args: list[str], env: dict[str, str], log: Path) -> subprocess.Popen:
        cmd = [sys.executable, "-m", "ray.scripts.scripts", "start", "--block", "--num-cpus", str(self.cpus),
               "--node-ip-address", "127.0.0.1", "--disable-usage-stats", *args]
        p = subprocess.Popen(cmd, env=env, stdout=log.open("wb"), stderr=subprocess.STDOUT, start_new_session=True)
        self.procs.append(p)
        return p

    def _alive_nodes(self) -> int:
        import ray

        return sum(1 for n in ray.nodes() if n.get("Alive"))

    def __enter__(self) -> str:
        self._tmp = tempfile.TemporaryDirectory(prefix="tooluse-ray-")
        tmp = Path(self._tmp.name)
        token = tmp / "auth_token"
        token.write_text(secrets.token_hex(32))
        token.chmod(0o600)
        self._old = {k: os.environ.get(k) for k in self.ENV}
        os.environ.update({"RAY_AUTH_TOKEN_PATH": str(token), "RAY_USAGE_STATS_ENABLED": "0"})
        env = dict(os.environ)
        port = _free_port()
        self.address = f"127.0.0.1:{port}"
        try:
            head = self._start(["--head", "--port", str(port), "--include-dashboard", "false"], env, tmp / "head.log")
            self._wait(lambda: _listening(port), head, tmp / "head.log", "the head")
            for k in range(1, self.nodes):
                self._start(["--address", self.address], env, tmp / f"node{k}.log")
            import ray

            ray.init(address=self.address, log_to_driver=False, configure_logging=False)
            self._wait(lambda: self._alive_nodes() == self.nodes, None, tmp / "node1.log", f"{self.nodes} nodes")
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self.address

    def _wait(self, ready: Any, proc: subprocess.Popen | None, log: Path, what: str) -> None:
        end = time.monotonic() + self.timeout_s
        while not ready():
            if proc is not None and proc.poll() is not None:
                raise RuntimeError(f"ray start ({what}) exited {proc.returncode}: {log.read_text()[-2000:]}")
            if time.monotonic() > end:
                raise TimeoutError(f"the Ray cluster: {what} not up after {self.timeout_s:.0f} s")
            time.sleep(0.2)

    def __exit__(self, *exc: Any) -> None:
        try:
            import ray

            if ray.is_initialized():
                ray.shutdown()
        except ImportError:
            pass
        for p in reversed(self.procs):  # the worker nodes first, then the head
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        self.procs.clear()
        for k, v in self._old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        self._tmp.cleanup()


__all__ = ["LoopbackCluster"]

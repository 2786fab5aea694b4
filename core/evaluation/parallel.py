"""Trials in worker processes: what ``tooluse eval --workers N`` runs.

The work of an evaluation is cut into :class:`Chunk` s: some trial indices of one seed, task and
robot, in one condition or (where perception runs) every condition asked for, so the conditions of a
trial share its perception as in a serial run; pieces of shrinking size handed out dearest first
(:func:`plan_chunks`), so the workers end together. Each chunk runs in a process of a
:class:`~concurrent.futures.ProcessPoolExecutor` (:func:`open_pool`: forked from the command before
it has threads, robots or cameras, with its modules and plugins loaded; else from a ``forkserver``
that has imported the heavy modules, :func:`_context`). The runs are put back together in trial
order. A trial depends only on its seed, task, index and condition (:func:`.trials.evaluate_task`
reseeds the robot and the perception back-end per trial), so the results are those of a serial run;
only the times differ. :data:`TIMELINE` records when each chunk ran in which worker
(:func:`timeline_summary`: busy and idle seconds per worker).

:func:`run_chunks_ray` runs the same chunks as tasks on a Ray cluster (``tooluse eval --ray ADDRESS``):
the pictures travel back as bytes, so the nodes share no disk. :func:`ray_map` fans any benchmark's
independent runs out the same way.
"""

from __future__ import annotations

import contextlib
import math
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable

from .records import RunResult
from .trials import evaluate_task


@dataclass(frozen=True)
class Chunk:
    """Trials ``indices`` (of ``range(trials)``) of ``task`` on ``robot`` for ``seed``, in every one of
    ``conditions`` (in that order); ``images[c]``: condition ``c``'s image folder (or None)."""

    seed: int
    task: str
    robot: str
    conditions: tuple[str, ...]
    indices: tuple[int, ...]
    trials: int
    images: tuple[Path | None, ...]
    perception: str | None = None
    strips: bool = False


def split_trials(trials: int, workers: int, per_worker: int = 2) -> list[tuple[int, ...]]:
    """``range(trials)`` in consecutive pieces, about ``per_worker`` pieces per worker (smaller pieces
    even out trials of different lengths; each piece costs a task of the pool)."""
    if trials < 1 or workers < 1:
        raise ValueError(f"trials and workers: expected at least 1, got {trials} and {workers}")
    size = max(1, math.ceil(trials / (workers * per_worker)))
    return [tuple(range(a, min(a + size, trials))) for a in range(0, trials, size)]


def guided_pieces(trials: int, workers: int, per_worker: int = 2) -> list[tuple[int, ...]]:
    """``range(trials)`` in consecutive pieces of shrinking size (guided self-scheduling): each piece
    a ``1 / (workers * per_worker)`` share of what is left, at least one trial. Large pieces first
    cost few tasks; the small last ones fill the workers' tails, so no worker waits long for the
    last (long) piece of another."""
    if trials < 1 or workers < 1:
        raise ValueError(f"trials and workers: expected at least 1, got {trials} and {workers}")
    out, a = [], 0
    while a < trials:
        size = max(1, math.ceil((trials - a) / (workers * per_worker)))
        out.append(tuple(range(a, min(a + size, trials))))
        a += size
    return out


def plan_chunks(streams: list[tuple[Chunk, float]], workers: int) -> list[Chunk]:
    """The chunks for :func:`run_chunks`, in the order to submit them: each stream (a chunk template
    holding every index of one seed, task, robot and condition group, and its estimated cost per
    trial) cut into :func:`guided_pieces`, then all pieces by estimated cost, the dearest first, so
    the pool (which hands out tasks in order) ends on the cheapest. The order changes no result."""
    pieces = [(len(idx) * len(c.conditions) * w, k, replace(c, indices=idx))
              for k, (c, w) in enumerate(streams) for idx in guided_pieces(len(c.indices), workers)
              for idx in [tuple(c.indices[i] for i in idx)]]
    pieces.sort(key=lambda p: (-p[0], p[1]))
    return [c for _, _, c in pieces]


_STATE: dict[Any, Any] = {}  # a worker's plugins, tasks, robots and perception back-ends, made once per process


def _worker_init() -> None:
    """Single-threaded BLAS in a worker: the workers are the parallelism (threadpoolctl if installed).
    A forked worker keeps its parent's plugin manager and nothing else it may have cached."""
    for key in [k for k in _STATE if k != "plugins"]:
        del _STATE[key]
    _STATE["init"] = (time.time(), time.process_time())
    if "plugins" not in _STATE:  # a worker from the fork server: load them before the first chunk
        warm()
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return
    _STATE["blas"] = threadpool_limits(1)


def _plugins() -> Any:
    """This process's plugin manager (``get_plugin_manager()``'s, which is made once per process: the
    first call reads every distribution's metadata and the task plugins are imported on first use)."""
    if "plugins" not in _STATE:
        from ..plugins import get_plugin_manager

        _STATE["plugins"] = get_plugin_manager()
    return _STATE["plugins"]


def warm() -> None:
    """What every worker would otherwise do first: the plugin manager and the task, robot and
    perception plugins' modules (:func:`open_pool` calls it before it forks the workers, so they start
    with them; a worker from the fork server calls it in :func:`_worker_init`). A failure here is left
    for the worker to meet."""
    try:
        pm = _plugins()
        for kind in ("tasks", "robots", "perception"):
            pm.objects(kind)
    except Exception:  # noqa: BLE001 - the worker reports it when it needs the plugin
        _STATE.pop("plugins", None)


#: imported once by the fork server, before it forks the workers (each would take seconds to import
#: them). The plugin manager is not built there: a core module that loads plugins on import would break
#: the rule that importing core loads no plugin; a worker from the fork server builds it in
#: :func:`_worker_init` instead (a fraction of a second, before its first chunk)
PRELOAD = ["tooluse.core.evaluation", "tooluse.core.cli.eval", "tooluse.core.tristar", "PIL.Image"]


def _context() -> Any:
    """``forkserver`` where the platform has it (a clean single-threaded server that has imported
    :data:`PRELOAD` forks the workers: no copy of this process's threads or pybullet clients, and no
    import per worker), else ``spawn``."""
    import multiprocessing

    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(PRELOAD)
    return ctx


def _ready() -> int:
    return os.getpid()


def open_pool(workers: int) -> ProcessPoolExecutor:
    """A pool of ``workers`` processes for :func:`run_chunks`, its processes made now. Where this
    process has no other thread (the command before its progress bar, robots and cameras), they are
    forked from it: they start with its modules and plugins and cost no start-up. Otherwise (a
    caller with threads, which a fork would copy half-made) they come from :func:`_context`'s fork
    server, which has imported :data:`PRELOAD` (seconds of CPU, spent while this process goes on).
    The caller shuts it down (``with open_pool(n) as pool``)."""
    import multiprocessing
    import threading

    forked = "fork" in multiprocessing.get_all_start_methods() and threading.active_count() == 1
    ctx = multiprocessing.get_context("fork") if forked else _context()
    if forked:  # what the workers need, imported once here, and the plugin manager (:func:`warm`)
        import importlib

        for name in PRELOAD:
            importlib.import_module(name)
        warm()
    else:
        if ctx.get_start_method() == "forkserver":
            from multiprocessing import forkserver

            forkserver.ensure_running()
    pool = ProcessPoolExecutor(workers, mp_context=ctx, initializer=_worker_init)
    pool.submit(_ready)  # fork: every worker is made at the first task, before the pool's own thread
    return pool


def _cached(key: Any, make: Callable[[], Any]) -> Any:
    if key not in _STATE:
        _STATE[key] = make()
    return _STATE[key]


def run_chunk(chunk: Chunk, learned: tuple[Any, Any, Any], make_robot: Callable[[str], Any]) -> list[RunResult]:
    """One chunk in this process: a :class:`RunResult` per condition holding the chunk's trials.
    ``learned`` is ``(demos, taught, skill)``; ``make_robot(name)`` builds a robot (a module-level
    function, so that it pickles by name)."""
    pm = _plugins()
    task = _cached(("task", chunk.task), lambda: pm.objects("tasks")[chunk.task])
    robot = _cached(("robot", make_robot, chunk.robot), lambda: make_robot(chunk.robot))
    per = None if chunk.perception is None else _cached(("perception", chunk.perception),
                                                        lambda: pm.get("perception", chunk.perception))
    demos, taught, skill = learned
    seen: dict[Any, Any] = {}
    return [evaluate_task(task, robot, skill, chunk.trials, chunk.seed, cond, img, demos, perception=per,
                          taught=taught, perceived=seen, strips=chunk.strips, indices=chunk.indices)
            for cond, img in zip(chunk.conditions, chunk.images)]


#: the keys of a run's document that hold wall-clock times (they differ between any two runs)
CLOCK_KEYS = ("time_s", "seconds")


def without_clocks(doc: Any) -> Any:
    """A run's JSON document (``RunResult.to_json()``, results.json) without its clocks: what a
    parallel or cluster run must reproduce of the serial run with the same seeds."""
    if isinstance(doc, dict):
        return {k: without_clocks(v) for k, v in doc.items() if k not in CLOCK_KEYS}
    return [without_clocks(x) for x in doc] if isinstance(doc, list) else doc


def merge_runs(parts: list[RunResult]) -> RunResult:
    """One run from the pieces of one seed, task, robot and condition: trials in index order, the
    pieces' times added (the trials' time, not the wall clock)."""
    trials = sorted((t for p in parts for t in p.trials), key=lambda t: t.index)
    return replace(parts[0], trials=trials, time_s=sum(p.time_s for p in parts))


#: the last :func:`run_chunks`' timeline (:func:`timeline` fills it): what ``benchmarks/bench_eval.py`` prints
TIMELINE: dict[str, Any] = {}


def _timed_chunk(chunk: Chunk, learned: tuple[Any, Any, Any], make_robot: Callable[[str], Any]
                 ) -> tuple[list[RunResult], dict[str, Any]]:
    """:func:`run_chunk` with when it ran (``time.time()``, comparable between processes on one machine),
    in which process, and that process's CPU seconds over it."""
    t0, c0 = time.time(), time.process_time()
    runs = run_chunk(chunk, learned, make_robot)
    born, born_cpu = _STATE.get("init", (t0, c0))
    return runs, {"pid": os.getpid(), "start": t0, "end": time.time(), "cpu": time.process_time() - c0,
                  "cpu_before": c0, "born": born, "task": chunk.task, "conditions": chunk.conditions,
                  "trials": len(chunk.indices) * len(chunk.conditions)}


def run_chunks(chunks: list[Chunk], learned: dict[tuple[int, str], tuple[Any, Any, Any]], workers: int,
               make_robot: Callable[[str], Any], on_chunk: Callable[[Chunk], None] | None = None,
               pool: ProcessPoolExecutor | None = None) -> dict[tuple, RunResult]:
    """Every chunk on ``workers`` processes; returns the merged runs keyed ``(seed, task, robot,
    condition)``. ``learned[(seed, task)]`` is ``(demos, taught, skill)``; ``on_chunk`` is called in
    this process as each chunk finishes (a progress bar). A worker's exception is raised here.
    ``pool``: an :func:`open_pool` to run them on (left open), else one is opened and shut here.
    :data:`TIMELINE` gets when this started and ended and when each chunk ran where."""
    TIMELINE.clear()
    TIMELINE.update(start=time.time(), workers=workers, chunks=[])

    def done(futures: dict) -> Any:
        for f in as_completed(futures):
            runs, when = f.result()
            TIMELINE["chunks"].append(when)
            yield futures[f], runs

    with open_pool(workers) if pool is None else contextlib.nullcontext(pool) as ex:
        futures = {ex.submit(_timed_chunk, c, learned[(c.seed, c.task)], make_robot): c for c in chunks}
        TIMELINE["submitted"] = time.time()
        got = _merge_chunks(done(futures), on_chunk)
    TIMELINE["end"] = time.time()
    return got


def timeline_summary(tl: dict[str, Any] | None = None) -> dict[str, Any]:
    """Per worker process: busy (seconds inside chunks), CPU inside them, idle before its first chunk
    (the pool's start-up as that worker saw it) and after its last (waiting for the others), from
    :data:`TIMELINE` (or ``tl``); and the pool's wall time from its start to its shutdown."""
    tl = TIMELINE if tl is None else tl
    per: dict[int, list[dict[str, Any]]] = {}
    for c in tl.get("chunks", []):
        per.setdefault(c["pid"], []).append(c)
    start, end = tl["start"], tl["end"]
    last = max((c["end"] for c in tl["chunks"]), default=end)
    workers = []
    for pid, cs in per.items():
        cs.sort(key=lambda c: c["start"])
        workers.append({"pid": pid, "chunks": len(cs), "busy_s": sum(c["end"] - c["start"] for c in cs),
                        "cpu_s": sum(c["cpu"] for c in cs), "before_first_s": cs[0]["start"] - start,
                        "after_last_s": last - cs[-1]["end"],
                        "gaps_s": sum(b["start"] - a["end"] for a, b in zip(cs, cs[1:])),
                        "born_s": cs[0]["born"] - start, "startup_cpu_s": cs[0]["cpu_before"]})
    return {"pool_s": end - start, "last_chunk_end_s": last - start, "shutdown_s": end - last, "workers": workers}


def _merge_chunks(done: Any, on_chunk: Callable[[Chunk], None] | None) -> dict[tuple, RunResult]:
    """The merged runs keyed ``(seed, task, robot, condition)`` from ``(chunk, its runs)`` pairs in the
    order they finish; ``on_chunk(chunk)`` as each is taken."""
    parts: dict[tuple, list[RunResult]] = {}
    for c, runs in done:
        for run in runs:
            parts.setdefault((c.seed, c.task, c.robot, run.condition), []).append(run)
        if on_chunk is not None:
            on_chunk(c)
    return {k: merge_runs(v) for k, v in parts.items()}

def _chunk_remote(chunk: Chunk, learned: tuple[Any, Any, Any], make_robot: Callable[[str], Any]
                  ) -> tuple[list[RunResult], dict[int, dict[str, bytes]]]:
    """:func:`run_chunk` on a cluster node, whose disk is not this machine's: the trials' pictures
    are written to a scratch folder there and sent back as bytes (``{condition index: {file name:
    bytes}}``), for :func:`run_chunks_ray` to write where a serial run would have written them."""
    import tempfile

    with tempfile.TemporaryDirectory(prefix="tooluse-chunk-") as tmp:
        scratch = tuple(None if d is None else Path(tmp) / str(k) for k, d in enumerate(chunk.images))
        runs = run_chunk(replace(chunk, images=scratch), learned, make_robot)
        files = {k: {f.name: f.read_bytes() for f in sorted(d.iterdir()) if f.is_file()}
                 for k, d in enumerate(scratch) if d is not None and d.is_dir()}
    return runs, files


def connect_ray(address: str) -> Any:
    """The ``ray`` module, connected to the cluster at ``address`` (``host:port`` of a head started with
    ``ray start --head``, ``auto``, or ``ray://host:port``); a clear error where Ray is missing or the
    cluster cannot be reached."""
    from ..errors import DocumentError

    try:
        import ray
    except ImportError:
        raise DocumentError("--ray needs Ray: pip install 'tooluse[cluster]' (or pip install ray)") from None
    if not ray.is_initialized():
        try:
            ray.init(address=address, log_to_driver=False, configure_logging=False)
        except Exception as exc:  # ConnectionError, Ray's own errors (authentication, version)
            first = str(exc).splitlines()[0] if str(exc) else ""
            raise DocumentError(f"--ray {address}: cannot connect to the Ray cluster ({type(exc).__name__}: {first})") from None
    return ray


def run_chunks_ray(chunks: list[Chunk], learned: dict[tuple[int, str], tuple[Any, Any, Any]], address: str,
                   make_robot: Callable[[str], Any], on_chunk: Callable[[Chunk], None] | None = None) -> dict[tuple, RunResult]:
    """:func:`run_chunks` on a Ray cluster: each chunk is a Ray task (one CPU), the learned skills are
    put in the object store once each, and the pictures come back as bytes and are written here, so a
    node needs the project installed but no shared disk. Same merged runs as :func:`run_chunks`."""
    ray = connect_ray(address)
    refs = {k: ray.put(v) for k, v in learned.items()}
    done: list[tuple[Chunk, list[RunResult]]] = []

    def arrived(i: int, got: tuple[list[RunResult], dict[int, dict[str, bytes]]]) -> None:
        runs, files = got
        for k, named in files.items():
            folder = chunks[i].images[k]
            folder.mkdir(parents=True, exist_ok=True)
            for name, data in named.items():
                (folder / name).write_bytes(data)
        done.append((chunks[i], runs))
        if on_chunk is not None:  # as each arrives (the progress bar)
            on_chunk(chunks[i])

    ray_map(_chunk_remote, [(c, refs[(c.seed, c.task)], make_robot) for c in chunks], address, on_result=arrived)
    return _merge_chunks(done, None)


def ray_map(fn: Callable[..., Any], calls: list[tuple[Any, ...]], address: str,
            on_result: Callable[[int, Any], None] | None = None) -> list[Any]:
    """``[fn(*c) for c in calls]`` with each call a one-CPU task on the Ray cluster at ``address``
    (``fn`` a module-level function of an installed module); results in the order of ``calls``;
    ``on_result(i, result)`` as each arrives. For benchmarks whose units are independent runs."""
    ray = connect_ray(address)
    remote = ray.remote(num_cpus=1, max_retries=0)(fn)
    pending = {remote.remote(*c): i for i, c in enumerate(calls)}
    out: list[Any] = [None] * len(calls)
    while pending:
        done, _ = ray.wait(list(pending), num_returns=1)
        i = pending.pop(done[0])
        out[i] = ray.get(done[0])
        if on_result is not None:
            on_result(i, out[i])
    return out


__all__ = ["CLOCK_KEYS", "TIMELINE", "Chunk", "connect_ray", "guided_pieces", "merge_runs", "plan_chunks", "ray_map",
           "open_pool", "run_chunk", "run_chunks", "run_chunks_ray", "split_trials", "timeline_summary", "warm"]

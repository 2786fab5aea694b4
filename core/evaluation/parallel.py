"""Trials in worker processes: what ``tooluse eval --workers N`` runs.

The work of an evaluation is cut into :class:`Chunk` s: some trial indices of one seed, task and
robot, with every condition asked for (so the conditions of a trial share its perception, as in a
serial run). Each chunk runs in a process of a :class:`~concurrent.futures.ProcessPoolExecutor`
(forked by a ``forkserver`` that has imported the heavy modules once, :func:`_context`: the parent
may hold threads and pybullet clients, which a plain ``fork`` would copy half-made). The runs are put back together in trial order. A trial depends only on its seed, task,
index and condition (:func:`.trials.evaluate_task` reseeds the robot and the perception back-end
per trial), so the results are those of a serial run; only the times differ.
"""

from __future__ import annotations

import math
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


_STATE: dict[Any, Any] = {}  # a worker's tasks, robots and perception back-ends, made once per process


def _worker_init() -> None:
    """Single-threaded BLAS in a worker: the workers are the parallelism (threadpoolctl if installed)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return
    _STATE["blas"] = threadpool_limits(1)


#: imported once by the fork server, before it forks the workers (each would take seconds to import them)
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


def _cached(key: Any, make: Callable[[], Any]) -> Any:
    if key not in _STATE:
        _STATE[key] = make()
    return _STATE[key]


def run_chunk(chunk: Chunk, learned: tuple[Any, Any, Any], make_robot: Callable[[str], Any]) -> list[RunResult]:
    """One chunk in this process: a :class:`RunResult` per condition holding the chunk's trials.
    ``learned`` is ``(demos, taught, skill)``; ``make_robot(name)`` builds a robot (a module-level
    function, so that it pickles by name)."""
    from ..plugins import get_plugin_manager

    pm = get_plugin_manager()
    task = pm.objects("tasks")[chunk.task]
    robot = _cached(("robot", make_robot, chunk.robot), lambda: make_robot(chunk.robot))
    per = None if chunk.perception is None else _cached(("perception", chunk.perception),
                                                        lambda: pm.get("perception", chunk.perception))
    demos, taught, skill = learned
    seen: dict[Any, Any] = {}
    return [evaluate_task(task, robot, skill, chunk.trials, chunk.seed, cond, img, demos, perception=per,
                          taught=taught, perceived=seen, strips=chunk.strips, indices=chunk.indices)
            for cond, img in zip(chunk.conditions, chunk.images)]


def merge_runs(parts: list[RunResult]) -> RunResult:
    """One run from the pieces of one seed, task, robot and condition: trials in index order, the
    pieces' times added (the trials' time, not the wall clock)."""
    trials = sorted((t for p in parts for t in p.trials), key=lambda t: t.index)
    return replace(parts[0], trials=trials, time_s=sum(p.time_s for p in parts))


def run_chunks(chunks: list[Chunk], learned: dict[tuple[int, str], tuple[Any, Any, Any]], workers: int,
               make_robot: Callable[[str], Any], on_chunk: Callable[[Chunk], None] | None = None) -> dict[tuple, RunResult]:
    """Every chunk on ``workers`` processes; returns the merged runs keyed ``(seed, task, robot,
    condition)``. ``learned[(seed, task)]`` is ``(demos, taught, skill)``; ``on_chunk`` is called in
    this process as each chunk finishes (a progress bar). A worker's exception is raised here."""
    parts: dict[tuple, list[RunResult]] = {}
    with ProcessPoolExecutor(workers, mp_context=_context(), initializer=_worker_init) as ex:
        futures = {ex.submit(run_chunk, c, learned[(c.seed, c.task)], make_robot): c for c in chunks}
        for fut in as_completed(futures):
            c = futures[fut]
            for run in fut.result():
                parts.setdefault((c.seed, c.task, c.robot, run.condition), []).append(run)
            if on_chunk is not None:
                on_chunk(c)
    return {k: merge_runs(v) for k, v in parts.items()}


__all__ = ["Chunk", "merge_runs", "run_chunk", "run_chunks", "split_trials"]

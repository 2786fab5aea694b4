"""Task planning: the kitchen PDDL domain solved by pyperplan (A* with the LM-cut heuristic).

The symbolic state is a set of ground facts such as ``("at", "celery", "table")``; a plan is a
list of ground actions ``("pick", "celery", "table")``. Facts certified by streams are assumed
true unless the search has learned otherwise (see :mod:`.search`).
"""

from __future__ import annotations

import logging
import tempfile
from pathlib import Path

from pyperplan.heuristics.lm_cut import LmCutHeuristic
from pyperplan.planner import _ground, _parse
from pyperplan.search import astar_search

DOMAIN = Path(__file__).resolve().parent / "domain.pddl"
Fact = tuple[str, ...]
logging.getLogger().setLevel(logging.WARNING)


def problem_text(things: list[str], regions: list[str], init: set[Fact], goal: set[Fact]) -> str:
    """A PDDL problem of the kitchen domain."""
    fmt = lambda f: "(" + " ".join(f) + ")"  # noqa: E731
    return (
        "(define (problem taamp-scene) (:domain taamp-kitchen)\n"
        f"  (:objects {' '.join(things)} - thing {' '.join(regions)} - region)\n"
        f"  (:init {' '.join(fmt(f) for f in sorted(init))})\n"
        f"  (:goal (and {' '.join(fmt(f) for f in sorted(goal))})))\n"
    )


def solve(things: list[str], regions: list[str], init: set[Fact], goal: set[Fact]) -> list[Fact] | None:
    """The shortest plan (list of ground actions) from ``init`` to ``goal``, or None when none exists."""
    with tempfile.TemporaryDirectory() as tmp:
        prob = Path(tmp) / "problem.pddl"
        prob.write_text(problem_text(things, regions, init, goal))
        task = _ground(_parse(str(DOMAIN), str(prob)))
        # pyperplan grounds through sets, so its operators come in an order that depends on the string
        # hashes (PYTHONHASHSEED): sorted, A*'s ties are broken alike in every process
        task.operators = sorted(task.operators, key=lambda op: op.name)
        plan = astar_search(task, LmCutHeuristic(task))
    if plan is None:
        return None
    return [tuple(op.name.strip("()").split()) for op in plan]
